#include "grcpose/refine/viewpoint_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "grcpose/core/error.h"
#include "grcpose/refine/refine.h"
#include "grcpose/refine/refine_terms.h"
#include "refine/refine_testing.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using testing::Sim3Near;
using testing::TestSeed;

constexpr double kDeg = M_PI / 180.0;

const Mesh& Box() { return testing::RefineTestBox(); }

// The box in front of the camera, its clean frame and the refinement input reading `views`.
struct ViewsScene {
  PinholeCamera camera = testing::VgaCamera();
  Sim3d truth = testing::ObjectPoseInFront();
  testing::SyntheticFrame frame = testing::RenderSyntheticFrame(Box(), truth, camera);
  RefineInput Input(const SparseViewpointModel& views, bool with_depth) const {
    RefineInput input;
    input.camera = camera;
    input.mask = frame.mask;
    if (with_depth) input.depth = frame.depth;
    input.bgr = frame.bgr;
    input.mesh = &Box();
    input.views = &views;
    return input;
  }
};

// The direction of the camera centre from the mesh centre.
Vec3 ViewDirection(const Sim3d& cam_from_obj, const Vec3& centre_in_obj) {
  const Vec3 camera_in_obj =
      -(cam_from_obj.rotation.transpose() * cam_from_obj.translation) / cam_from_obj.scale;
  return (camera_in_obj - centre_in_obj).normalized();
}

TEST(SparseViewpointModel, EveryDirectionHasAViewWithinThreeDegrees) {
  const SparseViewpointModel model(Box());
  EXPECT_EQ(model.num_views(), 2562);
  EXPECT_EQ(model.num_rendered(), 0);  // views are rendered on first use only
  Rng rng(TestSeed());
  double worst = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Vec3 d = testing::RandomUnitVector(rng);
    const SparseView& view = model.View(model.NearestView(d));
    worst = std::max(worst, std::acos(std::clamp(view.direction_in_obj.dot(d), -1.0, 1.0)));
  }
  EXPECT_LT(worst, 3 * kDeg);
  EXPECT_GT(model.num_rendered(), 100);
}

// A view's points describe any pose that looks from its direction: whatever the roll and the
// distance, its contour points project onto the rendered silhouette's boundary and its surface
// points inside the silhouette.
TEST(SparseViewpointModel, ContourPointsProjectOntoTheSilhouetteOfAPoseFromTheirDirection) {
  const SparseViewpointModel model(Box());
  const PinholeCamera camera = testing::VgaCamera();
  Rng rng(TestSeed());
  for (int trial = 0; trial < 6; ++trial) {
    const Sim3d pose = testing::PerturbPose(rng, testing::ObjectPoseInFront(), 40 * kDeg, 0.05);
    const SparseView& view = model.ViewFor(pose);
    // The view is looked at from at most a few degrees away.
    EXPECT_GT(view.direction_in_obj.dot(ViewDirection(pose, model.centre_in_obj())),
              std::cos(3 * kDeg));
    const testing::SyntheticFrame frame = testing::RenderSyntheticFrame(Box(), pose, camera);
    const cv::Mat sdf =
        refine_detail::MaskSignedDistance(frame.mask, cv::Rect(0, 0, camera.width, camera.height));
    ASSERT_GT(view.contour_in_obj.size(), 50u);
    ASSERT_GT(view.surface_in_obj.size(), 100u);
    double contour_sum = 0;
    for (const Vec3& p : view.contour_in_obj) {
      const Vec2 uv = *camera.Project(pose * p);
      contour_sum += std::abs(sdf.at<float>(static_cast<int>(uv.y()), static_cast<int>(uv.x())));
    }
    // Mean distance to the boundary: the pixel grid's 0.5 px plus what 3 deg of view moves.
    EXPECT_LT(contour_sum / view.contour_in_obj.size(), 1.5) << "trial " << trial;
    int inside = 0;
    for (const Vec3& p : view.surface_in_obj) {
      const Vec2 uv = *camera.Project(pose * p);
      inside += frame.mask.at<uint8_t>(static_cast<int>(uv.y()), static_cast<int>(uv.x())) > 0;
    }
    EXPECT_GT(inside, 0.97 * view.surface_in_obj.size()) << "trial " << trial;
    for (size_t k = 0; k < view.surface_normal_in_obj.size(); ++k) {
      EXPECT_NEAR(view.surface_normal_in_obj[k].norm(), 1.0, 1e-3);
      // Visible from the view: the normal faces its camera.
      EXPECT_GT(view.surface_normal_in_obj[k].dot(view.direction_in_obj), -0.05);
    }
  }
}

