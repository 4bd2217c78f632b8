#include "grcpose/refine/refine.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "grcpose/core/error.h"
#include "grcpose/mesh/mesh.h"
#include "grcpose/refine/refine_terms.h"
#include "refine/refine_testing.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using testing::Sim3Near;
using testing::TestSeed;

constexpr double kDeg = M_PI / 180.0;

const Mesh& Box() { return testing::RefineTestBox(); }

struct Scene {
  PinholeCamera camera = testing::VgaCamera();
  Sim3d truth = testing::ObjectPoseInFront();
  testing::SyntheticFrame frame;
  RefineInput Input() const {
    RefineInput input;
    input.camera = camera;
    input.mask = frame.mask;
    input.depth = frame.depth;
    input.bgr = frame.bgr;
    input.mesh = &Box();
    return input;
  }
};

Scene CleanScene(const Sim3d& truth = testing::ObjectPoseInFront()) {
  Scene scene;
  scene.truth = truth;
  scene.frame = testing::RenderSyntheticFrame(Box(), truth, scene.camera);
  return scene;
}

double RotationErrorDeg(const Sim3d& a, const Sim3d& b) { return RotationDistance(a, b) / kDeg; }

TEST(RefinePose, CleanRgbdConvergesFromFiveDegreesAndOneCentimetre) {
  Rng rng(TestSeed());
  const Scene scene = CleanScene();
  for (int trial = 0; trial < 5; ++trial) {
    const Sim3d start = testing::PerturbPose(rng, scene.truth, 5 * kDeg, 0.01);
    const RefineResult result = RefinePose(scene.Input(), start, {});
    EXPECT_TRUE(result.accepted) << result.message;
    EXPECT_LT(result.loss_after, result.loss_before);
    EXPECT_THAT(result.cam_from_obj, Sim3Near(scene.truth, 1.0, 0.002, 1e-12)) << "trial " << trial;
    EXPECT_GT(result.num_depth_points, 100);
    EXPECT_GT(result.num_contour_points, 50);
    EXPECT_GT(result.num_color_points, 100);
    // The box is a closed outward surface: skipping back faces gives the same answer.
    RefineOptions closed;
    closed.closed_surface = true;
    EXPECT_THAT(RefinePose(scene.Input(), start, closed).cam_from_obj,
                Sim3Near(result.cam_from_obj, 1e-6, 1e-9, 1e-12));
  }
}

// The frame estimator prepares the mask's SDF and the chromaticity once for all the modes it
// refines. With the object well inside every start's region the SDF is the same there, so each
// refinement is the one it would be on its own; a prepared frame that does not cover a start's
// region is not used.
TEST(RefinePose, APreparedFrameForSeveralStartsGivesTheSameRefinements) {
  Rng rng(TestSeed());
  const Scene scene = CleanScene();
  const RefineInput input = scene.Input();
  std::vector<Sim3d> starts;
  for (int k = 0; k < 4; ++k)
    starts.push_back(testing::PerturbPose(rng, scene.truth, 4 * kDeg, 0.008));
  const PreparedRefineFrame prepared = PrepareRefineFrame(input, starts);
  ASSERT_NE(prepared.data, nullptr);
  for (const Sim3d& start : starts) {
    const RefineResult own = RefinePose(input, start, {});
    const RefineResult shared = RefinePose(input, start, {}, prepared);
    EXPECT_TRUE(shared.accepted) << shared.message;
    EXPECT_EQ(shared.cam_from_obj.ToMatrix(), own.cam_from_obj.ToMatrix());
    EXPECT_EQ(shared.loss_after, own.loss_after);
  }
  Sim3d far = scene.truth;
  far.translation.x() += 0.15;  // its region lies mostly outside the prepared one
  const PreparedRefineFrame elsewhere = PrepareRefineFrame(input, {far});
  EXPECT_EQ(RefinePose(input, starts[0], {}, elsewhere).cam_from_obj.ToMatrix(),
            RefinePose(input, starts[0], {}).cam_from_obj.ToMatrix());
  // Nothing to measure: no prepared frame.
  RefineInput empty = input;
  empty.mask.release();
  empty.depth.release();
  EXPECT_EQ(PrepareRefineFrame(empty, starts).data, nullptr);
}

