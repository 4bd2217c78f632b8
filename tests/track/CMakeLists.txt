grcpose_test(test_track_temporal
  SOURCES temporal_filter_test.cc relative_motion_test.cc surface_memory_test.cc depth_scale_test.cc pool_schedule_test.cc
          morphology_test.cc
  DEPS grcpose_track_temporal)
grcpose_test(test_track SOURCES track_testing.cc pipeline_test.cc tracker_test.cc object_model_test.cc
  occlusion_hint_test.cc
  DEPS grcpose_track)
