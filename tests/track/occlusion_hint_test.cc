#include "grcpose/track/occlusion_hint.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace grcpose {
namespace {

// The predicted silhouette: a 100 x 80 px rectangle in a 320 x 240 frame.
cv::Mat Silhouette() {
  cv::Mat s = cv::Mat::zeros(240, 320, CV_8U);
  cv::rectangle(s, cv::Rect(100, 80, 100, 80), cv::Scalar(255), cv::FILLED);
  return s;
}

TEST(OcclusionHint, MarksThePartOfThePredictionAnOccluderCovers) {
  const cv::Mat predicted = Silhouette();
  cv::Mat mask = predicted.clone();
  mask(cv::Rect(150, 0, 170, 240)).setTo(0);  // an occluder hides the right half
  const cv::Mat hidden = OcclusionHint(mask, predicted);
  ASSERT_FALSE(hidden.empty());
  EXPECT_EQ(cv::countNonZero(hidden & mask), 0);
  // The covered half, plus the grown border (5% of 100 px = 5 px) around the prediction.
  cv::Mat covered = predicted.clone();
  covered(cv::Rect(0, 0, 150, 240)).setTo(0);
  EXPECT_EQ(cv::countNonZero(covered & ~hidden), 0);
  EXPECT_LT(cv::countNonZero(hidden), 1.6 * cv::countNonZero(covered));
}

TEST(OcclusionHint, NoHintWhenTheMaskIsWholeOrElsewhereOrTheHintIsOff) {
  const cv::Mat predicted = Silhouette();
  EXPECT_TRUE(OcclusionHint(predicted, predicted).empty());  // nothing is missing
  cv::Mat moved = cv::Mat::zeros(predicted.size(), CV_8U);   // a small mask away from it
  cv::rectangle(moved, cv::Rect(10, 10, 40, 40), cv::Scalar(255), cv::FILLED);
  EXPECT_TRUE(OcclusionHint(moved, predicted).empty());
  cv::Mat half = predicted.clone();
  half(cv::Rect(150, 0, 170, 240)).setTo(0);
  OcclusionHintOptions off;
  off.enabled = false;
  EXPECT_TRUE(OcclusionHint(half, predicted, off).empty());
  EXPECT_TRUE(OcclusionHint(cv::Mat::zeros(predicted.size(), CV_8U), predicted).empty());
  EXPECT_TRUE(OcclusionHint(half, cv::Mat()).empty());
}

TEST(OcclusionHintOptions, ValidateRejectsBadValues) {
  EXPECT_TRUE(OcclusionHintOptions{}.Validate().empty());
  OcclusionHintOptions o;
  o.max_area_ratio = 0;
  EXPECT_FALSE(o.Validate().empty());
  o = {};
  o.min_inside = std::nan("");
  EXPECT_FALSE(o.Validate().empty());
  o = {};
  o.grow_rel = -1;
  EXPECT_FALSE(o.Validate().empty());
  o = {};
  o.min_confidence = 2;
  EXPECT_FALSE(o.Validate().empty());
}

}  // namespace
}  // namespace grcpose
