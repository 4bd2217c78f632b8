#include "grcpose/track/depth_scale.h"

#include <gtest/gtest.h>

#include <limits>

#include "grcpose/core/error.h"
#include "grcpose/core/rng.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using testing::TestSeed;

// A metric cam_from_model seen through depth of global scale k: every camera-frame point is k
// times farther, i.e. the pose (R, k t, k).
Sim3d InDepthUnits(const Sim3d& metric_cam_from_model, double k) {
  return Sim3d{metric_cam_from_model.rotation, k * metric_cam_from_model.translation, k};
}

TEST(ProxyDepthScale, RecoversMetricPoseWithTheSameProjection) {
  Rng rng(TestSeed(), 0, "depth_scale/recover");
  ProxyDepthScale scale;
  const double k = 1.08;
  std::vector<Sim3d> metric;
  for (int t = 0; t < 20; ++t) {
    Sim3d pose = testing::RandomSim3(rng, 0.2, 1.0, 1.0);
    pose.translation.z() += 0.8;  // in front of the camera
    metric.push_back(pose);
    scale.Observe(InDepthUnits(pose, k), 0.9);
  }
  ASSERT_TRUE(scale.SequenceRatio().has_value());
  EXPECT_DOUBLE_EQ(*scale.SequenceRatio(), k);
  const Vec3 x_model(0.01, -0.02, 0.03);
  for (const Sim3d& pose : metric) {
    const Sim3d depth_units = InDepthUnits(pose, k);
    const Sim3d back = scale.ToMetric(depth_units);
    EXPECT_EQ(back.scale, 1.0);
    EXPECT_LT((back.translation - pose.translation).norm(), 1e-12);
    // The image is unchanged: the depth-unit pose projects x_model where the metric one does.
    const Vec3 a = depth_units * x_model, b = pose * x_model;
    EXPECT_NEAR(a.x() / a.z(), b.x() / b.z(), 1e-12);
    EXPECT_NEAR(a.y() / a.z(), b.y() / b.z(), 1e-12);
  }
}

TEST(ProxyDepthScale, WeightedMedianIgnoresOutliersAndLowConfidence) {
  ProxyDepthScale scale;
  const Sim3d base{Mat3::Identity(), Vec3(0, 0, 1), 1.0};
  for (double r : {0.93, 0.94, 0.95, 0.96, 0.97}) scale.Observe(InDepthUnits(base, r), 0.8);
  scale.Observe(InDepthUnits(base, 2.5), 0.8);  // a failed frame: one of six, no effect
  scale.Observe(InDepthUnits(base, 0.5), 0.1);  // below min_confidence
  scale.Observe(InDepthUnits(base, 9.0), 1.0);  // implausible
  scale.Observe(InDepthUnits(base, std::numeric_limits<double>::quiet_NaN()), 1.0);
  EXPECT_EQ(scale.num_observed(), 6);
  EXPECT_DOUBLE_EQ(*scale.SequenceRatio(), 0.95);  // lower weighted median of six
}

TEST(ProxyDepthScale, FrameRatioStaysNearTheSequenceRatio) {
  ProxyDepthScaleOptions options;
  options.max_frame_deviation = 0.05;
  ProxyDepthScale scale(options);
  const Sim3d base{Mat3::Identity(), Vec3(0, 0, 1), 1.0};
  EXPECT_FALSE(scale.SequenceRatio().has_value());
  EXPECT_DOUBLE_EQ(scale.FrameRatio(InDepthUnits(base, 1.3)), 1.3);  // nothing else known yet
  scale.Observe(InDepthUnits(base, 1.1), 1.0);
  EXPECT_DOUBLE_EQ(scale.FrameRatio(InDepthUnits(base, 1.12)), 1.12);  // local distortion kept
  EXPECT_DOUBLE_EQ(scale.FrameRatio(InDepthUnits(base, 1.5)), 1.1 * 1.05);
  EXPECT_DOUBLE_EQ(scale.FrameRatio(InDepthUnits(base, 0.5)), 1.1 * 0.95);
  const Sim3d metric = scale.ToMetric(InDepthUnits(base, 1.5));
  EXPECT_TRUE(metric.AllFinite());
}

TEST(ProxyDepthScale, RejectsInvalidOptions) {
  ProxyDepthScaleOptions options;
  options.max_frame_deviation = 1.5;
  EXPECT_FALSE(options.Validate().empty());
  EXPECT_THROW(ProxyDepthScale{options}, OptionsError);
}

}  // namespace
}  // namespace grcpose
