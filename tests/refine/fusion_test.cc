#include "grcpose/refine/fusion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "grcpose/core/error.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using testing::RotationOfAngle;
using testing::TestSeed;

constexpr double kDeg = M_PI / 180.0;

Sim3d RandomParent(Rng& rng) {
  Sim3d parent = testing::RandomSim3(rng, 1.0, 0.5, 2.0);
  parent.translation.z() += 2.0;
  return parent;
}

TEST(FuseRotationTrustRegion, StaysInsideTheTrustRegionAndKeepsTranslationAndScale) {
  Rng rng(TestSeed());
  for (int trial = 0; trial < 200; ++trial) {
    const Sim3d parent = RandomParent(rng);
    Sim3d update = testing::RandomSim3(rng);
    const double d = rng.Uniform(0.0, 3.0);
    update.rotation = RotationOfAngle(rng, d) * parent.rotation;
    const double eta = rng.Uniform(0.01, 0.5);
    FusionOptions options;
    options.confidence = rng.Uniform(0.0, 1.0);
    const Sim3d fused = FuseRotationTrustRegion(parent, update, eta, options);
    EXPECT_LE(RotationDistance(fused, parent), eta + 1e-9) << "trial " << trial;
    EXPECT_EQ(fused.translation, parent.translation);
    EXPECT_EQ(fused.scale, parent.scale);
    // The fused rotation lies between parent and update on their geodesic.
    EXPECT_NEAR(RotationDistance(fused, parent) + RotationDistance(fused, update), d, 1e-6);
  }
}

TEST(FuseRotationTrustRegion, InsideTheRadiusFullConfidenceReturnsTheUpdateRotation) {
  Rng rng(TestSeed());
  const Sim3d parent = RandomParent(rng);
  Sim3d update = parent;
  update.rotation = RotationOfAngle(rng, 3 * kDeg) * parent.rotation;
  update.translation += Vec3(0.1, 0, 0);
  const Sim3d fused = FuseRotationTrustRegion(parent, update, 5 * kDeg, {});
  EXPECT_LT(RotationDistance(fused, update), 1e-9);
  EXPECT_EQ(fused.translation, parent.translation);
  // Half confidence: about halfway (chordal interpolation is symmetric at w = 1/2).
  FusionOptions half;
  half.confidence = 0.5;
  const Sim3d halfway = FuseRotationTrustRegion(parent, update, 5 * kDeg, half);
  EXPECT_NEAR(RotationDistance(halfway, parent), 1.5 * kDeg, 1e-9);
}

TEST(FuseRotationTrustRegion, ReturnsTheParentBelowTheMinimumSupportOrOutsideTheRegion) {
  Rng rng(TestSeed());
  const Sim3d parent = RandomParent(rng);
  Sim3d update = parent;
  update.rotation = RotationOfAngle(rng, 10 * kDeg) * parent.rotation;
  FusionOptions options;
  options.min_support_radius_rad = 2 * kDeg;
  EXPECT_EQ(FuseRotationTrustRegion(parent, update, 1 * kDeg, options).rotation, parent.rotation);
  EXPECT_EQ(FuseRotationTrustRegion(parent, update, 0.0, {}).rotation, parent.rotation);
  options.reject_beyond_factor = 2.0;  // update at 10 deg > 2 * 4 deg
  EXPECT_EQ(FuseRotationTrustRegion(parent, update, 4 * kDeg, options).rotation, parent.rotation);
  EXPECT_EQ(RotationFusionWeight(parent.rotation, update.rotation, 4 * kDeg, options), 0.0);
  // Without rejection eq. A6 shrinks the weight to eta / d and the output sits at most eta out.
  options.reject_beyond_factor = std::numeric_limits<double>::infinity();
  EXPECT_NEAR(RotationFusionWeight(parent.rotation, update.rotation, 4 * kDeg, options), 0.4, 1e-9);
  EXPECT_LE(RotationDistance(FuseRotationTrustRegion(parent, update, 4 * kDeg, options), parent),
            4 * kDeg + 1e-9);
  // Zero confidence keeps the parent.
  options.confidence = 0;
  EXPECT_EQ(FuseRotationTrustRegion(parent, update, 20 * kDeg, options).rotation, parent.rotation);
}

TEST(SupportRadius, IsTheWeightedRmsGeodesicDistance) {
  Rng rng(TestSeed());
  const Mat3 parent = testing::RandomRotation(rng);
  const std::vector<Mat3> rotations = {parent, RotationOfAngle(rng, 0.1) * parent,
                                       RotationOfAngle(rng, 0.3) * parent};
  const std::vector<double> weights = {2, 1, 1};  // normalised to 0.5, 0.25, 0.25
  EXPECT_NEAR(SupportRadius(rotations, weights, parent), std::sqrt(0.25 * 0.01 + 0.25 * 0.09),
              1e-9);
  EXPECT_EQ(SupportRadius({}, {}, parent), 0.0);
  const std::vector<double> short_weights = {1};
  EXPECT_THROW(SupportRadius(rotations, short_weights, parent), std::invalid_argument);
}

TEST(FusionConfidence, FollowsEquationA6) {
  EXPECT_NEAR(FusionConfidence(0.81, 0.0), 0.9, 1e-12);
  EXPECT_NEAR(FusionConfidence(1.0, 0.75), 0.5, 1e-12);
  EXPECT_EQ(FusionConfidence(1.0, 1.0), 0.0);
  EXPECT_EQ(FusionConfidence(-1.0, 0.0), 0.0);
}

TEST(FusionOptions, ValidateRejectsBadValues) {
  EXPECT_TRUE(FusionOptions{}.Validate().empty());
  FusionOptions bad;
  bad.confidence = 1.5;
  EXPECT_FALSE(bad.Validate().empty());
  EXPECT_THROW(FuseRotationTrustRegion({}, {}, 0.1, bad), OptionsError);
  bad = {};
  bad.min_support_radius_rad = -1;
  EXPECT_FALSE(bad.Validate().empty());
  bad = {};
  bad.reject_beyond_factor = 0;
  EXPECT_FALSE(bad.Validate().empty());
}

}  // namespace
}  // namespace grcpose
