if(GRCPOSE_WITH_TORCH)
  grcpose_bench(bench_adapter
    SOURCES bench_adapter.cc ${PROJECT_SOURCE_DIR}/tests/nn/nn_testing.cc
    DEPS grcpose_nn grcpose_testing)
endif()
