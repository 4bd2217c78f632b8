#include "grcpose/track/object_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "grcpose/core/error.h"
#include "grcpose/track/multi_tracker.h"
#include "grcpose/track/tracker.h"
#include "testing/testing.h"
#include "track/track_testing.h"

namespace grcpose {
namespace {

Sim3d PoseAt(int t) {
  Sim3d p;
  p.rotation = So3Exp(Vec3(0.3 + 0.04 * t, -0.5 + 0.03 * t, 0.2));
  p.translation = Vec3(0.01 * std::sin(0.2 * t), -0.01, 0.55 + 0.002 * t);
  return p;
}

void ExpectSamePose(const Sim3d& a, const Sim3d& b, const std::string& what) {
  EXPECT_EQ(a.ToMatrix(), b.ToMatrix()) << what;
}

class ObjectModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Rng rng(3);
    mesh_ = testing::MakeTexturedBox(rng, Vec3(0.08, 0.12, 0.05), 12);
    ObjectModelOptions options;
    options.kind = MeshKind::kMetricCad;
    options.model_from_mesh.translation = Vec3(0.01, 0.0, -0.02);
    model_ = ObjectModel::FromMesh(mesh_, options, "box");
  }
  Mesh mesh_;
  std::shared_ptr<const ObjectModel> model_;
};

TEST_F(ObjectModelTest, HoldsTheOnboardedObjectAndItsTemplateBank) {
  EXPECT_GT(model_->build_seconds(), 0.0);
  EXPECT_EQ(model_->bank().NumViews(), 162);
  EXPECT_EQ(model_->bank().NumPoints(), static_cast<int>(model_->object().samples.size()));
  EXPECT_TRUE(model_->metric());
  // cam_from_model = cam_from_obj * obj_from_model, rigid.
  const Sim3d cam_from_obj = PoseAt(1);
  const Sim3d cam_from_model = model_->CamFromModel(cam_from_obj);
  const Vec3 x_model(0.02, -0.03, 0.01);
  const Vec3 x_obj = model_->model_from_obj().Inverse() * x_model;
  EXPECT_LT((cam_from_model * x_model - cam_from_obj * x_obj).norm(), 1e-12);
  EXPECT_EQ(cam_from_model.scale, 1.0);
}

TEST_F(ObjectModelTest, InvalidOptionsAreOptionsErrors) {
  ObjectModelOptions options;
  options.object_diameter_m = -1.0;
  EXPECT_THROW(ObjectModel::FromMesh(mesh_, options), OptionsError);
  options = {};
  options.features_dir = "/tmp/only-one";
  EXPECT_THROW(ObjectModel::FromMesh(mesh_, options), OptionsError);
  EXPECT_THROW(ObjectModel::FromMesh("/no/such/mesh.ply"), InputError);
}

TEST_F(ObjectModelTest, DerivedOptionsFollowTheLane) {
  EXPECT_TRUE(DeriveTrackerOptions(*model_, DepthKind::kMeasured, {}).frame.metric_scale);
  const auto generated = ObjectModel::FromMesh(mesh_, ObjectModelOptions{});
  EXPECT_FALSE(DeriveTrackerOptions(*generated, DepthKind::kMeasured, {}).frame.metric_scale);
  EXPECT_FALSE(DeriveTrackerOptions(*generated, DepthKind::kProxy, {}).frame.metric_scale);
  EXPECT_TRUE(DeriveTrackerOptions(*generated, DepthKind::kNone, {}).frame.metric_scale);
}

