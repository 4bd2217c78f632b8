grcpose_bench(bench_refine
  SOURCES bench_refine.cc ${PROJECT_SOURCE_DIR}/tests/refine/refine_testing.cc
          ${PROJECT_SOURCE_DIR}/tests/render/render_test_meshes.cc
  DEPS grcpose_refine grcpose_mesh grcpose_testing)
