#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "grcpose/geometry/sim3.h"

namespace grcpose {

// A YCBInEOAT / FoundationPose sequence folder: rgb/*.png, depth/*.png (uint16 mm), masks/*.png,
// cam_K.txt (3x3), annotated_poses/*.txt (4x4 cam_from_obj, metres). Frames are matched by file
// stem and sorted by it.
struct YcbInEoatSequence {
  std::filesystem::path root;
  Mat3 K = Mat3::Identity();
  std::vector<std::string> frame_ids;  // file stems, sorted
  std::filesystem::path RgbPath(size_t i) const;
  std::filesystem::path DepthPath(size_t i) const;  // may not exist
  std::filesystem::path MaskPath(
      size_t i) const;  // may not exist (masks/ holds the first frame only in some sequences)
  std::optional<Sim3d> ReadAnnotatedPose(size_t i) const;  // nullopt when the file is absent
};

// True when root looks like a YCBInEOAT sequence (has rgb/ and cam_K.txt).
bool IsYcbInEoatFolder(const std::filesystem::path& root);
YcbInEoatSequence OpenYcbInEoat(
    const std::filesystem::path& root);                  // InputError on malformed K, no frames
Mat4 ReadMatrix4Txt(const std::filesystem::path& path);  // 16 numbers
Mat4 ParseMatrix4Txt(std::string_view text, const std::filesystem::path& path);  // in memory
void WriteMatrix4Txt(const Mat4& m, const std::filesystem::path& path);

}  // namespace grcpose