TEST(SparseViewpointModel, RefinementFromViewsConvergesLikeTheRenderedSets) {
  const SparseViewpointModel model(Box());
  const ViewsScene scene;
  const Sim3d& truth = scene.truth;
  const RefineInput input = scene.Input(model, /*with_depth=*/true);
  Rng rng(TestSeed());
  for (int trial = 0; trial < 5; ++trial) {
    const Sim3d start = testing::PerturbPose(rng, truth, 5 * kDeg, 0.01);
    const RefineResult result = RefinePose(input, start, {});
    EXPECT_TRUE(result.accepted) << result.message;
    EXPECT_THAT(result.cam_from_obj, Sim3Near(truth, 1.0, 0.002, 1e-12)) << "trial " << trial;
    EXPECT_GT(result.num_contour_points, 50);
    EXPECT_GT(result.num_depth_points, 100);
  }
}

// RGB only (silhouette and colour), as RefinePose.RgbOnlySilhouetteAndColourReduceTheError.
TEST(SparseViewpointModel, RgbOnlyRefinementFromViewsReducesTheError) {
  const SparseViewpointModel model(Box());
  const ViewsScene scene;
  const Sim3d& truth = scene.truth;
  const RefineInput input = scene.Input(model, /*with_depth=*/false);
  Rng rng(TestSeed());
  for (int trial = 0; trial < 4; ++trial) {
    Sim3d start = testing::PerturbPose(rng, truth, 3 * kDeg, 0.0);
    start.translation += 0.005 * Vec3(rng.Normal(), rng.Normal(), 0).normalized();
    RefineOptions options;
    options.iterations = 20;
    const RefineResult result = RefinePose(input, start, options);
    EXPECT_TRUE(result.accepted) << result.message;
    EXPECT_LT(RotationDistance(result.cam_from_obj, truth), 0.7 * 3 * kDeg) << "trial " << trial;
    EXPECT_LT(TranslationDistance(result.cam_from_obj, truth), TranslationDistance(start, truth))
        << "trial " << trial;
  }
}

TEST(SparseViewpointModel, AViewIsTheSameWhicheverThreadRendersItFirst) {
  const SparseViewpointModel a(Box()), b(Box());
  std::vector<std::thread> workers;
  for (int t = 0; t < 4; ++t) {
    workers.emplace_back([&a, t] {
      for (int k = t; k < 400; k += 4) a.View(k);
      for (int k = 399; k >= 0; --k) a.View(k);
    });
  }
  for (std::thread& w : workers) w.join();
  EXPECT_EQ(a.num_rendered(), 400);
  for (int k = 0; k < 400; k += 37) {
    const SparseView& va = a.View(k);
    const SparseView& vb = b.View(k);
    EXPECT_EQ(va.contour_in_obj, vb.contour_in_obj);
    EXPECT_EQ(va.surface_in_obj, vb.surface_in_obj);
    EXPECT_EQ(va.pixel_size_obj, vb.pixel_size_obj);
  }
}

TEST(SparseViewpointModel, BadOptionsAndEmptyMeshesAreClearErrors) {
  SparseViewpointOptions options;
  options.num_views = 0;
  EXPECT_THROW(SparseViewpointModel(Box(), options), OptionsError);
  options = {};
  options.distance_radii = 1.0;
  EXPECT_THROW(SparseViewpointModel(Box(), options), OptionsError);
  EXPECT_THROW(SparseViewpointModel(Mesh{}), InputError);
  const SparseViewpointModel model(Box());
  EXPECT_THROW(model.View(-1), OptionsError);
  EXPECT_THROW(model.View(model.num_views()), OptionsError);
}

}  // namespace
}  // namespace grcpose
