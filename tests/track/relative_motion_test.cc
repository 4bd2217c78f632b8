#include "grcpose/track/relative_motion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "grcpose/core/error.h"
#include "grcpose/geometry/so3.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using testing::RandomUnitVector;
using testing::RotationOfAngle;
using testing::Sim3Near;
using testing::TestSeed;

// A textured planar object (a rectangle of a fronto-parallel plane at depth z0 in camera t-1)
// in front of a static textured background plane (an object moved in front of a fixed camera:
// the background does not follow the object). Frame t is rendered exactly by the
// plane-induced homography H = K (R + t n^T / z0) K^-1 of the camera-frame motion
// A = cam_t_from_cam_{t-1} of the object points, so that
//   world motion dG = world_from_cam_t * A * cam_{t-1}_from_world.
struct PlaneScene {
  PinholeCamera camera;
  cv::Mat prev_image, cur_image, prev_mask, cur_mask, prev_depth, cur_depth;
  Sim3d prev_cam_from_world, cur_cam_from_world, world_motion;
};

cv::Mat RandomTexture(Rng& rng, cv::Size size, double blur_sigma) {
  cv::Mat noise(size, CV_32F);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) noise.at<float>(y, x) = static_cast<float>(rng.Uniform());
  }
  cv::Mat blurred;
  cv::GaussianBlur(noise, blurred, cv::Size(0, 0), blur_sigma);
  cv::Mat out;
  cv::normalize(blurred, blurred, 0, 255, cv::NORM_MINMAX);
  blurred.convertTo(out, CV_8U);
  return out;
}

struct SceneSpec {
  cv::Size size{320, 240};
  double focal_px = 400;
  cv::Rect object{90, 60, 140, 120};  // pixels of the object in frame t-1
  double z0 = 0.6;                    // object plane depth in camera t-1, metres
};

// The 640x480 frame of a hand-held sequence: the object covers about 1/6 of the image.
SceneSpec Vga() { return SceneSpec{{640, 480}, 600, {190, 140, 260, 200}, 0.6}; }

PlaneScene MakePlaneScene(Rng& rng, const Sim3d& cam_motion, bool textured = true,
                          const SceneSpec& spec = {}) {
  PlaneScene s;
  s.camera.fx = s.camera.fy = spec.focal_px;
  s.camera.cx = spec.size.width / 2.0;
  s.camera.cy = spec.size.height / 2.0;
  s.camera.width = spec.size.width;
  s.camera.height = spec.size.height;
  const cv::Size size = spec.size;
  const double z0 = spec.z0, z_background = 1.5;
  const cv::Mat object_texture =
      textured ? RandomTexture(rng, size, 1.5) : cv::Mat(size, CV_8U, cv::Scalar(128));
  const cv::Mat background =
      textured ? RandomTexture(rng, size, 1.5) : cv::Mat(size, CV_8U, cv::Scalar(128));

  s.prev_mask = cv::Mat::zeros(size, CV_8U);
  s.prev_mask(spec.object).setTo(255);
  s.prev_image = background.clone();
  object_texture.copyTo(s.prev_image, s.prev_mask);
  s.prev_depth = cv::Mat(size, CV_32F, cv::Scalar(z_background));
  s.prev_depth.setTo(z0, s.prev_mask);

  // Homography in OpenCV pixel coordinates (centres at integers): cx_cv = cx - 0.5.
  Mat3 k_cv = s.camera.K();
  k_cv(0, 2) -= 0.5;
  k_cv(1, 2) -= 0.5;
  const Vec3 n(0, 0, 1);
  const Mat3 h =
      k_cv * (cam_motion.rotation + cam_motion.translation * n.transpose() / z0) * k_cv.inverse();
  cv::Mat h_cv(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) h_cv.at<double>(r, c) = h(r, c);
  cv::Mat warped_object, warped_mask;
  cv::warpPerspective(object_texture, warped_object, h_cv, size, cv::INTER_LINEAR);
  cv::warpPerspective(s.prev_mask, warped_mask, h_cv, size, cv::INTER_NEAREST);
  // Erode by one pixel so that no current mask pixel mixes in the border interpolation.
  cv::erode(warped_mask, s.cur_mask, cv::Mat());
  s.cur_image = background.clone();
  warped_object.copyTo(s.cur_image, s.cur_mask);

  // Depth of the moved plane (R n)^T X = z0 + (R n)^T t along each pixel-centre ray.
  const Vec3 n_moved = cam_motion.rotation * n;
  const double d_moved = z0 + n_moved.dot(cam_motion.translation);
  s.cur_depth = cv::Mat(size, CV_32F, cv::Scalar(z_background));
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      if (!s.cur_mask.at<unsigned char>(y, x)) continue;
      const Vec3 ray = s.camera.Unproject(Vec2(x + 0.5, y + 0.5), 1.0);
      s.cur_depth.at<float>(y, x) = static_cast<float>(d_moved / n_moved.dot(ray));
    }
  }

  // Arbitrary camera poses in a world frame; the object motion in that frame follows.
  s.prev_cam_from_world = Sim3d{testing::RandomRotation(rng), RandomUnitVector(rng) * 0.5, 1.0};
  s.cur_cam_from_world =
      Sim3d{RotationOfAngle(rng, 0.2) * s.prev_cam_from_world.rotation,
            s.prev_cam_from_world.translation + RandomUnitVector(rng) * 0.1, 1.0};
  s.world_motion = s.cur_cam_from_world.Inverse() * cam_motion * s.prev_cam_from_world;
  return s;
}