// Mask boundary eroded on one side and dilated on the other, random blobs added and removed;
// depth zeroed in patches covering about 20% of the object plus 1 mm noise.
Scene NoisyScene(Rng& rng) {
  Scene scene = CleanScene();
  cv::Mat& mask = scene.frame.mask;
  cv::Mat dilated, eroded;
  cv::dilate(mask, dilated, cv::Mat(), cv::Point(-1, -1), 2);
  cv::erode(mask, eroded, cv::Mat(), cv::Point(-1, -1), 2);
  dilated.colRange(0, 320).copyTo(mask.colRange(0, 320));
  eroded.colRange(320, 640).copyTo(mask.colRange(320, 640));
  const cv::Rect box = cv::boundingRect(mask);
  for (int k = 0; k < 6; ++k) {
    const cv::Point centre(box.x + static_cast<int>(rng.UniformInt(box.width)),
                           box.y + static_cast<int>(rng.UniformInt(box.height)));
    cv::circle(mask, centre, 3 + static_cast<int>(rng.UniformInt(5)), cv::Scalar(k % 2 ? 255 : 0),
               cv::FILLED);
  }
  cv::Mat& depth = scene.frame.depth;
  const int object_pixels = cv::countNonZero(depth);
  while (cv::countNonZero(depth) > 0.8 * object_pixels) {
    const int w = 8 + static_cast<int>(rng.UniformInt(16)),
              h = 8 + static_cast<int>(rng.UniformInt(16));
    const cv::Rect patch(box.x + static_cast<int>(rng.UniformInt(box.width)),
                         box.y + static_cast<int>(rng.UniformInt(box.height)), w, h);
    depth(patch & cv::Rect(0, 0, depth.cols, depth.rows)).setTo(0);
  }
  for (int y = 0; y < depth.rows; ++y) {
    float* row = depth.ptr<float>(y);
    for (int x = 0; x < depth.cols; ++x) {
      if (row[x] > 0) row[x] += static_cast<float>(rng.Normal(0, 0.001));
    }
  }
  return scene;
}

TEST(RefinePose, NoisyMaskAndDepthHolesConvergeWithinTwoDegreesAndFiveMillimetres) {
  Rng rng(TestSeed());
  for (int trial = 0; trial < 4; ++trial) {
    const Scene scene = NoisyScene(rng);
    const Sim3d start = testing::PerturbPose(rng, scene.truth, 5 * kDeg, 0.01);
    RefineOptions options;
    const RefineResult result = RefinePose(scene.Input(), start, options);
    EXPECT_TRUE(result.accepted) << result.message;
    EXPECT_THAT(result.cam_from_obj, Sim3Near(scene.truth, 2.0, 0.005, 1e-12)) << "trial " << trial;
  }
}

// Random starts from near to far off; on every other start a dominant temporal prior pulls
// the pose away from the measurements, which the accept rule must catch.
TEST(RefinePose, AcceptRuleNeverReturnsALargerLoss) {
  Rng rng(TestSeed());
  const Scene scene = NoisyScene(rng);
  int rejected = 0, accepted = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const double angle = trial < 4 ? 5 * kDeg : trial < 8 ? 20 * kDeg : 60 * kDeg;
    const double shift = trial < 4 ? 0.01 : trial < 8 ? 0.03 : 0.08;
    const Sim3d start = testing::PerturbPose(rng, scene.truth, angle, shift);
    RefineInput input = scene.Input();
    RefineOptions options;
    options.iterations = 20;
    const bool misleading_prior = trial % 2 == 1;
    if (misleading_prior) {
      input.cam_from_obj_temporal = testing::PerturbPose(rng, start, 15 * kDeg, 0.03);
      options.w_temp = 1000;
    }
    const RefineResult result = RefinePose(input, start, options);
    ASSERT_TRUE(std::isfinite(result.loss_before) && std::isfinite(result.loss_after));
    EXPECT_LE(result.loss_after, result.loss_before) << "trial " << trial;
    if (!misleading_prior && trial < 4) {
      EXPECT_TRUE(result.accepted) << "trial " << trial;
    }
    if (result.accepted) {
      ++accepted;
      continue;
    }
    ++rejected;
    EXPECT_EQ(result.cam_from_obj.rotation, start.rotation);
    EXPECT_EQ(result.cam_from_obj.translation, start.translation);
    EXPECT_EQ(result.loss_after, result.loss_before);
  }
  EXPECT_GT(rejected, 0);
  EXPECT_GT(accepted, 0);
}

