#include "grcpose/core/image_header.h"

#include <cstring>

namespace grcpose {
namespace {

constexpr const char* kCorrupt = "cannot decode image (truncated or corrupt)";

bool IsPng(std::string_view bytes) {
  return bytes.size() >= 8 && std::memcmp(bytes.data(), "\x89PNG\r\n\x1a\n", 8) == 0;
}

bool IsJpeg(std::string_view bytes) {
  return bytes.size() >= 3 && static_cast<unsigned char>(bytes[0]) == 0xFF &&
         static_cast<unsigned char>(bytes[1]) == 0xD8 &&
         static_cast<unsigned char>(bytes[2]) == 0xFF;
}

uint32_t ReadBigEndian32(std::string_view bytes, size_t at) {
  uint32_t v = 0;
  for (size_t i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(bytes[at + i]);
  return v;
}

}  // namespace

std::string CheckDeclaredImageSize(std::string_view bytes) {
  // min_bytes: the fewest file bytes that can encode the declared image.
  uint64_t width = 0, height = 0, min_bytes = 0;
  if (IsPng(bytes)) {
    if (bytes.size() < 26 || bytes.substr(12, 4) != "IHDR") {
      return std::string(kCorrupt) + ": PNG does not start with IHDR";
    }
    width = ReadBigEndian32(bytes, 16);
    height = ReadBigEndian32(bytes, 20);
    const int bit_depth = static_cast<unsigned char>(bytes[24]);
    const int colour_type = static_cast<unsigned char>(bytes[25]);
    const uint64_t samples = colour_type == 2 ? 3 : colour_type == 4 ? 2 : colour_type == 6 ? 4 : 1;
    // The inflated rows (filter byte + packed samples); deflate expands at most 1032:1.
    const uint64_t row_bytes = (width * samples * static_cast<uint64_t>(bit_depth) + 7) / 8 + 1;
    if (width <= kMaxImageSide && height <= kMaxImageSide) min_bytes = height * row_bytes / 1032;
  } else if (IsJpeg(bytes)) {
    // Walk the marker segments up to the first start-of-frame (SOF0..SOF15 except DHT, JPG,
    // DAC); stop at the start of scan.
    size_t at = 2;
    while (at + 4 <= bytes.size() && static_cast<unsigned char>(bytes[at]) == 0xFF) {
      const int marker = static_cast<unsigned char>(bytes[at + 1]);
      if (marker == 0xFF) {  // fill byte
        ++at;
        continue;
      }
      const size_t length = size_t{static_cast<unsigned char>(bytes[at + 2])} << 8 |
                            static_cast<unsigned char>(bytes[at + 3]);
      if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
        if (at + 10 > bytes.size() || length < 8) break;
        height = size_t{static_cast<unsigned char>(bytes[at + 5])} << 8 |
                 static_cast<unsigned char>(bytes[at + 6]);
        width = size_t{static_cast<unsigned char>(bytes[at + 7])} << 8 |
                static_cast<unsigned char>(bytes[at + 8]);
        // 2000:1 is far above any real JPEG (a flat 4K frame is about 250:1).
        min_bytes = width * height * 3 / 2000;  // sides < 2^16: no overflow
        break;
      }
      if (marker == 0xDA || length < 2) break;
      at += 2 + length;
    }
    if (width == 0 && height == 0) return {};  // no frame header: the decoder names it
  } else {
    return {};
  }
  if (width == 0 || height == 0) return std::string(kCorrupt) + ": image size is zero";
  if (width > kMaxImageSide || height > kMaxImageSide || width * height > kMaxImagePixels) {
    return "image size " + std::to_string(width) + "x" + std::to_string(height) +
           " exceeds the limit of " + std::to_string(kMaxImagePixels) + " pixels";
  }
  if (min_bytes > bytes.size()) {
    return std::string(kCorrupt) + ": header declares " + std::to_string(width) + "x" +
           std::to_string(height) + " pixels, more than the " + std::to_string(bytes.size()) +
           "-byte file can hold";
  }
  return {};
}

}  // namespace grcpose