// One shared model, two objects stepped in parallel (one with a mask on every frame, one with
// the first frame's only): the same poses, bit for bit, as two trackers run one after the other.
TEST_F(ObjectModelTest, MultiTrackerEqualsSeparateTrackers) {
  TrackerOptions base;
  base.frame.top_k = 16;
  const PinholeCamera camera = testing::TestCamera();
  std::vector<FrameInput> frames;
  for (int t = 0; t < 5; ++t) {
    frames.push_back(testing::RenderTestFrame(mesh_, PoseAt(t), camera, t, DepthKind::kMeasured));
  }
  auto mask_of = [&](int object, int t) {
    return object == 0 || t == 0 ? frames[t].mask : cv::Mat();
  };
  const TrackerOptions options = DeriveTrackerOptions(*model_, DepthKind::kMeasured, base);
  std::vector<std::vector<StepResult>> separate(2);
  for (int object = 0; object < 2; ++object) {
    Tracker tracker(model_, options);
    for (int t = 0; t < 5; ++t) {
      FrameInput f = frames[t];
      f.mask = mask_of(object, t);
      separate[object].push_back(tracker.Step(f));
    }
  }
  MultiTracker multi({model_, model_}, DepthKind::kMeasured, base, 2);
  for (int t = 0; t < 5; ++t) {
    const std::vector<StepResult> r = multi.Step(frames[t], {mask_of(0, t), mask_of(1, t)});
    ASSERT_EQ(r.size(), 2u);
    for (int object = 0; object < 2; ++object) {
      ExpectSamePose(r[object].cam_from_obj, separate[object][t].cam_from_obj,
                     "object " + std::to_string(object) + " frame " + std::to_string(t));
      EXPECT_EQ(r[object].confidence, separate[object][t].confidence);
    }
  }
  const std::vector<SequenceResult> finished = multi.Finish();
  ASSERT_EQ(finished.size(), 2u);
  EXPECT_EQ(finished[1].smoothed.size(), 5u);
  // A malformed frame moves no tracker.
  FrameInput bad = frames[0];
  bad.camera.fx = std::nan("");
  EXPECT_THROW(multi.Step(bad, {cv::Mat(), cv::Mat()}), InputError);
  EXPECT_THROW(multi.Step(frames[0], {cv::Mat()}), std::invalid_argument);
}

// A second FromMesh with the same mesh bytes and options loads the cache instead of building,
// and tracks bit for bit the same; other options, or a damaged file, rebuild it.
TEST_F(ObjectModelTest, CacheFileIsLoadedOnTheSecondRun) {
  const std::filesystem::path dir = testing::TempDir();
  const std::filesystem::path mesh_path = dir / "box.ply", cache = dir / "box.grcpose-cache";
  SaveMeshPly(mesh_, mesh_path);
  std::filesystem::remove(cache);
  ObjectModelOptions options;
  options.kind = MeshKind::kMetricCad;
  options.cache_path = cache;
  const auto built = ObjectModel::FromMesh(mesh_path, options);
  EXPECT_FALSE(built->loaded_from_cache());
  ASSERT_TRUE(std::filesystem::exists(cache));
  const auto loaded = ObjectModel::FromMesh(mesh_path, options);
  EXPECT_TRUE(loaded->loaded_from_cache());
  EXPECT_LT(loaded->build_seconds(), built->build_seconds());
  EXPECT_EQ(loaded->bank().point_descriptors(), built->bank().point_descriptors());
  EXPECT_EQ(loaded->object().samples.points, built->object().samples.points);

  TrackerOptions base;
  base.frame.top_k = 16;
  const TrackerOptions tracker_options = DeriveTrackerOptions(*built, DepthKind::kMeasured, base);
  Tracker a(built, tracker_options), b(loaded, tracker_options);
  for (int t = 0; t < 3; ++t) {
    const FrameInput f =
        testing::RenderTestFrame(mesh_, PoseAt(t), testing::TestCamera(), t, DepthKind::kMeasured);
    ExpectSamePose(a.Step(f).cam_from_obj, b.Step(f).cam_from_obj, "frame " + std::to_string(t));
  }

  ObjectModelOptions other = options;
  other.seed = 7;
  EXPECT_FALSE(ObjectModel::FromMesh(mesh_path, other)->loaded_from_cache());  // rewrites it
  EXPECT_TRUE(ObjectModel::FromMesh(mesh_path, other)->loaded_from_cache());
  const auto size = std::filesystem::file_size(cache);
  std::filesystem::resize_file(cache, size / 2);
  EXPECT_FALSE(ObjectModel::FromMesh(mesh_path, other)->loaded_from_cache());
  EXPECT_EQ(std::filesystem::file_size(cache), size);
}

}  // namespace
}  // namespace grcpose