TEST(RefinePose, ObjectCutByTheImageBorderConverges) {
  Rng rng(TestSeed());
  Sim3d truth = testing::ObjectPoseInFront();
  truth.translation.x() = 0.3;  // centre projects to u = 620 of 640
  const Scene scene = CleanScene(truth);
  for (int trial = 0; trial < 3; ++trial) {
    const Sim3d start = testing::PerturbPose(rng, truth, 3 * kDeg, 0.005);
    const RefineResult result = RefinePose(scene.Input(), start, {});
    EXPECT_TRUE(result.accepted) << result.message;
    EXPECT_THAT(result.cam_from_obj, Sim3Near(truth, 1.0, 0.002, 1e-12)) << "trial " << trial;
  }
}

// The shared YCB mustard bottle (15.7k faces, uniform grey vertex colours, so the colour term
// carries no information): measured depth and mask of the true pose, starts 5 deg / 1 cm off,
// default 10 iterations.
TEST(RefinePose, RealMeshConvergesOnCleanRgbd) {
  const Mesh mesh =
      LoadMesh(testing::SharedDataPath("meshes/ycb_mustard_bottle/mustard_bottle.obj"));
  const PinholeCamera camera = testing::VgaCamera();
  const Sim3d truth = testing::ObjectPoseInFront();
  const testing::SyntheticFrame frame = testing::RenderSyntheticFrame(mesh, truth, camera);
  RefineInput input;
  input.camera = camera;
  input.mask = frame.mask;
  input.depth = frame.depth;
  input.bgr = frame.bgr;
  input.mesh = &mesh;
  Rng rng(TestSeed());
  for (int trial = 0; trial < 3; ++trial) {
    const Sim3d start = testing::PerturbPose(rng, truth, 5 * kDeg, 0.01);
    const RefineResult result = RefinePose(input, start, {});
    EXPECT_TRUE(result.accepted) << result.message;
    EXPECT_THAT(result.cam_from_obj, Sim3Near(truth, 1.0, 0.002, 1e-12)) << "trial " << trial;
  }
}

TEST(RefinePose, ZeroIterationsReturnTheStart) {
  const Scene scene = CleanScene();
  Rng rng(TestSeed());
  const Sim3d start = testing::PerturbPose(rng, scene.truth, 5 * kDeg, 0.01);
  RefineOptions options;
  options.iterations = 0;
  const RefineResult result = RefinePose(scene.Input(), start, options);
  EXPECT_FALSE(result.accepted);
  EXPECT_EQ(result.cam_from_obj.rotation, start.rotation);
  EXPECT_EQ(result.renders, 0);
}

TEST(RefinePose, RecoversScaleOfAGeneratedMeshWithDepth) {
  Rng rng(TestSeed());
  Sim3d truth = testing::ObjectPoseInFront();
  truth.scale = 0.8;
  const Scene scene = CleanScene(truth);
  for (int trial = 0; trial < 3; ++trial) {
    Sim3d start = testing::PerturbPose(rng, truth, 2 * kDeg, 0.003);
    start.scale = 1.0;
    RefineOptions options;
    options.estimate_scale = true;
    options.iterations = 20;
    const RefineResult result = RefinePose(scene.Input(), start, options);
    EXPECT_TRUE(result.accepted) << result.message;
    EXPECT_NEAR(result.cam_from_obj.scale / truth.scale, 1.0, 0.02) << "trial " << trial;
    EXPECT_THAT(result.cam_from_obj, Sim3Near(truth, 2.0, 0.005, 0.02));
  }
}

TEST(RefinePose, RgbOnlySilhouetteAndColourReduceTheError) {
  Rng rng(TestSeed());
  const Scene scene = CleanScene();
  for (int trial = 0; trial < 4; ++trial) {
    Sim3d start = testing::PerturbPose(rng, scene.truth, 3 * kDeg, 0.0);
    const Vec3 lateral = Vec3(rng.Normal(), rng.Normal(), 0).normalized();
    start.translation += 0.005 * lateral;
    RefineInput input = scene.Input();
    input.depth = cv::Mat();
    RefineOptions options;
    options.iterations = 20;
    const RefineResult result = RefinePose(input, start, options);
    EXPECT_TRUE(result.accepted) << result.message;
    EXPECT_EQ(result.num_depth_points, 0);
    EXPECT_LT(RotationErrorDeg(result.cam_from_obj, scene.truth), 0.7 * 3.0) << "trial " << trial;
    EXPECT_LT(TranslationDistance(result.cam_from_obj, scene.truth),
              TranslationDistance(start, scene.truth))
        << "trial " << trial;
  }
}