RelativeMotionInput InputOf(const PlaneScene& s) {
  RelativeMotionInput input;
  input.prev_image = s.prev_image;
  input.cur_image = s.cur_image;
  input.prev_mask = s.prev_mask;
  input.cur_mask = s.cur_mask;
  input.prev_camera = input.cur_camera = s.camera;
  input.prev_cam_from_world = s.prev_cam_from_world;
  input.cur_cam_from_world = s.cur_cam_from_world;
  input.prev_depth = s.prev_depth;
  input.cur_depth = s.cur_depth;
  input.object_diameter_m = 0.2;
  input.frame_index = 7;
  return input;
}

Sim3d SmallCameraMotion(Rng& rng) {
  return Sim3d{RotationOfAngle(rng, 4.0 * M_PI / 180.0), Vec3(0.012, -0.008, 0.015), 1.0};
}

// Hand-held motion between two frames: a rotation by angle_rad about a random axis through the
// object's centre plus a translation of translation_m, as cam_t_from_cam_{t-1} of the object.
Sim3d HandHeldMotion(Rng& rng, const SceneSpec& spec, double angle_rad, double translation_m) {
  const PinholeCamera camera{spec.focal_px,          spec.focal_px,   spec.size.width / 2.0,
                             spec.size.height / 2.0, spec.size.width, spec.size.height};
  const cv::Point2d centre = (spec.object.tl() + spec.object.br()) * 0.5;
  const Vec3 c = camera.Unproject(Vec2(centre.x, centre.y), spec.z0);
  const Mat3 r = RotationOfAngle(rng, angle_rad);
  return Sim3d{r, c - r * c + RandomUnitVector(rng) * translation_m, 1.0};
}

std::string Summary(const RelativeMotionReport& r) {
  return "corners " + std::to_string(r.num_corners) + ", tracks " + std::to_string(r.num_tracks) +
         ", interior " + std::to_string(r.num_interior) + ", fitted " +
         std::to_string(r.num_lifted) + ", inliers " + std::to_string(r.num_inliers) +
         ", residual " + std::to_string(r.residual) + ", refined " +
         std::to_string(r.num_refine_passes);
}

RelativeMotionInput InputOfVga(const PlaneScene& s) {
  RelativeMotionInput input = InputOf(s);
  input.object_diameter_m = 0.3;
  return input;
}

