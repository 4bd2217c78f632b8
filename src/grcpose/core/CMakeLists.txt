grcpose_module(core
  SOURCES error.cc rng.cc atomic_file.cc allocator.cc
  DEPS fmt::fmt)