// RGB only, an occluder hides 45% of the object: contour points in FrameInput::occluded's
// region leave the silhouette term, so the refinement is not pulled onto the visible part.
TEST(RefinePose, OccludedContourPointsDoNotPullTheSilhouette) {
  const Scene scene = CleanScene();
  const cv::Rect box_px = cv::boundingRect(scene.frame.mask);
  const int cut_x = box_px.x + static_cast<int>(0.55 * box_px.width);
  const cv::Rect hidden_part(cut_x, 0, scene.frame.mask.cols - cut_x, scene.frame.mask.rows);
  cv::Mat mask = scene.frame.mask.clone();
  cv::Mat occluded = cv::Mat::zeros(mask.size(), CV_8U);
  occluded(hidden_part).setTo(255, mask(hidden_part));
  mask(hidden_part).setTo(0);
  Rng rng(TestSeed());
  RefineOptions options;
  options.iterations = 20;
  double error_with = 0, error_without = 0;
  for (int trial = 0; trial < 3; ++trial) {
    const Sim3d start = testing::PerturbPose(rng, scene.truth, 2 * kDeg, 0.003);
    RefineInput input = scene.Input();
    input.depth = cv::Mat();
    input.bgr = cv::Mat();
    input.mask = mask;
    const RefineResult without = RefinePose(input, start, options);
    input.occluded = occluded;
    const RefineResult with = RefinePose(input, start, options);
    error_with += TranslationDistance(with.cam_from_obj, scene.truth);
    error_without += TranslationDistance(without.cam_from_obj, scene.truth);
    EXPECT_LT(TranslationDistance(with.cam_from_obj, scene.truth), 0.004) << "trial " << trial;
    EXPECT_LT(RotationErrorDeg(with.cam_from_obj, scene.truth), 2.5) << "trial " << trial;
  }
  EXPECT_LT(error_with, 0.5 * error_without);
}

TEST(RefinePose, TemporalPriorPullsTowardsThePrediction) {
  const Scene scene = CleanScene();
  Rng rng(TestSeed());
  const Sim3d start = testing::PerturbPose(rng, scene.truth, 3 * kDeg, 0.005);
  RefineInput input = scene.Input();
  input.depth = cv::Mat();
  input.bgr = cv::Mat();
  input.cam_from_obj_temporal = start;
  RefineOptions options;
  options.iterations = 20;
  const RefineResult free_result = RefinePose(scene.Input(), start, options);
  options.w_temp = 100;  // a dominant prior at the start keeps the pose there
  options.w_delta = 100;
  const RefineResult held = RefinePose(input, start, options);
  EXPECT_LT(RotationDistance(held.cam_from_obj, start), 0.5 * kDeg);
  EXPECT_GT(RotationDistance(free_result.cam_from_obj, start), 1.5 * kDeg);
  EXPECT_GE(held.terms_after.temp, 0);
}

TEST(RefinePose, NoMeasurementTermsReturnTheStartWithoutNaN) {
  const Scene scene = CleanScene();
  RefineInput input = scene.Input();
  input.mask = cv::Mat();
  input.depth = cv::Mat();
  const Sim3d start = scene.truth;
  const RefineResult result = RefinePose(input, start, {});
  EXPECT_FALSE(result.accepted);
  EXPECT_FALSE(result.message.empty());
  EXPECT_EQ(result.cam_from_obj.rotation, start.rotation);
  EXPECT_TRUE(std::isfinite(result.loss_before) && std::isfinite(result.loss_after));
  // Wrong sizes and types count as missing too.
  input.mask = cv::Mat(10, 10, CV_8U, cv::Scalar(255));
  input.depth = cv::Mat(scene.camera.height, scene.camera.width, CV_16U, cv::Scalar(1));
  EXPECT_FALSE(RefinePose(input, start, {}).accepted);
  // No mesh, an invalid camera, a non-finite start, an object behind the camera.
  RefineInput no_mesh = scene.Input();
  no_mesh.mesh = nullptr;
  EXPECT_FALSE(RefinePose(no_mesh, start, {}).accepted);
  RefineInput bad_camera = scene.Input();
  bad_camera.camera.fx = 0;
  EXPECT_FALSE(RefinePose(bad_camera, start, {}).accepted);
  Sim3d nan_start = start;
  nan_start.translation.x() = std::nan("");
  EXPECT_FALSE(RefinePose(scene.Input(), nan_start, {}).accepted);
  Sim3d behind = start;
  behind.translation.z() = -0.6;
  const RefineResult behind_result = RefinePose(scene.Input(), behind, {});
  EXPECT_FALSE(behind_result.accepted);
  EXPECT_TRUE(behind_result.cam_from_obj.AllFinite());
}

