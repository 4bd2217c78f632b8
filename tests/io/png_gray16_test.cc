#include "grcpose/io/png_gray16.h"

#include <gtest/gtest.h>
#include <libdeflate.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <vector>

#include "grcpose/core/rng.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

cv::Mat RandomDepth(Rng& rng, int width, int height) {
  cv::Mat m(height, width, CV_16UC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      // Smooth ramps with noise and holes, like sensor depth; some values use the high byte.
      const int v = (x * 37 + y * 11) % 5000 + static_cast<int>(rng.Uniform(0, 40)) + (x % 17 == 0 ? 60000 : 0);
      m.at<uint16_t>(y, x) = static_cast<uint16_t>(rng.Uniform() < 0.05 ? 0 : std::min(v, 65535));
    }
  }
  return m;
}

std::string Encode(const cv::Mat& image) {
  std::vector<uchar> buffer;
  EXPECT_TRUE(cv::imencode(".png", image, buffer));
  return std::string(buffer.begin(), buffer.end());
}

void AppendBigEndian32(std::string& out, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<char>((v >> shift) & 0xff));
}

void AppendChunk(std::string& out, const std::string& type, const std::string& body) {
  AppendBigEndian32(out, static_cast<uint32_t>(body.size()));
  const std::string typed = type + body;
  out += typed;
  AppendBigEndian32(out, libdeflate_crc32(0, typed.data(), typed.size()));
}

// A 16-bit grey PNG whose row y uses filter filters[y % size], written by this test (the
// filters' definitions, PNG spec section 9), so that every filter type is exercised.
std::string EncodeWithFilters(const cv::Mat& image, const std::vector<int>& filters) {
  const int w = image.cols, h = image.rows, stride = 2 * w;
  std::vector<uint8_t> raw(static_cast<size_t>(h) * (stride + 1));
  std::vector<uint8_t> prev(stride, 0), cur(stride);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      cur[2 * x] = static_cast<uint8_t>(image.at<uint16_t>(y, x) >> 8);
      cur[2 * x + 1] = static_cast<uint8_t>(image.at<uint16_t>(y, x) & 0xff);
    }
    const int f = filters[y % filters.size()];
    uint8_t* out = &raw[static_cast<size_t>(y) * (stride + 1)];
    out[0] = static_cast<uint8_t>(f);
    for (int i = 0; i < stride; ++i) {
      const int a = i >= 2 ? cur[i - 2] : 0, b = prev[i], c = i >= 2 ? prev[i - 2] : 0;
      int predictor = 0;
      if (f == 1) predictor = a;
      if (f == 2) predictor = b;
      if (f == 3) predictor = (a + b) / 2;
      if (f == 4) {
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        predictor = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
      }
      out[1 + i] = static_cast<uint8_t>(cur[i] - predictor);
    }
    prev = cur;
  }
  libdeflate_compressor* compressor = libdeflate_alloc_compressor(6);
  std::string compressed(libdeflate_zlib_compress_bound(compressor, raw.size()), '\0');
  compressed.resize(libdeflate_zlib_compress(compressor, raw.data(), raw.size(), compressed.data(),
                                             compressed.size()));
  libdeflate_free_compressor(compressor);
  std::string png("\x89PNG\r\n\x1a\n", 8);
  std::string header;
  AppendBigEndian32(header, static_cast<uint32_t>(w));
  AppendBigEndian32(header, static_cast<uint32_t>(h));
  header += std::string("\x10\x00\x00\x00\x00", 5);  // 16-bit grey, no interlace
  AppendChunk(png, "IHDR", header);
  AppendChunk(png, "tEXt", std::string("Comment\0skipped", 15));  // ancillary: skipped
  // Two IDAT chunks: the stream may be split anywhere.
  const size_t half = compressed.size() / 2;
  AppendChunk(png, "IDAT", compressed.substr(0, half));
  AppendChunk(png, "IDAT", compressed.substr(half));
  AppendChunk(png, "IEND", "");
  return png;
}

void ExpectSame(const cv::Mat& a, const cv::Mat& b) {
  ASSERT_EQ(a.type(), CV_16UC1);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(cv::countNonZero(a != b), 0);
}

TEST(DecodeGray16Png, MatchesOpenCvOnItsOwnDepthPngs) {
  Rng rng(testing::TestSeed());
  for (const cv::Size size : {cv::Size(640, 480), cv::Size(1, 1), cv::Size(33, 7)}) {
    const cv::Mat depth = RandomDepth(rng, size.width, size.height);
    const std::string png = Encode(depth);
    const std::optional<cv::Mat> fast = DecodeGray16Png(png);
    ASSERT_TRUE(fast.has_value()) << size;
    ExpectSame(*fast, depth);
  }
}

