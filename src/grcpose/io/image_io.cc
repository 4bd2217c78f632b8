#include "grcpose/io/image_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <new>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string>
#include <utility>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/core/image_header.h"
#include "grcpose/io/io_util.h"
#include "grcpose/io/png_gray16.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;

constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
constexpr const char* kCorrupt = "cannot decode image (truncated or corrupt)";

bool IsPng(const std::string& bytes) {
  return bytes.size() >= 8 && std::memcmp(bytes.data(), kPngSignature, 8) == 0;
}

bool IsJpeg(const std::string& bytes) {
  return bytes.size() >= 3 && static_cast<unsigned char>(bytes[0]) == 0xFF &&
         static_cast<unsigned char>(bytes[1]) == 0xD8 &&
         static_cast<unsigned char>(bytes[2]) == 0xFF;
}

uint32_t ReadBigEndian32(const std::string& bytes, size_t at) {
  uint32_t v = 0;
  for (size_t i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(bytes[at + i]);
  return v;
}

// Truncation check before decoding: OpenCV may return a partly decoded image for a cut-off
// file. A PNG must be a complete chain of chunks ending with IEND; a JPEG must end with the
// EOI marker FF D9 (trailing zero padding allowed). Empty when complete, else the reason.
std::string CheckComplete(const std::string& bytes) {
  if (bytes.empty()) return std::string(kCorrupt) + ": empty file";
  if (bytes.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    return "image file too large (over 2 GiB)";
  }
  if (IsPng(bytes)) {
    size_t at = 8;
    while (true) {
      if (at + 12 > bytes.size()) return std::string(kCorrupt) + ": PNG ends before IEND";
      const uint64_t length = ReadBigEndian32(bytes, at);
      const std::string type = bytes.substr(at + 4, 4);
      const uint64_t end = at + 12 + length;  // length, type, data, CRC
      if (end > bytes.size()) return std::string(kCorrupt) + ": PNG chunk " + type + " is cut off";
      if (type == "IEND") return {};
      at = static_cast<size_t>(end);
    }
  }
  if (IsJpeg(bytes)) {
    size_t end = bytes.size();
    while (end > 0 && bytes[end - 1] == '\0') --end;
    if (end < 4 || static_cast<unsigned char>(bytes[end - 2]) != 0xFF ||
        static_cast<unsigned char>(bytes[end - 1]) != 0xD9) {
      return std::string(kCorrupt) + ": JPEG lacks the end-of-image marker";
    }
  }
  return {};
}

// Decodes with the given imdecode flags after the completeness and size checks. EXIF
// orientation is ignored: intrinsics refer to the stored pixel grid.
cv::Mat Decode(const fs::path& path, const std::string& bytes, int flags) {
  std::string why = CheckComplete(bytes);
  if (why.empty()) why = CheckDeclaredImageSize(bytes);
  if (!why.empty()) throw InputError(path, why);
  cv::Mat image;
  try {
    const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
    image = cv::imdecode(buffer, flags | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string(kCorrupt) + ": " + e.what());
  } catch (const std::bad_alloc&) {
    throw InputError(path, "image too large for the available memory");
  }
  if (image.empty()) throw InputError(path, kCorrupt);
  return image;
}

void CheckSize(const fs::path& path, const cv::Mat& image, cv::Size expected) {
  if (expected.width <= 0 && expected.height <= 0) return;
  if (image.cols != expected.width || image.rows != expected.height) {
    throw InputError(path, "size " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                               " does not match expected " + std::to_string(expected.width) + "x" +
                               std::to_string(expected.height));
  }
}

std::string DescribeType(const cv::Mat& m) {
  const int depth = m.depth();
  const char* name = depth == CV_8U    ? "8-bit"
                     : depth == CV_16U ? "16-bit unsigned"
                     : depth == CV_16S ? "16-bit signed"
                     : depth == CV_32F ? "32-bit float"
                                       : "other-depth";
  return std::string(name) + " " + std::to_string(m.channels()) + "-channel";
}

void Encode(const cv::Mat& image, const fs::path& path) {
  WriteViaTemporary(path, [&](const fs::path& tmp) {
    bool ok = false;
    try {
      ok = cv::imwrite(tmp.string(), image);
    } catch (const cv::Exception& e) {
      throw InputError(path, std::string("cannot encode image: ") + e.what());
    }
    if (!ok) throw InputError(path, "cannot write image");
  });
}

}  // namespace

cv::Mat ReadColorImage(const fs::path& path, cv::Size expected_size) {
  const std::string bytes = io_internal::ReadFileBytes(path);
  cv::Mat image = Decode(path, bytes, cv::IMREAD_COLOR);
  CheckSize(path, image, expected_size);
  return image;
}