TEST(RefineOptions, ValidateRejectsBadValues) {
  EXPECT_TRUE(RefineOptions{}.Validate().empty());
  const auto invalid = [](auto change) {
    RefineOptions options;
    change(options);
    return !options.Validate().empty();
  };
  EXPECT_TRUE(invalid([](RefineOptions& o) { o.iterations = -1; }));
  EXPECT_TRUE(invalid([](RefineOptions& o) { o.steps_per_render = 0; }));
  EXPECT_TRUE(invalid([](RefineOptions& o) { o.w_depth = -1; }));
  EXPECT_TRUE(invalid([](RefineOptions& o) { o.w_rgb = std::nan(""); }));
  EXPECT_TRUE(invalid([](RefineOptions& o) { o.huber_p2pl_m = 0; }));
  EXPECT_TRUE(invalid([](RefineOptions& o) { o.gate_depth_m = -0.1; }));
  EXPECT_TRUE(invalid([](RefineOptions& o) { o.max_contour_points = 0; }));
  EXPECT_TRUE(invalid([](RefineOptions& o) { o.max_render_px = 4; }));
  RefineOptions bad;
  bad.iterations = -3;
  const Scene scene = CleanScene();
  EXPECT_THROW(RefinePose(scene.Input(), scene.truth, bad), OptionsError);
}

// Finite-difference check of each term's analytic gradient in all seven coordinates, at a pose
// off the truth so that residuals are in both Huber regions.
class TermJacobianTest : public ::testing::Test {
 protected:
  void SetUp() override {
    scene_ = CleanScene();
    input_ = scene_.Input();
    // Depth with a smooth ramp so that its image gradient is not only the object's.
    active_ = refine_detail::FindActiveTerms(input_);
    builder_ = {&input_, &options_, &active_, refine_detail::BoxCorners(Box())};
    frame_ = refine_detail::PrepareFrame(
        input_, active_,
        *refine_detail::ProjectedBox(builder_.corners_in_obj, scene_.truth, scene_.camera));
    Rng rng(TestSeed());
    set_ = *refine_detail::BuildCorrespondences(builder_, frame_, scene_.truth);
    pose_ = testing::PerturbPose(rng, scene_.truth, 1.5 * kDeg, 0.004);
    pose_.scale = 1.01;
  }

  template <typename Evaluate>
  void ExpectGradientMatches(Evaluate evaluate, const char* name, int min_usable = 10) {
    const refine_detail::TermEvaluation at = evaluate(pose_, true);
    ASSERT_GE(at.usable, min_usable) << name;
    ASSERT_GT(at.gradient.norm(), 0) << name;
    constexpr double kStep = 1e-7;
    for (int k = 0; k < 7; ++k) {
      Vec7 xi = Vec7::Zero();
      xi(k) = kStep;
      const double plus = evaluate(refine_detail::PerturbLeft(pose_, xi), false).loss;
      const double minus = evaluate(refine_detail::PerturbLeft(pose_, -xi), false).loss;
      const double numeric = (plus - minus) / (2 * kStep);
      EXPECT_NEAR(at.gradient(k), numeric, 2e-3 * at.gradient.norm() + 1e-9)
          << name << " coordinate " << k;
    }
    // The Gauss-Newton Hessian is symmetric positive semi-definite.
    EXPECT_LT((at.hessian - at.hessian.transpose()).norm(), 1e-9 * (1 + at.hessian.norm()));
    EXPECT_GE(at.hessian.ldlt().vectorD().minCoeff(), -1e-9 * at.hessian.norm()) << name;
  }

  Scene scene_;
  RefineInput input_;
  RefineOptions options_;
  refine_detail::ActiveTerms active_;
  refine_detail::SetBuilder builder_;
  refine_detail::FrameData frame_;
  refine_detail::Correspondences set_;
  refine_detail::TermScales scales_;
  Sim3d pose_;
};

TEST_F(TermJacobianTest, Silhouette) {
  ExpectGradientMatches(
      [&](const Sim3d& pose, bool d) {
        return refine_detail::EvaluateSilhouette(frame_, set_, pose, scales_, d);
      },
      "silhouette");
}

