# The posterior adapter (paper §3.4, Appendix A). grcpose_nn is plain C++: the protocols, the bank
# files and PosteriorAdapter, which loads the libtorch module on first use (adapter_backend.h).
# The module, libgrcpose_torch.so, is the network and its training: posterior_adapter_torch.cc,
# the only file that includes torch, built when libtorch is found (GRCPOSE_WITH_TORCH).
grcpose_module(nn
  SOURCES adaptation.cc bank_io.cc posterior_adapter.cc
  DEPS grcpose_track_temporal grcpose_refine grcpose_geometry grcpose_core ${CMAKE_DL_LIBS})
include(GNUInstallDirs)
set(GRCPOSE_TORCH_MODULE_DIR ${CMAKE_BINARY_DIR}/lib/grcpose CACHE INTERNAL "")
target_compile_definitions(grcpose_nn PRIVATE
  GRCPOSE_INSTALL_LIBDIR="${CMAKE_INSTALL_LIBDIR}"
  GRCPOSE_TORCH_MODULE_INSTALL_DIR="${CMAKE_INSTALL_FULL_LIBDIR}/grcpose")
if(GRCPOSE_WITH_TORCH)
  target_compile_definitions(grcpose_nn PRIVATE
    GRCPOSE_TORCH_MODULE_BUILD_DIR="${GRCPOSE_TORCH_MODULE_DIR}")
  add_library(grcpose_torch MODULE posterior_adapter_torch.cc)
  target_include_directories(grcpose_torch PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(grcpose_torch PRIVATE grcpose_track_temporal grcpose_geometry grcpose_core
                                              ${TORCH_LIBRARIES})
  # Only the two entry points are exported; every symbol the module needs is resolved when it
  # is linked, not when it is loaded.
  set_target_properties(grcpose_torch PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY ${GRCPOSE_TORCH_MODULE_DIR}
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  target_link_options(grcpose_torch PRIVATE -Wl,--no-undefined -Wl,--exclude-libs,ALL)
  install(TARGETS grcpose_torch LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/grcpose)
endif()
if(TARGET grcpose_torch)
  # Whatever links grcpose_nn (the program, the tests, the Python module) finds the module built.
  add_dependencies(grcpose_nn grcpose_torch)
endif()
