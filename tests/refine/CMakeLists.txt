grcpose_test(test_refine SOURCES refine_test.cc fusion_test.cc viewpoint_model_test.cc refine_testing.cc
  DEPS grcpose_refine grcpose_mesh)
