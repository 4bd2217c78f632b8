#include "grcpose/track/morphology.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

namespace grcpose {
namespace {

cv::Mat CvDilate(const cv::Mat& mask, int radius) {
  cv::Mat out;
  cv::dilate(
      mask != 0, out,
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1)));
  return out;
}

int Differing(const cv::Mat& a, const cv::Mat& b) { return cv::countNonZero(a != b); }

// Sparse points, blobs and a dense noise field, in an image with odd sides, for radii from 1 to
// beyond the image: the same pixels as cv::dilate with the elliptic element.
TEST(DilateByEllipse, EqualsCvDilateWithTheEllipticElement) {
  std::mt19937 rng(5);
  for (const double density : {0.001, 0.02, 0.5}) {
    cv::Mat mask(53, 71, CV_8U, cv::Scalar(0));
    std::uniform_real_distribution<double> u(0, 1);
    for (int y = 0; y < mask.rows; ++y) {
      for (int x = 0; x < mask.cols; ++x) {
        if (u(rng) < density) mask.at<uint8_t>(y, x) = 1 + rng() % 255;
      }
    }
    cv::circle(mask, {20, 30}, 9, cv::Scalar(255), cv::FILLED);
    for (const int radius : {1, 2, 3, 4, 5, 7, 10, 13, 20, 31, 60, 90}) {
      EXPECT_EQ(Differing(DilateByEllipse(mask, radius), CvDilate(mask, radius)), 0)
          << "density " << density << ", radius " << radius;
    }
  }
}

TEST(DilateByEllipse, WorksOnAViewAndOnEdgeCases) {
  cv::Mat image(40, 50, CV_8U, cv::Scalar(0));
  image.at<uint8_t>(5, 5) = 255;  // outside the view: not dilated into it
  image.at<uint8_t>(20, 30) = 255;
  const cv::Mat view = image(cv::Rect(10, 10, 30, 25));
  for (const int radius : {6, 16}) {
    EXPECT_EQ(Differing(DilateByEllipse(view, radius), CvDilate(view, radius)), 0) << radius;
  }
  EXPECT_EQ(cv::countNonZero(DilateByEllipse(cv::Mat::zeros(9, 9, CV_8U), 4)), 0);
  const cv::Mat same = DilateByEllipse(image, 0);
  EXPECT_EQ(cv::countNonZero(same), 2);
  EXPECT_EQ(same.at<uint8_t>(20, 30), 255);
}

}  // namespace
}  // namespace grcpose
