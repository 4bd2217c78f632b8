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
  const cv::Mat hidden = OcclusionHint(mask, predicted).hidden;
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

// After the object was unseen its motion is unknown: the silhouette moves to hold the mask.
TEST(OcclusionHint, ASearchedPlacementHoldsAMaskTheObjectMovedWith) {
  const cv::Mat predicted = Silhouette();  // x 100..199
  cv::Mat mask = cv::Mat::zeros(predicted.size(), CV_8U);
  // The visible right half of the object, which moved 20 px to the right: 30% of it lies
  // outside the (grown) prediction.
  cv::rectangle(mask, cv::Rect(170, 80, 50, 80), cv::Scalar(255), cv::FILLED);
  EXPECT_TRUE(OcclusionHint(mask, predicted).empty());
  const OcclusionHintMask hint = OcclusionHint(mask, predicted, {}, 1);
  const cv::Mat& hidden = hint.hidden;
  ASSERT_FALSE(hidden.empty());
  // The object moved 20 px right; the placement search runs on a 4 px grid.
  EXPECT_NEAR(hint.shift_px.x, 20, 4);
  EXPECT_EQ(hint.shift_px.y, 0);
  EXPECT_EQ(cv::countNonZero(hidden & mask), 0);
  // The left half, behind the occluder, is marked; nothing right of the moved silhouette is.
  EXPECT_GT(cv::countNonZero(hidden(cv::Rect(125, 85, 40, 70))), 0.9 * 40 * 70);
  EXPECT_EQ(cv::countNonZero(hidden(cv::Rect(226, 70, 40, 100))), 0);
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
