grcpose_test(test_mesh
  SOURCES mesh_io_test.cc mesh_clean_test.cc mesh_geometry_test.cc sampling_test.cc
          onboarding_test.cc mesh_limits_test.cc
  DEPS grcpose_mesh opencv_imgcodecs)
