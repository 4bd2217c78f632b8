// Bounded allocations in the io/ parsers (issue 12, part 2): sizes and counts declared by a file
// are checked against the file's length and sane limits before anything is allocated.

#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "grcpose/io/bop.h"
#include "grcpose/io/image_io.h"
#include "grcpose/io/npy.h"
#include "grcpose/io/png_gray16.h"
#include "grcpose/io/ycbineoat.h"
#include "io/io_testing.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;
using testing::ThrowsInputError;
using testing::WriteRaw;

uint32_t Crc32(std::string_view bytes) {
  uint32_t crc = 0xFFFFFFFFu;
  for (const char c : bytes) {
    crc ^= static_cast<unsigned char>(c);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

void AppendBigEndian32(std::string& out, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out += static_cast<char>((v >> shift) & 0xFF);
}

std::string Chunk(const std::string& type, const std::string& body) {
  std::string out;
  AppendBigEndian32(out, static_cast<uint32_t>(body.size()));
  out += type + body;
  AppendBigEndian32(out, Crc32(type + body));
  return out;
}

// A structurally complete PNG (valid CRCs) whose IHDR declares width x height while its IDAT
// holds only a few bytes.
std::string PngDeclaring(uint32_t width, uint32_t height, int bit_depth, int colour_type) {
  std::string ihdr;
  AppendBigEndian32(ihdr, width);
  AppendBigEndian32(ihdr, height);
  ihdr += static_cast<char>(bit_depth);
  ihdr += static_cast<char>(colour_type);
  ihdr += std::string(3, '\0');
  return std::string("\x89PNG\r\n\x1a\n", 8) + Chunk("IHDR", ihdr) +
         Chunk("IDAT", std::string("\x78\x9c\x63\x00\x00\x00\x01\x00\x01", 9)) + Chunk("IEND", "");
}

// A baseline JPEG frame header declaring width x height, then an empty scan and EOI.
std::string JpegDeclaring(uint16_t width, uint16_t height) {
  std::string out("\xFF\xD8", 2);
  out += std::string("\xFF\xC0\x00\x11\x08", 5);
  out += static_cast<char>(height >> 8);
  out += static_cast<char>(height & 0xFF);
  out += static_cast<char>(width >> 8);
  out += static_cast<char>(width & 0xFF);
  out += std::string("\x03\x01\x22\x00\x02\x11\x01\x03\x11\x01", 10);
  out += std::string("\xFF\xDA\x00\x08\x01\x01\x00\x00\x3F\x00", 10);
  out += std::string("\x00\x00\xFF\xD9", 4);
  return out;
}

TEST(ImageLimits, PngDeclaringMorePixelsThanItsDataCanHoldIsRejectedBeforeDecoding) {
  const fs::path path = testing::TempDir() / "huge.png";
  WriteRaw(path, PngDeclaring(16000, 16000, 8, 2));
  EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(path); }, path, {"16000x16000", "can hold"}));
  EXPECT_TRUE(ThrowsInputError([&] { ReadMaskImage(path); }, path, {"can hold"}));
  WriteRaw(path, PngDeclaring(16000, 16000, 16, 0));
  EXPECT_TRUE(ThrowsInputError([&] { ReadDepthImage(path, 1.0); }, path, {"can hold"}));
}

TEST(ImageLimits, OversizedAndZeroSizedHeadersAreInputErrors) {
  const fs::path path = testing::TempDir() / "side.png";
  WriteRaw(path, PngDeclaring(100000, 1, 8, 0));
  EXPECT_TRUE(ThrowsInputError([&] { ReadMaskImage(path); }, path, {"exceeds the limit"}));
  WriteRaw(path, PngDeclaring(0, 5, 8, 0));
  EXPECT_TRUE(ThrowsInputError([&] { ReadMaskImage(path); }, path, {"size is zero"}));
}

TEST(ImageLimits, JpegFrameHeaderIsChecked) {
  const fs::path path = testing::TempDir() / "huge.jpg";
  WriteRaw(path, JpegDeclaring(65535, 65535));
  EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(path); }, path, {"exceeds the limit"}));
  WriteRaw(path, JpegDeclaring(10000, 10000));
  EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(path); }, path, {"can hold"}));
  // A plausible size passes the check and fails in the decoder as before.
  WriteRaw(path, JpegDeclaring(8, 8));
  EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(path); }, path, {"cannot decode"}));
}

TEST(Gray16Limits, HeaderDeclaringMoreRowsThanTheIdatCanInflateIsLeftToTheGeneralDecoder) {
  EXPECT_FALSE(DecodeGray16Png(PngDeclaring(16384, 16384, 16, 0)).has_value());
  EXPECT_FALSE(DecodeGray16Png(PngDeclaring(1, 1u << 27, 16, 0)).has_value());
}

TEST(NpyLimits, HugeDeclaredShapeWithLittleDataIsAnInputError) {
  const std::string dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (999999999999,), }";
  std::string bytes("\x93NUMPY\x01\x00", 8);
  bytes += static_cast<char>(dict.size() + 1);
  bytes += '\0';
  bytes += dict + "\n" + std::string(16, '\0');
  EXPECT_TRUE(ThrowsInputError([&] { ParseNpy(bytes, "mem.npy"); }, "mem.npy",
                               {"data has 16 bytes, expected 7999999999992"}));
  // Truncated inside the header.
  EXPECT_TRUE(ThrowsInputError([&] { ParseNpy(bytes.substr(0, 30), "mem.npy"); }, "mem.npy",
                               {"truncated .npy header"}));
}

TEST(JsonLimits, DeepNestingIsAnInputErrorNotAStackOverflow) {
  const fs::path path = testing::TempDir() / "scene_gt.json";
  WriteRaw(path, "{\"0\": " + std::string(100000, '[') + std::string(100000, ']') + "}");
  EXPECT_TRUE(ThrowsInputError([&] { ReadSceneGt(path); }, path, {"nested deeper than 64"}));
  WriteRaw(path, std::string(100000, '[') + std::string(100000, ']'));
  EXPECT_TRUE(ThrowsInputError([&] { ReadSceneCamera(path); }, path, {"nested deeper"}));
}

TEST(ResultsCsvLimits, InMemoryParserNamesThePathAndLine) {
  EXPECT_TRUE(ThrowsInputError(
      [] {
        ParseResultsCsv(
            "scene_id,im_id,obj_id,score,R,t,time\n99999999999,0,1,1,1 0 0 0 1 0 0 0 "
            "1,0 0 0,1\n",
            "mem.csv");
      },
      "mem.csv", {"line 2", "scene_id"}));
  EXPECT_TRUE(ThrowsInputError([] { ParseResultsCsv("scene_id,im_id", "mem.csv"); }, "mem.csv",
                               {"line 1"}));
}

TEST(YcbLimits, PoseTextWithTooFewOrTooManyNumbers) {
  EXPECT_TRUE(ThrowsInputError([] { ParseMatrix4Txt("1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0", "p.txt"); },
                               "p.txt", {"expected 16 numbers, got 15"}));
  EXPECT_TRUE(ThrowsInputError(
      [] { ParseMatrix4Txt(std::string(16, '1') + std::string(100000, ' ') + "1e999", "p.txt"); },
      "p.txt", {"expected 16 numbers, got 2"}));
  const Mat4 m = ParseMatrix4Txt("1 0 0 0.5\n0 1 0 0\n0 0 1 2\n0 0 0 1\n", "p.txt");
  EXPECT_EQ(m(0, 3), 0.5);
  EXPECT_EQ(m(2, 3), 2.0);
}

}  // namespace
}  // namespace grcpose
