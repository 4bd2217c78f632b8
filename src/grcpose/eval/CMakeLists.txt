grcpose_module(eval
  SOURCES numeric.cc symmetries.cc pose_errors.cc scoring.cc evaluator.cc report.cc
  DEPS grcpose_render grcpose_io grcpose_mesh grcpose_geometry grcpose_core
       nlohmann_json::nlohmann_json fmt::fmt Threads::Threads)
target_include_directories(grcpose_eval PRIVATE ${NANOFLANN_INCLUDE_DIR})
# The metrics reproduce NumPy's float64 arithmetic operation by operation; fused multiply-adds
# (contracted by -march settings with FMA) would change the last bits.
target_compile_options(grcpose_eval PRIVATE -ffp-contract=off)
