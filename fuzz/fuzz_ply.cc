// PLY parser (mesh/ply.cc, in memory) followed by CleanMesh, which must cope with whatever the
// parser lets through (invalid indices, non-finite vertices).
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_util.h"
#include "grcpose/core/error.h"
#include "grcpose/mesh/mesh.h"
#include "grcpose/mesh/mesh_internal.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    // A folder that does not exist: a relative "comment TextureFile" finds no image.
    grcpose::Mesh mesh = grcpose::mesh_internal::ParsePly(grcpose::fuzz::AsView(data, size),
                                                          "/nonexistent-grcpose-fuzz/input.ply");
    grcpose::CleanMesh(mesh);
  } catch (const grcpose::InputError&) {
  }
  return 0;
}
