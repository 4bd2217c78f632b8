#pragma once

#include <filesystem>
#include <opencv2/core.hpp>

namespace grcpose {

// Image reading with full validation; every failure throws InputError naming the path
// (missing, truncated or corrupt, wrong channel count or bit depth, unexpected size).
// expected_size (width, height) of 0 means "any".
cv::Mat ReadColorImage(const std::filesystem::path& path, cv::Size expected_size = {});  // CV_8UC3 BGR
// The stored values of a depth PNG: CV_16UC1, checked like ReadDepthImage (no scaling).
cv::Mat ReadDepthPngValues(const std::filesystem::path& path, cv::Size expected_size = {});
// Depth PNG (uint16) scaled to metres: value * depth_scale_mm / 1000; 0 stays 0 (no reading).
cv::Mat ReadDepthImage(const std::filesystem::path& path, double depth_scale_mm,
                       cv::Size expected_size = {});  // CV_32F metres
cv::Mat ReadMaskImage(const std::filesystem::path& path, cv::Size expected_size = {});  // CV_8U 0/255

// Atomic writers (temporary + rename). Depth is written as uint16 PNG of round(z_m*1000/depth_scale_mm).
void WriteColorImage(const cv::Mat& bgr, const std::filesystem::path& path);
void WriteDepthImage(const cv::Mat& depth_m, double depth_scale_mm, const std::filesystem::path& path);
void WriteMaskImage(const cv::Mat& mask, const std::filesystem::path& path);

}  // namespace grcpose
