# The posterior adapter (paper §3.4, Appendix A): libtorch models and training loops. Only
# posterior_adapter.cc includes torch; without torch posterior_adapter_stub.cc replaces it.
if(GRCPOSE_WITH_TORCH)
  set(_adapter_source posterior_adapter.cc)
else()
  set(_adapter_source posterior_adapter_stub.cc)
endif()
grcpose_module(nn
  SOURCES adaptation.cc bank_io.cc ${_adapter_source}
  DEPS grcpose_track_temporal grcpose_refine grcpose_geometry grcpose_core)
if(GRCPOSE_WITH_TORCH)
  target_link_libraries(grcpose_nn PRIVATE ${TORCH_LIBRARIES})
endif()
