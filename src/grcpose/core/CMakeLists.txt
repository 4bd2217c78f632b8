grcpose_module(core
  SOURCES error.cc rng.cc atomic_file.cc allocator.cc parallel.cc
  DEPS fmt::fmt Threads::Threads)
