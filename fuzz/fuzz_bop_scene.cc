// The BOP scene JSON readers (io/bop.cc): scene_camera.json, scene_gt.json and
// scene_gt_info.json, each on the same file.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_util.h"
#include "grcpose/core/error.h"
#include "grcpose/io/bop.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = grcpose::fuzz::WriteTemp("scene.json", grcpose::fuzz::AsView(data, size));
  try {
    (void)grcpose::ReadSceneCamera(path);
  } catch (const grcpose::InputError&) {
  }
  try {
    (void)grcpose::ReadSceneGt(path);
  } catch (const grcpose::InputError&) {
  }
  try {
    (void)grcpose::ReadSceneGtInfo(path);
  } catch (const grcpose::InputError&) {
  }
  return 0;
}
