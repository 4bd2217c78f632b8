#include "grcpose/io/ycbineoat.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/io/io_util.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;
using namespace io_internal;

// All whitespace-separated numbers of a text file, exactly `count` of them.
std::vector<double> ParseNumbers(std::string_view text, const fs::path& path, size_t count) {
  const std::vector<std::string_view> tokens = SplitWhitespace(text);
  if (tokens.size() != count) {
    throw InputError(path, "expected " + std::to_string(count) + " numbers, got " +
                               std::to_string(tokens.size()));
  }
  std::vector<double> values(count);
  for (size_t i = 0; i < count; ++i) {
    const std::string why = ParseFiniteDouble(tokens[i], &values[i]);
    if (!why.empty()) throw InputError(path, "number " + std::to_string(i + 1) + ": " + why);
  }
  return values;
}

const std::string& FrameId(const YcbInEoatSequence& seq, size_t i) {
  if (i >= seq.frame_ids.size()) {
    throw std::out_of_range("YCBInEOAT frame index " + std::to_string(i) + " out of range (" +
                            std::to_string(seq.frame_ids.size()) + " frames)");
  }
  return seq.frame_ids[i];
}

}  // namespace

fs::path YcbInEoatSequence::RgbPath(size_t i) const {
  return root / "rgb" / (FrameId(*this, i) + ".png");
}
fs::path YcbInEoatSequence::DepthPath(size_t i) const {
  return root / "depth" / (FrameId(*this, i) + ".png");
}
fs::path YcbInEoatSequence::MaskPath(size_t i) const {
  return root / "masks" / (FrameId(*this, i) + ".png");
}

std::optional<Sim3d> YcbInEoatSequence::ReadAnnotatedPose(size_t i) const {
  const fs::path path = root / "annotated_poses" / (FrameId(*this, i) + ".txt");
  if (!fs::exists(path)) return std::nullopt;
  const Mat4 m = ReadMatrix4Txt(path);
  if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
    throw InputError(path, "last row of the pose must be [0 0 0 1]");
  }
  const Mat3 r = m.topLeftCorner<3, 3>();
  const std::string why = CheckRotation(r);
  if (!why.empty()) throw InputError(path, "rotation " + why);
  Sim3d cam_from_obj;
  cam_from_obj.rotation = CleanRotation(r);
  cam_from_obj.translation = m.topRightCorner<3, 1>();
  return cam_from_obj;
}

bool IsYcbInEoatFolder(const fs::path& root) {
  std::error_code ec;
  return fs::is_directory(root / "rgb", ec) && fs::is_regular_file(root / "cam_K.txt", ec);
}

YcbInEoatSequence OpenYcbInEoat(const fs::path& root) {
  if (!fs::is_directory(root)) throw InputError(root, "folder not found");
  if (!IsYcbInEoatFolder(root)) {
    throw InputError(root, "not a YCBInEOAT sequence folder (needs rgb/ and cam_K.txt)");
  }
  YcbInEoatSequence seq;
  seq.root = root;
  const fs::path k_path = root / "cam_K.txt";
  const std::vector<double> k = ParseNumbers(ReadFileBytes(k_path), k_path, 9);
  seq.K << k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8];
  const std::string why = CheckIntrinsics(seq.K);
  if (!why.empty()) throw InputError(k_path, "K " + why);
  for (const auto& entry : fs::directory_iterator(root / "rgb")) {
    if (!entry.is_regular_file() || entry.path().extension() != ".png") continue;
    seq.frame_ids.push_back(entry.path().stem().string());
  }
  std::sort(seq.frame_ids.begin(), seq.frame_ids.end());
  if (seq.frame_ids.empty()) throw InputError(root / "rgb", "no frames (no *.png files)");
  return seq;
}

Mat4 ReadMatrix4Txt(const fs::path& path) { return ParseMatrix4Txt(ReadFileBytes(path), path); }

Mat4 ParseMatrix4Txt(std::string_view text, const fs::path& path) {
  const std::vector<double> v = ParseNumbers(text, path, 16);
  Mat4 m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = v[i];  // row-major text
  return m;
}

void WriteMatrix4Txt(const Mat4& m, const fs::path& path) {
  if (!m.allFinite()) throw InputError(path, "matrix has non-finite entries");
  std::string text;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      if (c > 0) text += ' ';
      text += FormatDouble(m(r, c));
    }
    text += "\n";
  }
  WriteFileAtomically(path, text);
}

}  // namespace grcpose
