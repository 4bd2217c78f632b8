#include "grcpose/io/image_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>

#include "io/io_testing.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;
using testing::ListDir;
using testing::ReadRaw;
using testing::ThrowsInputError;
using testing::WriteRaw;

cv::Mat RandomColor(int width, int height, uint64_t seed) {
  Rng rng(seed);
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at<cv::Vec3b>(y, x) = cv::Vec3b(rng.UniformInt(256), rng.UniformInt(256),
                                            rng.UniformInt(256));
    }
  }
  return image;
}

bool SameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST(ColorImage, PngRoundTripsExactly) {
  const fs::path dir = testing::TempDir();
  const cv::Mat image = RandomColor(40, 30, testing::TestSeed());
  WriteColorImage(image, dir / "a.png");
  const cv::Mat read = ReadColorImage(dir / "a.png", cv::Size(40, 30));
  EXPECT_TRUE(SameImage(read, image));
  EXPECT_EQ(ListDir(dir), std::vector<std::string>{"a.png"});
}

TEST(ColorImage, JpegAndGrayInputsComeBackAsBgr) {
  const fs::path dir = testing::TempDir();
  const cv::Mat image(24, 32, CV_8UC3, cv::Scalar(30, 120, 200));
  WriteColorImage(image, dir / "a.jpg");
  const cv::Mat jpg = ReadColorImage(dir / "a.jpg");
  ASSERT_EQ(jpg.type(), CV_8UC3);
  EXPECT_LE(cv::norm(jpg, image, cv::NORM_INF), 4.0);
  cv::imwrite((dir / "gray.png").string(), cv::Mat(24, 32, CV_8UC1, cv::Scalar(77)));
  const cv::Mat gray = ReadColorImage(dir / "gray.png");
  ASSERT_EQ(gray.type(), CV_8UC3);
  EXPECT_EQ(gray.at<cv::Vec3b>(5, 5), cv::Vec3b(77, 77, 77));
}

TEST(ColorImage, MissingFile) {
  const fs::path path = testing::TempDir() / "none.png";
  EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(path); }, path, {"file not found"}));
}

TEST(ColorImage, SizeMismatch) {
  const fs::path path = testing::TempDir() / "small.png";
  WriteColorImage(RandomColor(320, 240, 1), path);
  EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(path, cv::Size(640, 480)); }, path,
                               {"size 320x240 does not match expected 640x480"}));
}

TEST(ColorImage, TruncatedPngIsDetected) {
  const fs::path dir = testing::TempDir();
  WriteColorImage(RandomColor(64, 48, 2), dir / "full.png");
  const std::string bytes = ReadRaw(dir / "full.png");
  // Cut anywhere: inside the image data, and just the IEND chunk (which libpng tolerates).
  for (const size_t keep : {bytes.size() / 2, bytes.size() - 12, bytes.size() - 1, size_t{40}}) {
    const fs::path path = dir / ("cut" + std::to_string(keep) + ".png");
    WriteRaw(path, std::string_view(bytes).substr(0, keep));
    EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(path); }, path,
                                 {"cannot decode image (truncated or corrupt)"}))
        << keep;
  }
}

TEST(ColorImage, TruncatedJpegIsDetected) {
  const fs::path dir = testing::TempDir();
  WriteColorImage(RandomColor(64, 48, 3), dir / "full.jpg");
  const std::string bytes = ReadRaw(dir / "full.jpg");
  const fs::path path = dir / "cut.jpg";
  WriteRaw(path, std::string_view(bytes).substr(0, bytes.size() * 3 / 4));
  EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(path); }, path,
                               {"cannot decode image (truncated or corrupt)"}));
}

TEST(ColorImage, GarbageAndEmptyFilesAreCorrupt) {
  const fs::path dir = testing::TempDir();
  WriteRaw(dir / "garbage.png", "this is not an image at all");
  EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(dir / "garbage.png"); }, dir / "garbage.png",
                               {"cannot decode image"}));
  WriteRaw(dir / "empty.png", "");
  EXPECT_TRUE(ThrowsInputError([&] { ReadColorImage(dir / "empty.png"); }, dir / "empty.png",
                               {"cannot decode image", "empty file"}));
}