TEST(RelativeMotionOptions, DefaultsValidateAndBadValuesAreRejected) {
  RelativeMotionOptions options;
  EXPECT_EQ(options.Validate(), "");
  EXPECT_EQ(options.max_corners, 200);
  EXPECT_EQ(options.lk_window_px, 21);
  options.max_forward_backward_px = 0;
  EXPECT_NE(options.Validate(), "");
  Rng rng(TestSeed());
  const PlaneScene scene = MakePlaneScene(rng, SmallCameraMotion(rng));
  EXPECT_THROW(EstimateRelativeMotion(InputOf(scene), options), OptionsError);
}

TEST(EstimateRelativeMotion, BothDepthsRecoverWorldMotionByKabsch) {
  Rng rng(TestSeed());
  for (int trial = 0; trial < 3; ++trial) {
    const PlaneScene scene = MakePlaneScene(rng, SmallCameraMotion(rng));
    const RelativeMotionReport report = EstimateRelativeMotion(InputOf(scene));
    EXPECT_EQ(report.method, MotionMethod::kKabsch3d3d) << report.message;
    EXPECT_TRUE(report.edge.Valid());
    EXPECT_GT(report.edge.quality, 0.5);
    EXPECT_GE(report.num_tracks, 30);
    EXPECT_THAT(report.Motion(), Sim3Near(scene.world_motion, 1.0, 0.005, 1e-12));
    EXPECT_LT(report.residual, 0.005);
  }
}

TEST(EstimateRelativeMotion, PreviousDepthOnlyUsesPnp) {
  Rng rng(TestSeed());
  for (int trial = 0; trial < 3; ++trial) {
    const PlaneScene scene = MakePlaneScene(rng, SmallCameraMotion(rng));
    RelativeMotionInput input = InputOf(scene);
    input.cur_depth = cv::Mat();
    const RelativeMotionReport report = EstimateRelativeMotion(input);
    EXPECT_EQ(report.method, MotionMethod::kPnp3d2d) << report.message;
    EXPECT_TRUE(report.edge.Valid());
    EXPECT_FALSE(report.edge.lifted_from_estimate);  // measured previous depth
    EXPECT_THAT(report.Motion(), Sim3Near(scene.world_motion, 1.0, 0.005, 1e-12));
    EXPECT_LT(report.residual, 1.0);  // px
  }
}

TEST(EstimateRelativeMotion, LiftDepthStandsInForMissingPreviousDepth) {
  Rng rng(TestSeed());
  const PlaneScene scene = MakePlaneScene(rng, SmallCameraMotion(rng));
  RelativeMotionInput input = InputOf(scene);
  input.prev_lift_depth = scene.prev_depth;
  input.prev_depth = cv::Mat();
  const RelativeMotionReport report = EstimateRelativeMotion(input);
  EXPECT_EQ(report.method, MotionMethod::kPnp3d2d) << report.message;
  EXPECT_THAT(report.Motion(), Sim3Near(scene.world_motion, 1.0, 0.005, 1e-12));
  EXPECT_TRUE(report.edge.lifted_from_estimate);
  // Deterministic: the same input gives the same edge.
  const RelativeMotionReport again = EstimateRelativeMotion(input);
  EXPECT_EQ(again.num_inliers, report.num_inliers);
  EXPECT_EQ((again.edge.rotation - report.edge.rotation).norm(), 0.0);
  EXPECT_EQ((again.edge.translation - report.edge.translation).norm(), 0.0);
}