TEST(DecodeGray16Png, EveryFilterTypeAgreesWithOpenCv) {
  Rng rng(testing::TestSeed());
  const cv::Mat depth = RandomDepth(rng, 45, 31);
  for (const std::vector<int>& filters :
       std::vector<std::vector<int>>{{0}, {1}, {2}, {3}, {4}, {0, 1, 2, 3, 4}, {4, 3, 2, 1}}) {
    const std::string png = EncodeWithFilters(depth, filters);
    const cv::Mat reference = cv::imdecode(std::vector<uchar>(png.begin(), png.end()),
                                           cv::IMREAD_UNCHANGED);
    ExpectSame(reference, depth);  // the test's encoder is right
    const std::optional<cv::Mat> fast = DecodeGray16Png(png);
    ASSERT_TRUE(fast.has_value()) << filters[0];
    ExpectSame(*fast, depth);
  }
}

TEST(DecodeGray16Png, OtherLayoutsAndDamageAreLeftToTheGeneralDecoder) {
  Rng rng(testing::TestSeed());
  const cv::Mat depth = RandomDepth(rng, 20, 10);
  cv::Mat grey8, bgr8;
  depth.convertTo(grey8, CV_8U, 1.0 / 256);
  cv::cvtColor(grey8, bgr8, cv::COLOR_GRAY2BGR);
  EXPECT_FALSE(DecodeGray16Png(Encode(grey8)).has_value());
  EXPECT_FALSE(DecodeGray16Png(Encode(bgr8)).has_value());
  EXPECT_FALSE(DecodeGray16Png("not a png").has_value());
  EXPECT_FALSE(DecodeGray16Png("").has_value());

  const std::string good = EncodeWithFilters(depth, {4});
  ASSERT_TRUE(DecodeGray16Png(good).has_value());
  for (const size_t cut : {good.size() - 1, good.size() / 2, size_t{20}, size_t{8}}) {
    EXPECT_FALSE(DecodeGray16Png(good.substr(0, cut)).has_value()) << cut;
  }
  std::string flipped = good;
  flipped[good.size() / 2] = static_cast<char>(flipped[good.size() / 2] ^ 0x40);  // CRC fails
  EXPECT_FALSE(DecodeGray16Png(flipped).has_value());
  // Filter type 5 does not exist: a raw stream whose first filter byte is 5.
  std::string bad_filter;
  {
    std::vector<uint8_t> raw(static_cast<size_t>(depth.rows) * (2 * depth.cols + 1), 0);
    raw[0] = 5;
    libdeflate_compressor* c = libdeflate_alloc_compressor(1);
    std::string z(libdeflate_zlib_compress_bound(c, raw.size()), '\0');
    z.resize(libdeflate_zlib_compress(c, raw.data(), raw.size(), z.data(), z.size()));
    libdeflate_free_compressor(c);
    std::string png("\x89PNG\r\n\x1a\n", 8), header;
    AppendBigEndian32(header, static_cast<uint32_t>(depth.cols));
    AppendBigEndian32(header, static_cast<uint32_t>(depth.rows));
    header += std::string("\x10\x00\x00\x00\x00", 5);
    AppendChunk(png, "IHDR", header);
    AppendChunk(png, "IDAT", z);
    AppendChunk(png, "IEND", "");
    bad_filter = png;
  }
  EXPECT_FALSE(DecodeGray16Png(bad_filter).has_value());
}

// Random damage never reads out of bounds (run under ASan) and never yields a wrong-sized image.
TEST(DecodeGray16Png, SurvivesRandomDamage) {
  Rng rng(testing::TestSeed());
  const cv::Mat depth = RandomDepth(rng, 24, 16);
  const std::string good = EncodeWithFilters(depth, {0, 1, 2, 3, 4});
  for (int trial = 0; trial < 300; ++trial) {
    std::string damaged = good.substr(0, 8 + rng.UniformInt(good.size() - 7));
    const int flips = static_cast<int>(rng.UniformInt(4));
    for (int k = 0; k < flips && !damaged.empty(); ++k) {
      damaged[rng.UniformInt(damaged.size())] = static_cast<char>(rng.UniformInt(256));
    }
    const std::optional<cv::Mat> decoded = DecodeGray16Png(damaged);
    if (decoded.has_value()) {
      EXPECT_EQ(decoded->type(), CV_16UC1);
      EXPECT_GT(decoded->total(), 0u);
    }
  }
}

}  // namespace
}  // namespace grcpose