TEST_F(TermJacobianTest, Depth) {
  ExpectGradientMatches(
      [&](const Sim3d& pose, bool d) {
        return refine_detail::EvaluateDepth(frame_, set_, pose, scales_, d);
      },
      "depth");
}

TEST_F(TermJacobianTest, PointToPlane) {
  ExpectGradientMatches(
      [&](const Sim3d& pose, bool d) {
        return refine_detail::EvaluatePointToPlane(frame_, set_, pose, scales_, d);
      },
      "p2pl");
}

TEST_F(TermJacobianTest, Colour) {
  ExpectGradientMatches(
      [&](const Sim3d& pose, bool d) {
        return refine_detail::EvaluateColor(frame_, set_, pose, scales_, d);
      },
      "rgb");
}

TEST_F(TermJacobianTest, PosePrior) {
  Rng rng(TestSeed());
  Sim3d anchor = testing::PerturbPose(rng, pose_, 40 * kDeg, 0.02);
  anchor.scale = 0.9;
  ExpectGradientMatches(
      [&](const Sim3d& pose, bool) {
        return refine_detail::EvaluatePosePrior(pose, anchor, refine_detail::PriorScales{});
      },
      "prior", 1);
}

TEST(SampleBilinear, InterpolatesAndRejectsHoles) {
  cv::Mat image = (cv::Mat_<float>(2, 3) << 1, 2, 4, 3, 0, 5);
  refine_detail::BilinearSample s;
  ASSERT_TRUE(refine_detail::SampleBilinear(image, {0, 0}, Vec2(0.75, 0.5), false, &s));
  EXPECT_NEAR(s.value, 1.25, 1e-12);  // quarter of the way from 1 to 2
  EXPECT_NEAR(s.gradient.x(), 1.0, 1e-12);
  EXPECT_NEAR(s.gradient.y(), 1.0, 1e-12);  // (3 + 0.25 (0 - 3)) - 1.25
  EXPECT_FALSE(refine_detail::SampleBilinear(image, {0, 0}, Vec2(0.75, 0.5), true, &s));
  EXPECT_FALSE(refine_detail::SampleBilinear(image, {0, 0}, Vec2(0.2, 0.5), false, &s));
  EXPECT_FALSE(refine_detail::SampleBilinear(image, {0, 0}, Vec2(2.6, 0.5), false, &s));
}

TEST(MaskSignedDistance, IsZeroBetweenBoundaryPixelsAndSignedOutward) {
  cv::Mat mask(40, 40, CV_8U, cv::Scalar(0));
  mask(cv::Rect(10, 10, 20, 20)).setTo(255);
  const cv::Mat sdf = refine_detail::MaskSignedDistance(mask, cv::Rect(0, 0, 40, 40));
  EXPECT_NEAR(sdf.at<float>(20, 10), -0.5f, 1e-3);  // first inside column
  EXPECT_NEAR(sdf.at<float>(20, 9), 0.5f, 0.05);    // first outside column
  // Farther away within the 5% of the 3x3 chamfer distance.
  EXPECT_NEAR(sdf.at<float>(20, 4), 5.5f, 0.05 * 5.5);
  EXPECT_NEAR(sdf.at<float>(20, 20), -9.5f, 0.05 * 9.5);
  EXPECT_NEAR(sdf.at<float>(2, 2), std::hypot(8.0f, 8.0f) - 0.5f, 0.05 * 11.3);
  // A mask cut by the ROI edge has no boundary there.
  const cv::Mat cut = refine_detail::MaskSignedDistance(mask, cv::Rect(15, 15, 20, 20));
  // Pixel (20, 15) is 5 px below the square's top side, which the ROI cuts off: its nearest
  // boundary is column 29, 9 px away.
  EXPECT_NEAR(cut.at<float>(0, 5), -9.5f, 0.05 * 9.5);
  EXPECT_NEAR(cut.at<float>(5, 14), -0.5f, 1e-3);  // column 29, the last inside
  // A mask without boundary gives finite distances.
  const cv::Mat full(30, 30, CV_8U, cv::Scalar(255));
  const cv::Mat none = refine_detail::MaskSignedDistance(full, cv::Rect(0, 0, 30, 30));
  EXPECT_TRUE(cv::checkRange(none));
}

}  // namespace
}  // namespace grcpose
