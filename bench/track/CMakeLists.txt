grcpose_bench(bench_track
  SOURCES bench_track.cc ${PROJECT_SOURCE_DIR}/tests/track/track_testing.cc
  DEPS grcpose_track)
grcpose_bench(bench_startup SOURCES bench_startup.cc DEPS grcpose_track)
target_compile_definitions(bench_startup PRIVATE
  GRCPOSE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
