grcpose_bench(bench_render
  SOURCES bench_render.cc ${PROJECT_SOURCE_DIR}/tests/render/render_test_meshes.cc
  DEPS grcpose_render grcpose_mesh)
