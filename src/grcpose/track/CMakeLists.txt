# Temporal parts of track/: Bayesian filter over candidate sets, relative motion from scene
# alignment, posterior-gated surface memory (paper §3, eqs. 5 and 7, Appendix A eq. A4).
grcpose_module(track_temporal
  SOURCES temporal_filter.cc relative_motion.cc surface_memory.cc depth_scale.cc pool_schedule.cc
          morphology.cc
  DEPS grcpose_solvers grcpose_geometry grcpose_core opencv_video opencv_imgproc)

# Per-frame GRC-Pose (observation, GeoCorr-Matcher, FGH-Solver, emission, candidate pool) and
# the Tracker that ties it to the temporal parts.
grcpose_module(track
  SOURCES candidate.cc observation.cc geocorr_matcher.cc fgh_solver.cc emission.cc
          frame_estimator.cc mask_predictor.cc object_model.cc occlusion_hint.cc tracker.cc
          multi_tracker.cc
  DEPS grcpose_track_temporal grcpose_refine grcpose_features grcpose_render grcpose_solvers grcpose_mesh
       grcpose_geometry grcpose_core opencv_imgproc)