// 640x480, the object moved by up to 15 deg about its centre and 3 cm in front of a fixed
// textured background: image motion of 40-70 px, beyond a plain LK pyramid started at zero flow.
TEST(EstimateRelativeMotion, HandHeldMotionIsRecoveredAtVga) {
  Rng rng(TestSeed());
  const SceneSpec spec = Vga();
  for (const double angle_deg : {8.0, 12.0, 15.0}) {
    const PlaneScene scene =
        MakePlaneScene(rng, HandHeldMotion(rng, spec, angle_deg * M_PI / 180.0, 0.03), true, spec);
    const RelativeMotionReport kabsch = EstimateRelativeMotion(InputOfVga(scene));
    EXPECT_EQ(kabsch.method, MotionMethod::kKabsch3d3d) << kabsch.message;
    EXPECT_GT(kabsch.edge.quality, 0.5) << angle_deg;
    EXPECT_THAT(kabsch.Motion(), Sim3Near(scene.world_motion, 1.0, 0.005, 1e-12))
        << angle_deg << " deg: " << Summary(kabsch);

    RelativeMotionInput rgb_only = InputOfVga(scene);
    rgb_only.prev_lift_depth = scene.prev_depth;
    rgb_only.prev_depth = cv::Mat();
    rgb_only.cur_depth = cv::Mat();
    const RelativeMotionReport pnp = EstimateRelativeMotion(rgb_only);
    EXPECT_EQ(pnp.method, MotionMethod::kPnp3d2d) << pnp.message;
    EXPECT_GT(pnp.edge.quality, 0.5) << angle_deg;
    // PnP sees the current frame in 2D only: on a fronto-parallel plane the depth along the
    // rays is weakly observed (0.1 px of track noise ~ 1 mm), hence 1 cm here.
    EXPECT_THAT(pnp.Motion(), Sim3Near(scene.world_motion, 1.0, 0.01, 1e-12))
        << angle_deg << " deg: " << Summary(pnp);
  }
}

// A quarter of the object hidden in frame t by an occluder with its own texture (and so cut
// from the current mask): the mask-centroid start is off by tens of pixels and some previous
// corners have no current counterpart.
TEST(EstimateRelativeMotion, PartialOcclusionInTheCurrentFrame) {
  Rng rng(TestSeed());
  const SceneSpec spec = Vga();
  const PlaneScene scene =
      MakePlaneScene(rng, HandHeldMotion(rng, spec, 10.0 * M_PI / 180.0, 0.02), true, spec);
  RelativeMotionInput input = InputOfVga(scene);
  const cv::Rect box = cv::boundingRect(scene.cur_mask);
  const cv::Rect occluder(box.x, box.y, box.width / 2, box.height / 2);
  cv::Mat cur_image = scene.cur_image.clone(), cur_mask = scene.cur_mask.clone();
  cv::Mat cur_depth = scene.cur_depth.clone();
  RandomTexture(rng, occluder.size(), 3.0).copyTo(cur_image(occluder));
  cur_mask(occluder).setTo(0);
  cur_depth(occluder).setTo(0.4);
  input.cur_image = cur_image;
  input.cur_mask = cur_mask;
  input.cur_depth = cur_depth;
  const RelativeMotionReport report = EstimateRelativeMotion(input);
  EXPECT_EQ(report.method, MotionMethod::kKabsch3d3d) << report.message;
  EXPECT_TRUE(report.edge.Valid());
  EXPECT_THAT(report.Motion(), Sim3Near(scene.world_motion, 1.0, 0.005, 1e-12));
}