cv::Mat ReadDepthPngValues(const fs::path& path, cv::Size expected_size) {
  const std::string bytes = io_internal::ReadFileBytes(path);
  if (std::optional<cv::Mat> fast = DecodeGray16Png(bytes)) {
    CheckSize(path, *fast, expected_size);
    return *std::move(fast);
  }
  if (!IsPng(bytes)) {
    const std::string why = CheckComplete(bytes);
    throw InputError(path, !why.empty() ? why : "depth must be a 16-bit PNG (not a PNG file)");
  }
  const cv::Mat raw = Decode(path, bytes, cv::IMREAD_UNCHANGED);
  if (raw.type() != CV_16UC1) {
    throw InputError(path, "depth must be 16-bit single-channel, got " + DescribeType(raw));
  }
  CheckSize(path, raw, expected_size);
  return raw;
}

cv::Mat ReadDepthImage(const fs::path& path, double depth_scale_mm, cv::Size expected_size) {
  if (!(std::isfinite(depth_scale_mm) && depth_scale_mm > 0)) {
    throw InputError(path, "depth_scale must be finite and > 0");
  }
  const cv::Mat raw = ReadDepthPngValues(path, expected_size);
  // z [m] = value * depth_scale [mm per unit] / 1000, computed in double, stored as float.
  cv::Mat depth(raw.size(), CV_32F);
  for (int y = 0; y < raw.rows; ++y) {
    const uint16_t* in = raw.ptr<uint16_t>(y);
    float* out = depth.ptr<float>(y);
    for (int x = 0; x < raw.cols; ++x) {
      out[x] = static_cast<float>(static_cast<double>(in[x]) * depth_scale_mm / 1000.0);
    }
  }
  return depth;
}

cv::Mat ReadMaskImage(const fs::path& path, cv::Size expected_size) {
  const std::string bytes = io_internal::ReadFileBytes(path);
  const cv::Mat raw = Decode(path, bytes, cv::IMREAD_UNCHANGED);
  if (raw.depth() != CV_8U) throw InputError(path, "mask must be 8-bit, got " + DescribeType(raw));
  CheckSize(path, raw, expected_size);
  // Foreground = any non-zero colour channel; a 4th (alpha) channel is ignored.
  const int channels = raw.channels();
  const int colour_channels = channels == 4 ? 3 : (channels == 2 ? 1 : channels);
  cv::Mat mask(raw.size(), CV_8U);
  for (int y = 0; y < raw.rows; ++y) {
    const uint8_t* in = raw.ptr<uint8_t>(y);
    uint8_t* out = mask.ptr<uint8_t>(y);
    for (int x = 0; x < raw.cols; ++x) {
      bool on = false;
      for (int c = 0; c < colour_channels; ++c) on = on || in[x * channels + c] != 0;
      out[x] = on ? 255 : 0;
    }
  }
  return mask;
}

void WriteColorImage(const cv::Mat& bgr, const fs::path& path) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    throw InputError(path, "colour image must be a non-empty CV_8UC3 (BGR) image");
  }
  Encode(bgr, path);
}

void WriteDepthImage(const cv::Mat& depth_m, double depth_scale_mm, const fs::path& path) {
  if (depth_m.empty() || depth_m.channels() != 1 ||
      (depth_m.depth() != CV_32F && depth_m.depth() != CV_64F)) {
    throw InputError(path, "depth image must be a non-empty single-channel float image");
  }
  if (!(std::isfinite(depth_scale_mm) && depth_scale_mm > 0)) {
    throw InputError(path, "depth_scale must be finite and > 0");
  }
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (ext != ".png") throw InputError(path, "depth images are written as 16-bit PNG (.png)");
  // value = round(z * 1000 / depth_scale), clamped to uint16; no reading (<= 0, NaN, inf) -> 0.
  cv::Mat raw(depth_m.size(), CV_16U);
  for (int y = 0; y < depth_m.rows; ++y) {
    uint16_t* out = raw.ptr<uint16_t>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      const double z =
          depth_m.depth() == CV_32F ? depth_m.at<float>(y, x) : depth_m.at<double>(y, x);
      if (!std::isfinite(z) || z <= 0) {
        out[x] = 0;
        continue;
      }
      const double v = std::round(z * 1000.0 / depth_scale_mm);
      out[x] = static_cast<uint16_t>(std::min(v, 65535.0));
    }
  }
  Encode(raw, path);
}

void WriteMaskImage(const cv::Mat& mask, const fs::path& path) {
  if (mask.empty() || mask.type() != CV_8UC1) {
    throw InputError(path, "mask must be a non-empty CV_8UC1 image");
  }
  cv::Mat binary = mask != 0;  // 0 / 255
  Encode(binary, path);
}

}  // namespace grcpose