TEST(DepthImage, RoundTripsMillimetreQuantisedDepth) {
  const fs::path path = testing::TempDir() / "depth.png";
  const double scale = 0.1;  // 0.1 mm per unit
  cv::Mat depth(3, 4, CV_32F);
  const float values[12] = {0.5f, 1.0f, 1.2345f, 0.0f, 2.0f, 6.5535f, 0.0001f, 0.25f,
                            1.5f, 0.3f, 0.75f,   3.0f};
  for (int i = 0; i < 12; ++i) depth.at<float>(i / 4, i % 4) = values[i];
  WriteDepthImage(depth, scale, path);
  const cv::Mat raw = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(raw.type(), CV_16UC1);
  EXPECT_EQ(raw.at<uint16_t>(0, 0), 5000);   // 0.5 m = 500 mm = 5000 units of 0.1 mm
  EXPECT_EQ(raw.at<uint16_t>(0, 2), 12345);
  EXPECT_EQ(raw.at<uint16_t>(1, 1), 65535);
  EXPECT_EQ(raw.at<uint16_t>(1, 2), 1);
  const cv::Mat stored = ReadDepthPngValues(path, cv::Size(4, 3));
  ASSERT_EQ(stored.type(), CV_16UC1);
  EXPECT_EQ(cv::countNonZero(stored != raw), 0);
  EXPECT_THROW(ReadDepthPngValues(path, cv::Size(5, 3)), InputError);
  const cv::Mat read = ReadDepthImage(path, scale, cv::Size(4, 3));
  ASSERT_EQ(read.type(), CV_32F);
  for (int i = 0; i < 12; ++i) {
    const uint16_t v = raw.at<uint16_t>(i / 4, i % 4);
    EXPECT_EQ(read.at<float>(i / 4, i % 4), static_cast<float>(v * scale / 1000.0));
    EXPECT_NEAR(read.at<float>(i / 4, i % 4), values[i], 1e-4);
  }
}

TEST(DepthImage, InvalidDepthBecomesZeroAndLargeDepthSaturates) {
  const fs::path path = testing::TempDir() / "depth.png";
  cv::Mat depth(1, 6, CV_32F);
  depth.at<float>(0, 0) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(0, 1) = std::numeric_limits<float>::infinity();
  depth.at<float>(0, 2) = -1.0f;
  depth.at<float>(0, 3) = 0.0f;
  depth.at<float>(0, 4) = 1000.0f;     // 1e6 mm: beyond uint16
  depth.at<float>(0, 5) = 0.0004f;     // 0.4 mm rounds to 0 (no reading)
  WriteDepthImage(depth, 1.0, path);
  const cv::Mat raw = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(raw.type(), CV_16UC1);
  EXPECT_EQ(raw.at<uint16_t>(0, 0), 0);
  EXPECT_EQ(raw.at<uint16_t>(0, 1), 0);
  EXPECT_EQ(raw.at<uint16_t>(0, 2), 0);
  EXPECT_EQ(raw.at<uint16_t>(0, 3), 0);
  EXPECT_EQ(raw.at<uint16_t>(0, 4), 65535);
  EXPECT_EQ(raw.at<uint16_t>(0, 5), 0);
}

TEST(DepthImage, ScalesByDepthScale) {
  const fs::path path = testing::TempDir() / "depth.png";
  cv::Mat raw(2, 2, CV_16U, cv::Scalar(1000));
  raw.at<uint16_t>(1, 1) = 0;
  cv::imwrite(path.string(), raw);
  const cv::Mat m1 = ReadDepthImage(path, 1.0);
  EXPECT_EQ(m1.at<float>(0, 0), 1.0f);
  EXPECT_EQ(m1.at<float>(1, 1), 0.0f);
  const cv::Mat m01 = ReadDepthImage(path, 0.1);
  EXPECT_EQ(m01.at<float>(0, 0), static_cast<float>(1000 * 0.1 / 1000.0));
}

TEST(DepthImage, RejectsEightBitMultiChannelAndJpeg) {
  const fs::path dir = testing::TempDir();
  cv::imwrite((dir / "d8.png").string(), cv::Mat(4, 4, CV_8UC1, cv::Scalar(9)));
  EXPECT_TRUE(ThrowsInputError([&] { ReadDepthImage(dir / "d8.png", 1.0); }, dir / "d8.png",
                               {"depth must be 16-bit single-channel, got 8-bit 1-channel"}));
  cv::imwrite((dir / "d16c3.png").string(), cv::Mat(4, 4, CV_16UC3, cv::Scalar(9, 9, 9)));
  EXPECT_TRUE(ThrowsInputError([&] { ReadDepthImage(dir / "d16c3.png", 1.0); },
                               dir / "d16c3.png", {"got 16-bit unsigned 3-channel"}));
  cv::imwrite((dir / "d.jpg").string(), cv::Mat(4, 4, CV_8UC1, cv::Scalar(9)));
  EXPECT_TRUE(ThrowsInputError([&] { ReadDepthImage(dir / "d.jpg", 1.0); }, dir / "d.jpg",
                               {"not a PNG"}));
  cv::imwrite((dir / "ok.png").string(), cv::Mat(4, 4, CV_16UC1, cv::Scalar(9)));
  EXPECT_TRUE(ThrowsInputError([&] { ReadDepthImage(dir / "ok.png", 1.0, cv::Size(8, 4)); },
                               dir / "ok.png", {"size 4x4 does not match expected 8x4"}));
  const std::string bytes = ReadRaw(dir / "ok.png");
  WriteRaw(dir / "cut.png", std::string_view(bytes).substr(0, bytes.size() - 5));
  EXPECT_TRUE(ThrowsInputError([&] { ReadDepthImage(dir / "cut.png", 1.0); }, dir / "cut.png",
                               {"truncated or corrupt"}));
}