// RGB only, a frame without a mask: the current mask is a search region (the previous
// silhouette, unmoved, dilated by a quarter of its size), and the previous mask was predicted
// and missed the object's lower third (a face the colour model took for background). Tracked on
// the unmasked images inside the region, the motion is recovered. (On these noise textures the
// masked images recover it too; on synth hard 11 scene 1 they lost most tracks, see
// RelativeMotionOptions::unmasked_region_without_depth.)
TEST(EstimateRelativeMotion, ASearchRegionIsTrackedOnTheUnmaskedImages) {
  Rng rng(TestSeed());
  const SceneSpec spec = Vga();
  const PlaneScene scene =
      MakePlaneScene(rng, HandHeldMotion(rng, spec, 10.0 * M_PI / 180.0, 0.02), true, spec);
  RelativeMotionInput input = InputOfVga(scene);
  input.prev_lift_depth = scene.prev_depth;
  input.prev_depth = cv::Mat();
  input.cur_depth = cv::Mat();
  cv::Mat prev_mask = scene.prev_mask.clone();
  const cv::Rect& o = spec.object;
  prev_mask(cv::Rect(o.x, o.y + o.height * 2 / 3, o.width, o.height - o.height * 2 / 3)).setTo(0);
  input.prev_mask = prev_mask;
  const int radius = std::max(o.width, o.height) / 4;
  cv::dilate(
      scene.prev_mask, input.cur_mask,
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1)));
  input.cur_mask_is_region = true;
  RelativeMotionOptions masked;
  masked.unmasked_region_without_depth = false;
  for (const RelativeMotionOptions& options : {RelativeMotionOptions{}, masked}) {
    const RelativeMotionReport report = EstimateRelativeMotion(input, options);
    EXPECT_EQ(report.method, MotionMethod::kPnp3d2d) << report.message;
    EXPECT_GT(report.num_tracks, 100) << Summary(report);
    EXPECT_THAT(report.Motion(), Sim3Near(scene.world_motion, 1.0, 0.01, 1e-12))
        << options.unmasked_region_without_depth << ": " << Summary(report);
  }
}

TEST(EstimateRelativeMotion, NoDepthOrNoTextureGivesAnInvalidIdentityEdge) {
  Rng rng(TestSeed());
  const PlaneScene scene = MakePlaneScene(rng, SmallCameraMotion(rng));
  RelativeMotionInput no_depth = InputOf(scene);
  no_depth.prev_depth = cv::Mat();
  no_depth.cur_depth = cv::Mat();
  const RelativeMotionReport r1 = EstimateRelativeMotion(no_depth);
  EXPECT_FALSE(r1.edge.Valid());
  EXPECT_LT(r1.edge.quality, MotionEdge::kMinQuality);
  EXPECT_EQ(r1.method, MotionMethod::kNone);
  EXPECT_FALSE(r1.message.empty());

  const PlaneScene flat = MakePlaneScene(rng, SmallCameraMotion(rng), /*textured=*/false);
  const RelativeMotionReport r2 = EstimateRelativeMotion(InputOf(flat));
  EXPECT_LT(r2.edge.quality, MotionEdge::kMinQuality);
  EXPECT_EQ((r2.edge.rotation - Mat3::Identity()).norm(), 0.0);
  EXPECT_EQ(r2.edge.translation.norm(), 0.0);

  // Object invisible in the previous frame.
  RelativeMotionInput invisible = InputOf(scene);
  invisible.prev_mask = cv::Mat::zeros(scene.prev_mask.size(), CV_8U);
  EXPECT_FALSE(EstimateRelativeMotion(invisible).edge.Valid());
}

// A disc mask of an object whose centre is at `centre_in_cam`, and a depth image of a fronto-
// parallel surface at its depth inside the disc.
void DiscAt(const PinholeCamera& camera, const Vec3& centre_in_cam, double radius_m, cv::Mat* mask,
            cv::Mat* depth) {
  *mask = cv::Mat::zeros(camera.height, camera.width, CV_8U);
  *depth = cv::Mat::zeros(camera.height, camera.width, CV_32F);
  const Vec2 uv = *camera.Project(centre_in_cam);
  const int radius_px = static_cast<int>(std::lround(camera.fx * radius_m / centre_in_cam.z()));
  // cv::circle centres pixels at integers; grcpose at + 0.5.
  cv::circle(*mask,
             cv::Point(static_cast<int>(std::lround(uv.x() - 0.5)),
                       static_cast<int>(std::lround(uv.y() - 0.5))),
             radius_px, cv::Scalar(255), cv::FILLED);
  depth->setTo(cv::Scalar(centre_in_cam.z()), *mask);
}

