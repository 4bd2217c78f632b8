grcpose_test(test_render SOURCES rasterizer_test.cc raster_kernels_test.cc render_test_meshes.cc decimate_test.cc
  DEPS grcpose_render grcpose_mesh)
