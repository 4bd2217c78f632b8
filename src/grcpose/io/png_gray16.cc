#include "grcpose/io/png_gray16.h"

#include <libdeflate.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

namespace grcpose {
namespace {

constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
constexpr int kBytesPerPixel = 2;
// Larger images are left to the general decoder (and its own limits).
constexpr uint64_t kMaxPixels = uint64_t{1} << 28;
constexpr size_t kMaxDeflateRatio = 1032;

uint32_t BigEndian32(const unsigned char* p) {
  return uint32_t{p[0]} << 24 | uint32_t{p[1]} << 16 | uint32_t{p[2]} << 8 | uint32_t{p[3]};
}

struct DecompressorDeleter {
  void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
};

libdeflate_decompressor* ThreadDecompressor() {
  thread_local std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> decompressor(
      libdeflate_alloc_decompressor());
  return decompressor.get();
}

inline uint8_t Paeth(int a, int b, int c) {
  const int p = a + b - c;
  const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  if (pa <= pb && pa <= pc) return static_cast<uint8_t>(a);
  return static_cast<uint8_t>(pb <= pc ? b : c);
}

// Reverses the filter of one row in place (prev: the unfiltered previous row, or zeros).
bool Unfilter(int filter, uint8_t* row, const uint8_t* prev, size_t stride) {
  constexpr size_t bpp = kBytesPerPixel;
  switch (filter) {
    case 0:
      return true;
    case 1:
      for (size_t i = bpp; i < stride; ++i) row[i] = static_cast<uint8_t>(row[i] + row[i - bpp]);
      return true;
    case 2:
      for (size_t i = 0; i < stride; ++i) row[i] = static_cast<uint8_t>(row[i] + prev[i]);
      return true;
    case 3:
      for (size_t i = 0; i < stride; ++i) {
        const int left = i >= bpp ? row[i - bpp] : 0;
        row[i] = static_cast<uint8_t>(row[i] + ((left + prev[i]) >> 1));
      }
      return true;
    case 4:
      for (size_t i = 0; i < stride; ++i) {
        const int left = i >= bpp ? row[i - bpp] : 0;
        const int up_left = i >= bpp ? prev[i - bpp] : 0;
        row[i] = static_cast<uint8_t>(row[i] + Paeth(left, prev[i], up_left));
      }
      return true;
    default:
      return false;
  }
}

}  // namespace

std::optional<cv::Mat> DecodeGray16Png(std::string_view bytes) {
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  const size_t size = bytes.size();
  if (size < sizeof(kSignature) || std::memcmp(data, kSignature, sizeof(kSignature)) != 0) {
    return std::nullopt;
  }
  uint32_t width = 0, height = 0;
  bool have_header = false, have_end = false;
  std::string compressed;
  size_t pos = sizeof(kSignature);
  while (!have_end) {
    if (size - pos < 12) return std::nullopt;  // length, type and CRC of the next chunk
    const uint32_t length = BigEndian32(data + pos);
    if (length > size - pos - 12) return std::nullopt;
    const unsigned char* type = data + pos + 4;
    const unsigned char* body = type + 4;
    const uint32_t crc = BigEndian32(body + length);
#ifndef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
    // (The fuzz build skips the CRC so that mutated chunks reach the decoder, as libpng does.)
    if (libdeflate_crc32(0, type, length + 4u) != crc) return std::nullopt;
#else
    (void)crc;
#endif
    const std::string_view name(reinterpret_cast<const char*>(type), 4);
    if (!have_header) {
      // IHDR: width, height, bit depth 16, colour type 0 (grey), compression, filter and
      // interlace methods 0.
      if (name != "IHDR" || length != 13) return std::nullopt;
      width = BigEndian32(body);
      height = BigEndian32(body + 4);
      if (body[8] != 16 || body[9] != 0 || body[10] != 0 || body[11] != 0 || body[12] != 0) {
        return std::nullopt;
      }
      if (width == 0 || height == 0 || uint64_t{width} * height > kMaxPixels) return std::nullopt;
      have_header = true;
    } else if (name == "IDAT") {
      compressed.append(reinterpret_cast<const char*>(body), length);
    } else if (name == "IEND") {
      have_end = true;
    } else if ((type[0] & 0x20) == 0) {
      return std::nullopt;  // a critical chunk this layout does not use (PLTE, ...)
    }
    pos += 12 + length;
  }
  const size_t stride = size_t{width} * kBytesPerPixel;
  const size_t expected = size_t{height} * (stride + 1);
  // Deflate expands by at most 1032:1 (258-byte matches in 2 bits); a header that declares more
  // than the IDAT bytes can hold is damage, rejected before allocating the rows.
  if (expected / kMaxDeflateRatio > compressed.size()) return std::nullopt;
  std::vector<uint8_t> raw(expected);
  size_t actual = 0;
  if (libdeflate_zlib_decompress(ThreadDecompressor(), compressed.data(), compressed.size(),
                                 raw.data(), expected, &actual) != LIBDEFLATE_SUCCESS ||
      actual != expected) {
    return std::nullopt;
  }
  cv::Mat out(static_cast<int>(height), static_cast<int>(width), CV_16UC1);
  const std::vector<uint8_t> zeros(stride, 0);
  const uint8_t* prev = zeros.data();
  for (uint32_t y = 0; y < height; ++y) {
    uint8_t* row = raw.data() + size_t{y} * (stride + 1);
    if (!Unfilter(row[0], row + 1, prev, stride)) return std::nullopt;
    uint16_t* pixels = out.ptr<uint16_t>(static_cast<int>(y));
    for (uint32_t x = 0; x < width; ++x) {
      pixels[x] = static_cast<uint16_t>(row[1 + 2 * x] << 8 | row[2 + 2 * x]);  // big-endian
    }
    prev = row + 1;
  }
  return out;
}

}  // namespace grcpose
