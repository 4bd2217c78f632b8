grcpose_module(core
  SOURCES error.cc rng.cc atomic_file.cc allocator.cc parallel.cc image_header.cc
  DEPS fmt::fmt Threads::Threads)
