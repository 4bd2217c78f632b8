// YCBInEOAT text files (io/ycbineoat.cc): the 4x4 pose text in memory, then the same bytes as
// an annotated pose (last-row and rotation checks) and as cam_K.txt of a one-frame sequence.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_util.h"
#include "grcpose/core/error.h"
#include "grcpose/io/ycbineoat.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto text = grcpose::fuzz::AsView(data, size);
  try {
    (void)grcpose::ParseMatrix4Txt(text, "pose.txt");
  } catch (const grcpose::InputError&) {
  }
  const auto root = grcpose::fuzz::TempDir() / "ycb";
  grcpose::fuzz::WriteTemp("ycb/annotated_poses/000000.txt", text);
  grcpose::fuzz::WriteTemp("ycb/cam_K.txt", text);
  grcpose::fuzz::WriteTemp("ycb/rgb/000000.png", "");
  try {
    grcpose::YcbInEoatSequence seq;
    seq.root = root;
    seq.frame_ids = {"000000"};
    (void)seq.ReadAnnotatedPose(0);
  } catch (const grcpose::InputError&) {
  }
  try {
    (void)grcpose::OpenYcbInEoat(root);
  } catch (const grcpose::InputError&) {
  }
  return 0;
}