TEST(MotionDisplacementRel, MeasuresHowFarTheObjectOriginMoves) {
  Sim3d world_from_obj;
  world_from_obj.translation = Vec3(1.0, 0, 0);
  EXPECT_DOUBLE_EQ(MotionDisplacementRel(Sim3d::Identity(), world_from_obj, 0.2), 0.0);
  Sim3d shift;
  shift.translation = Vec3(0, 0.4, 0);
  EXPECT_NEAR(MotionDisplacementRel(shift, world_from_obj, 0.2), 2.0, 1e-12);
  // 90 degrees about the world origin swings an object 1 m away by sqrt(2) m.
  Sim3d turn;
  turn.rotation = So3Exp(Vec3(0, 0, M_PI / 2));
  EXPECT_NEAR(MotionDisplacementRel(turn, world_from_obj, 1.0), std::sqrt(2.0), 1e-9);
  EXPECT_EQ(MotionDisplacementRel(shift, world_from_obj, 0.0), 0.0);
}

TEST(EstimateCentroidMotion, FollowsTheMaskInTheImageAndTheMeasuredDepth) {
  const PinholeCamera camera = testing::VgaCamera();
  Rng rng(TestSeed());
  Sim3d prev_cam_from_obj;
  prev_cam_from_obj.rotation = RotationOfAngle(rng, 1.0);
  prev_cam_from_obj.translation = Vec3(0.05, -0.03, 0.8);
  const Vec3 world_motion(0.06, 0.02, 0.08);  // fast: about 45 px in the image
  const Vec3 cur_centre = prev_cam_from_obj.translation + world_motion;
  RelativeMotionInput in;
  in.prev_camera = in.cur_camera = camera;
  DiscAt(camera, prev_cam_from_obj.translation, 0.06, &in.prev_mask, &in.prev_depth);
  DiscAt(camera, cur_centre, 0.06, &in.cur_mask, &in.cur_depth);

  const std::optional<Sim3d> motion = EstimateCentroidMotion(in, prev_cam_from_obj, 50);
  ASSERT_TRUE(motion.has_value());
  EXPECT_EQ(motion->rotation, Mat3::Identity());
  EXPECT_EQ(motion->scale, 1.0);
  EXPECT_LT((motion->translation - world_motion).norm(), 0.004) << motion->translation.transpose();

  // Without measured depth the centre keeps its depth and follows the mask in the image.
  RelativeMotionInput rgb = in;
  rgb.prev_depth = rgb.cur_depth = cv::Mat();
  const std::optional<Sim3d> image_only = EstimateCentroidMotion(rgb, prev_cam_from_obj, 50);
  ASSERT_TRUE(image_only.has_value());
  EXPECT_NEAR(image_only->translation.z(), 0.0, 1e-9);
  const Vec2 moved = *camera.Project(prev_cam_from_obj.translation + image_only->translation);
  EXPECT_LT((moved - *camera.Project(cur_centre)).norm(), 1.0);

  // A mask below the pixel minimum (object gone) gives no motion.
  RelativeMotionInput gone = in;
  gone.cur_mask = cv::Mat::zeros(camera.height, camera.width, CV_8U);
  EXPECT_FALSE(EstimateCentroidMotion(gone, prev_cam_from_obj, 50).has_value());
}

TEST(EstimateRelativeMotion, RejectsInconsistentInputs) {
  Rng rng(TestSeed());
  const PlaneScene scene = MakePlaneScene(rng, SmallCameraMotion(rng));
  RelativeMotionInput input = InputOf(scene);
  input.cur_depth = cv::Mat(10, 10, CV_32F, cv::Scalar(1.0));
  EXPECT_THROW(EstimateRelativeMotion(input), InputError);
  input = InputOf(scene);
  input.prev_mask = cv::Mat(scene.prev_mask.size(), CV_32F);
  EXPECT_THROW(EstimateRelativeMotion(input), InputError);
  input = InputOf(scene);
  input.cur_camera.fx = 0;
  EXPECT_THROW(EstimateRelativeMotion(input), InputError);
}

}  // namespace
}  // namespace grcpose
