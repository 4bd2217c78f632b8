// OBJ + MTL through the mesh loader (LoadMesh -> assimp, mesh/assimp_loader.cc), then CleanMesh.
// The input up to its first NUL byte is input.obj, the rest m.mtl (which the OBJ may name with
// "mtllib m.mtl"); both are written to the per-process temporary folder.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz/fuzz_util.h"
#include "grcpose/core/error.h"
#include "grcpose/mesh/mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view input = grcpose::fuzz::AsView(data, size);
  const size_t split = input.find('\0');
  const std::string_view obj = input.substr(0, split);
  const std::string_view mtl =
      split == std::string_view::npos ? std::string_view() : input.substr(split + 1);
  grcpose::fuzz::WriteTemp("m.mtl", mtl);
  const auto path = grcpose::fuzz::WriteTemp("input.obj", obj);
  try {
    grcpose::Mesh mesh = grcpose::LoadMesh(path);
    grcpose::CleanMesh(mesh, path);
  } catch (const grcpose::InputError&) {
  }
  return 0;
}