TEST(MaskImage, AnyNonZeroChannelIsForeground) {
  const fs::path dir = testing::TempDir();
  cv::Mat gray(2, 3, CV_8UC1, cv::Scalar(0));
  gray.at<uint8_t>(0, 1) = 1;
  gray.at<uint8_t>(1, 2) = 200;
  cv::imwrite((dir / "gray.png").string(), gray);
  const cv::Mat m = ReadMaskImage(dir / "gray.png", cv::Size(3, 2));
  ASSERT_EQ(m.type(), CV_8UC1);
  EXPECT_EQ(m.at<uint8_t>(0, 0), 0);
  EXPECT_EQ(m.at<uint8_t>(0, 1), 255);
  EXPECT_EQ(m.at<uint8_t>(1, 2), 255);
  EXPECT_EQ(cv::countNonZero(m), 2);

  cv::Mat color(2, 2, CV_8UC3, cv::Scalar(0, 0, 0));
  color.at<cv::Vec3b>(1, 0) = cv::Vec3b(0, 0, 1);  // converts to gray 0, still foreground
  cv::imwrite((dir / "color.png").string(), color);
  const cv::Mat mc = ReadMaskImage(dir / "color.png");
  ASSERT_EQ(mc.type(), CV_8UC1);
  EXPECT_EQ(mc.at<uint8_t>(1, 0), 255);
  EXPECT_EQ(cv::countNonZero(mc), 1);

  cv::Mat rgba(2, 2, CV_8UC4, cv::Scalar(0, 0, 0, 255));  // opaque black = background
  rgba.at<cv::Vec4b>(0, 1) = cv::Vec4b(255, 255, 255, 255);
  cv::imwrite((dir / "rgba.png").string(), rgba);
  const cv::Mat ma = ReadMaskImage(dir / "rgba.png");
  EXPECT_EQ(cv::countNonZero(ma), 1);
  EXPECT_EQ(ma.at<uint8_t>(0, 1), 255);
}

TEST(MaskImage, RejectsSixteenBitAndWrongSize) {
  const fs::path dir = testing::TempDir();
  cv::imwrite((dir / "m16.png").string(), cv::Mat(4, 4, CV_16UC1, cv::Scalar(1)));
  EXPECT_TRUE(ThrowsInputError([&] { ReadMaskImage(dir / "m16.png"); }, dir / "m16.png",
                               {"mask must be 8-bit"}));
  cv::imwrite((dir / "m.png").string(), cv::Mat(4, 4, CV_8UC1, cv::Scalar(1)));
  EXPECT_TRUE(ThrowsInputError([&] { ReadMaskImage(dir / "m.png", cv::Size(4, 5)); },
                               dir / "m.png", {"size 4x4 does not match expected 4x5"}));
  EXPECT_TRUE(ThrowsInputError([&] { ReadMaskImage(dir / "none.png"); }, dir / "none.png",
                               {"file not found"}));
}

TEST(MaskImage, WriterStoresZeroOr255) {
  const fs::path path = testing::TempDir() / "mask.png";
  cv::Mat mask(2, 2, CV_8UC1, cv::Scalar(0));
  mask.at<uint8_t>(0, 0) = 3;
  WriteMaskImage(mask, path);
  const cv::Mat raw = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(raw.at<uint8_t>(0, 0), 255);
  EXPECT_EQ(raw.at<uint8_t>(1, 1), 0);
}

TEST(ImageWriters, FailedWriteLeavesNoPartialFile) {
  const fs::path dir = testing::TempDir();
  const cv::Mat image = RandomColor(8, 8, 4);
  EXPECT_TRUE(ThrowsInputError([&] { WriteColorImage(image, dir / "a.xyz"); }, dir / "a.xyz",
                               {"cannot encode image"}));
  EXPECT_TRUE(ThrowsInputError([&] { WriteDepthImage(cv::Mat(2, 2, CV_32F, 1.0), 1.0, dir / "d.jpg"); },
                               dir / "d.jpg", {"16-bit PNG"}));
  EXPECT_TRUE(ThrowsInputError([&] { WriteColorImage(cv::Mat(2, 2, CV_8UC1), dir / "g.png"); },
                               dir / "g.png", {"CV_8UC3"}));
  EXPECT_TRUE(ListDir(dir).empty());
  // Replacing an existing image that cannot be replaced keeps nothing half-written beside it.
  fs::create_directories(dir / "busy.png" / "child");
  EXPECT_TRUE(ThrowsInputError([&] { WriteColorImage(image, dir / "busy.png"); }, dir / "busy.png",
                               {"rename"}));
  EXPECT_EQ(ListDir(dir), std::vector<std::string>{"busy.png"});
}

}  // namespace
}  // namespace grcpose
