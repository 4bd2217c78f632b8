// End-to-end scores of Evaluate on tiny hand-made BOP datasets (hand-computed values) and on
// small synthetic ones (GT = 1, monotone under perturbation, thread independence), plus input
// validation (METRICS.md).

#include "grcpose/eval/evaluator.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "eval/eval_testing.h"
#include "grcpose/core/error.h"
#include "grcpose/eval/report.h"
#include "grcpose/io/image_io.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using namespace eval_testing;  // NOLINT(build/namespaces): test helpers

EvalOptions FastOptions() {
  EvalOptions o;
  o.threads = 1;
  o.bootstrap_samples = 0;
  return o;
}

PoseEstimate EstimateOf(int scene_id, int im_id, const TinyInstance& inst, double score = 1.0,
                        const Vec3& shift_mm = Vec3::Zero()) {
  PoseEstimate e;
  e.scene_id = scene_id;
  e.im_id = im_id;
  e.obj_id = inst.obj_id;
  e.score = score;
  e.cam_from_obj = inst.cam_from_obj;
  e.cam_from_obj.translation += shift_mm / 1000.0;
  e.time_s = 0.25;
  return e;
}

// One scene, five images of the default box (d = 100 mm) straight in front of the camera at
// 800 mm. Estimates: images 0 and 1 exact, image 2 moved 12.5 mm and image 3 24.5 mm away from
// the camera, image 4 missing.
struct HandCase {
  TinyDataset spec;
  std::vector<PoseEstimate> estimates;
};
HandCase MakeHandCase(bool depth) {
  HandCase c;
  c.spec.objects = {DefaultBox(1)};
  c.spec.write_depth = depth;
  const double shifts[4] = {0.0, 0.0, 12.5, 24.5};
  for (int im = 0; im < 5; ++im) {
    TinyImage image;
    image.im_id = im;
    image.gt = {InstanceAtMm(1, Vec3(0, 0, 800))};
    c.spec.images.push_back(image);
    if (im < 4) c.estimates.push_back(EstimateOf(0, im, image.gt[0], 1.0, Vec3(0, 0, shifts[im])));
  }
  return c;
}

TEST(EvaluatorTest, HandComputedScoresWithoutVsd) {
  const fs::path root = testing::TempDir();
  const HandCase c = MakeHandCase(/*depth=*/false);
  WriteTinyDataset(c.spec, root);
  const EvalReport r = Evaluate(root, c.estimates, FastOptions());
  EXPECT_FALSE(r.vsd_evaluated);
  ASSERT_FALSE(r.notices.empty());
  EXPECT_THAT(r.notices[0], HasSubstr("VSD skipped"));
  const EvalScores& s = r.overall;
  EXPECT_EQ(s.gt_instances, 5);
  EXPECT_EQ(s.estimates, 4);
  EXPECT_EQ(s.missing, 1);
  EXPECT_FALSE(s.ar_vsd.has_value());
  EXPECT_TRUE(s.recall_vsd.empty());
  // MSSD/d: 0, 0, 0.125 (correct from theta 0.15: 8 of 10), 0.245 (from 0.25: 6), missing.
  EXPECT_THAT(s.recall_mssd,
              ::testing::ElementsAre(0.4, 0.4, 0.6, 0.6, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8));
  EXPECT_DOUBLE_EQ(s.ar_mssd, 34.0 / 50.0);
  // MSPD of a 24.5 mm depth shift at 800 mm is about 1 px (x 640/128): correct at every
  // threshold; the missing estimate never.
  EXPECT_DOUBLE_EQ(s.ar_mspd, 0.8);
  EXPECT_DOUBLE_EQ(s.ar, (34.0 / 50.0 + 0.8) / 2.0);
  // ADD = ADD-S (nearest vertex is the same one) for 12.5 mm; for 24.5 mm the far face's
  // vertices (z = +15.5) are 6.5 mm from the shifted near face's (z = -15.5 + 24.5): ADD-S =
  // (4 * 24.5 + 4 * 6.5) / 8 = 15.5 mm.
  // ADD errors {0, 0, .0125, .0245, inf}: Y = .4 (i <= 12), .6 (13..24), .8 (>= 25):
  //   (12 * .4 + 12 * .6 + 75 * .8 + (.4 + .8) / 2) * 0.001 / 0.1 * 100 = 72.6.
  ASSERT_TRUE(s.add_auc.has_value());
  EXPECT_NEAR(*s.add_auc, 72.6, 1e-9);
  // ADD-S errors {0, 0, .0125, .0155, inf}: (12 * .4 + 3 * .6 + 84 * .8 + .6) = 74.4.
  EXPECT_NEAR(*s.adds_auc, 74.4, 1e-9);
  // ADD-0.1d (ADD, not symmetric): 0.125 and 0.245 fail.
  EXPECT_DOUBLE_EQ(*s.add_01d, 0.4);
  EXPECT_NEAR(*s.mean_re_deg, 0.0, 1e-6);
  EXPECT_NEAR(*s.mean_te_cm, (0 + 0 + 1.25 + 2.45) / 4, 1e-12);
  // Motion pairs (0,1) ok, (1,2) ok (0.125 < q, |dE| = 12.5 mm), (2,3): MSSD 0.245 fails q = .2,
  // passes q = .3 and .5 (|dE| = 12 mm), (3,4) missing.
  ASSERT_EQ(s.motion.size(), 3u);
  EXPECT_EQ(s.motion[0].p_px, 20.0);
  EXPECT_EQ(s.motion[0].q, 0.2);
  EXPECT_EQ(s.motion[2].p_px, 50.0);
  for (const MotionScore& m : s.motion) EXPECT_EQ(m.pairs, 4);
  EXPECT_DOUBLE_EQ(*s.motion[0].value, 0.5);
  EXPECT_DOUBLE_EQ(*s.motion[1].value, 0.75);
  EXPECT_DOUBLE_EQ(*s.motion[2].value, 0.75);
  EXPECT_EQ(r.settings.im_width, 128);
  EXPECT_TRUE(r.settings.im_width_from_image);
  EXPECT_EQ(r.num_estimates_ignored, 0);
  EXPECT_DOUBLE_EQ(r.average_time_per_image_s, 0.25);
  // One object, one scene: the groups equal the split.
  EXPECT_EQ(r.per_object.at(1).ar, s.ar);
  EXPECT_EQ(r.per_scene.at(0).ar, s.ar);
}

TEST(EvaluatorTest, AddAucUsesRawErrorsBeyondTheSphereGate) {
  // A 12 x 8 x 6 mm box (d = 15.6 mm) and an estimate 30.5 mm to the side: the translation
  // error exceeds d, so BOP's gate makes MSSD (and the gated ADD of ADD-0.1d) +inf, but the
  // AUC (METRICS.md "ADD / ADD-S AUC") uses the raw ADD = 30.5 mm and ADD-S <= 30.5 mm, both
  // under 0.1 m.
  const fs::path root = testing::TempDir();
  TinyDataset spec;
  TinyObject small;
  small.obj_id = 1;
  small.mesh_mm = BoxMesh(Vec3(12.0, 8.0, 6.0));
  small.info.diameter_m = std::sqrt(144.0 + 64.0 + 36.0) / 1000.0;
  small.info.min_m = Vec3(-0.006, -0.004, -0.003);
  small.info.size_m = Vec3(0.012, 0.008, 0.006);
  spec.objects = {small};
  spec.write_depth = false;
  TinyImage image;
  image.gt = {InstanceAtMm(1, Vec3(0, 0, 400))};
  spec.images = {image};
  WriteTinyDataset(spec, root);
  const std::vector<PoseEstimate> estimates = {
      EstimateOf(0, 0, image.gt[0], 1.0, Vec3(30.5, 0, 0))};
  const EvalScores s = Evaluate(root, estimates, FastOptions()).overall;
  EXPECT_DOUBLE_EQ(s.ar_mssd, 0.0);
  EXPECT_DOUBLE_EQ(*s.add_01d, 0.0);
  // One error of 30.5 mm: Y = 1 from x = 0.031 on, (0.5 + 69) * 0.001 / 0.1 * 100 = 69.5.
  ASSERT_TRUE(s.add_auc.has_value());
  EXPECT_NEAR(*s.add_auc, 69.5, 1e-9);
  ASSERT_TRUE(s.adds_auc.has_value());
  EXPECT_GE(*s.adds_auc, 69.5);
}

TEST(EvaluatorTest, WithDepthArIsTheMeanOfThree) {
  const fs::path root = testing::TempDir();
  const HandCase c = MakeHandCase(/*depth=*/true);
  WriteTinyDataset(c.spec, root);
  const EvalReport r = Evaluate(root, c.estimates, FastOptions());
  ASSERT_TRUE(r.vsd_evaluated);
  EXPECT_TRUE(r.notices.empty());
  const EvalScores& s = r.overall;
  ASSERT_TRUE(s.ar_vsd.has_value());
  ASSERT_EQ(s.recall_vsd.size(), 100u);
  // The exact estimates are VSD-correct at every (tau, theta); the missing one never.
  for (const double v : s.recall_vsd) {
    EXPECT_GE(v, 0.4);
    EXPECT_LE(v, 0.8);
  }
  // Shifted 12.5 mm behind a GT-rendered scene: all pixels visible, |dist_gt - dist_est| / d
  // about 0.125: misaligned at tau = 0.05 and 0.10, aligned from tau = 0.15.
  EXPECT_DOUBLE_EQ(s.recall_vsd[0 * 10 + 9], 0.4);
  EXPECT_DOUBLE_EQ(s.recall_vsd[2 * 10 + 9], 0.6);
  EXPECT_DOUBLE_EQ(s.ar_mssd, 34.0 / 50.0);
  EXPECT_DOUBLE_EQ(s.ar, (*s.ar_vsd + s.ar_mssd + s.ar_mspd) / 3.0);
  // VSD disabled by option: same MSSD/MSPD, AR = their mean.
  EvalOptions no_vsd = FastOptions();
  no_vsd.vsd = false;
  const EvalReport r2 = Evaluate(root, c.estimates, no_vsd);
  EXPECT_FALSE(r2.vsd_evaluated);
  EXPECT_DOUBLE_EQ(r2.overall.ar, (34.0 / 50.0 + 0.8) / 2.0);
}

TEST(EvaluatorTest, VsdUsesTheTestDepth) {
  const fs::path root = testing::TempDir();
  const HandCase c = MakeHandCase(/*depth=*/true);
  WriteTinyDataset(c.spec, root);
  // Images 0 and 1 (exact estimates): an occluder 600 mm in front of the object hides it in
  // image 0 (union empty: e = 1), and in image 1 the test depth is 10 mm in front of the
  // surface (within delta: visible, e = 0).
  const BopPaths paths{root, "test"};
  const double scale = c.spec.depth_scale_mm;
  WriteDepthImage(cv::Mat(c.spec.height, c.spec.width, CV_32F, cv::Scalar(0.2)), scale,
                  paths.DepthPath(0, 0));
  cv::Mat depth1 = ReadDepthImage(paths.DepthPath(0, 1), scale);
  depth1.setTo(0.7845f, depth1 > 0);  // front face at 784.5 mm
  WriteDepthImage(depth1, scale, paths.DepthPath(0, 1));
  const EvalReport r = Evaluate(root, {c.estimates[0], c.estimates[1]}, FastOptions());
  EXPECT_EQ(r.overall.gt_instances, 5);
  for (const double v : r.overall.recall_vsd) EXPECT_DOUBLE_EQ(v, 0.2);
  EXPECT_DOUBLE_EQ(r.overall.ar_mssd, 0.4);
}

TEST(EvaluatorTest, MssdExactlyAtAThresholdIsNotCorrect) {
  const fs::path root = testing::TempDir();
  TinyDataset spec;
  spec.objects = {DefaultBox(1)};
  TinyImage im;
  im.gt = {InstanceAtMm(1, Vec3(0, 0, 800))};
  spec.images = {im};
  WriteTinyDataset(spec, root);
  ASSERT_EQ(BopFractionThresholds()[4], 0.25);
  // MSSD = 25 mm = 0.25 d exactly: not < 0.25.
  const EvalReport r =
      Evaluate(root, {EstimateOf(0, 0, im.gt[0], 1.0, Vec3(0, 0, 25))}, FastOptions());
  EXPECT_THAT(r.overall.recall_mssd, ::testing::ElementsAre(0, 0, 0, 0, 0, 1, 1, 1, 1, 1));
  // A translation of exactly d (100 mm) is gated for the BOP figures: MSSD = inf, VSD = 1
  // where the sphere projections do not overlap, and ADD-0.1d fails. The ADD-S AUC is not
  // gated (METRICS.md "ADD / ADD-S AUC"): its raw ADD-S is below 0.1 m and counts.
  const EvalReport gated =
      Evaluate(root, {EstimateOf(0, 0, im.gt[0], 1.0, Vec3(100, 0, 0))}, FastOptions());
  EXPECT_EQ(gated.overall.ar_mssd, 0.0);
  EXPECT_GT(*gated.overall.adds_auc, 0.0);
  EXPECT_EQ(*gated.overall.add_01d, 0.0);
  EXPECT_EQ(*gated.overall.ar_vsd, 0.0);
  const EvalReport near =
      Evaluate(root, {EstimateOf(0, 0, im.gt[0], 1.0, Vec3(99, 0, 0))}, FastOptions());
  EXPECT_GT(*near.overall.adds_auc, 0.0);
}

TEST(EvaluatorTest, GroundTruthAsResultsGivesOne) {
  const fs::path root = testing::TempDir();
  TinyDataset spec;
  TinyObject cyl;
  cyl.obj_id = 3;
  cyl.mesh_mm = CylinderMesh(30, 40, 16);
  cyl.info.diameter_m = 0.1;
  cyl.info.symmetries_continuous = {ContinuousSymmetry{Vec3::UnitZ(), Vec3::Zero()}};
  spec.objects = {DefaultBox(1), cyl};
  for (int im = 0; im < 4; ++im) {
    TinyImage image;
    image.im_id = im;
    image.gt = {InstanceAtMm(1, Vec3(-60, 10.0 * im, 700), RotY(10.0 * im)),
                InstanceAtMm(3, Vec3(60, 0, 750), RotX(30)),
                InstanceAtMm(1, Vec3(10, -60, 800 - 5.0 * im), RotZ(20))};
    spec.images.push_back(image);
  }
  WriteTinyDataset(spec, root);
  const EvalReport r = Evaluate(root, EstimatesFromGt(root), FastOptions());
  ASSERT_TRUE(r.vsd_evaluated);
  EXPECT_EQ(r.overall.gt_instances, 12);
  EXPECT_EQ(r.overall.ar, 1.0);
  EXPECT_EQ(*r.overall.ar_vsd, 1.0);
  EXPECT_EQ(r.overall.ar_mssd, 1.0);
  EXPECT_EQ(r.overall.ar_mspd, 1.0);
  EXPECT_DOUBLE_EQ(*r.overall.add_auc, 100.0);
  EXPECT_DOUBLE_EQ(*r.overall.adds_auc, 100.0);
  EXPECT_EQ(*r.overall.add_01d, 1.0);
  EXPECT_EQ(*r.overall.mean_te_cm, 0.0);
  for (const MotionScore& m : r.overall.motion) EXPECT_EQ(*m.value, 1.0);
  EXPECT_EQ(r.per_object.at(3).ar, 1.0);
}

TEST(EvaluatorTest, SyntheticGroundTruthGivesOneAndPerturbationsDecreaseMonotonically) {
  const fs::path root = WriteSmallSynthDataset(testing::TempDir(), 7);
  const std::vector<PoseEstimate> gt = EstimatesFromGt(root);
  const ModelsInfo models = ReadModelsInfo(root / "models_eval" / "models_info.json");
  std::vector<double> ar, motion;
  for (const int level : {0, 1, 2, 4, 8, 16}) {
    std::vector<PoseEstimate> ests;
    for (const PoseEstimate& e : gt) {
      // Per image a fixed axis and direction; only the size grows with the level.
      Rng rng(11, static_cast<uint64_t>(e.scene_id * 1000 + e.im_id), "eval-test-perturb");
      const Vec3 axis = testing::RandomUnitVector(rng);
      const Vec3 direction = testing::RandomUnitVector(rng);
      ests.push_back(Perturbed(e, axis, 1.5 * level, direction,
                               0.01 * level * models.at(e.obj_id).diameter_m));
    }
    const EvalReport r = Evaluate(root, ests, FastOptions());
    ASSERT_TRUE(r.vsd_evaluated);
    ASSERT_GT(r.overall.gt_instances, 6);
    ar.push_back(r.overall.ar);
    motion.push_back(*r.overall.motion[2].value);
    if (level == 0) {
      EXPECT_EQ(r.overall.ar, 1.0);
      EXPECT_EQ(*r.overall.ar_vsd, 1.0);
      EXPECT_DOUBLE_EQ(*r.overall.add_auc, 100.0);
      EXPECT_EQ(*r.overall.add_01d, 1.0);
      for (const MotionScore& m : r.overall.motion) EXPECT_EQ(*m.value, 1.0);
    }
  }
  for (size_t i = 1; i < ar.size(); ++i) {
    EXPECT_LE(ar[i], ar[i - 1]) << "level index " << i;
    EXPECT_LE(motion[i], motion[i - 1]) << "level index " << i;
  }
  EXPECT_LT(ar.back(), 0.6);
  EXPECT_LT(ar[3], ar[1]);
  EXPECT_LT(motion.back(), motion.front());
}

TEST(EvaluatorTest, NoEstimatesAllFail) {
  const fs::path root = testing::TempDir();
  const HandCase c = MakeHandCase(/*depth=*/true);
  WriteTinyDataset(c.spec, root);
  const EvalReport r = Evaluate(root, {}, FastOptions());
  EXPECT_EQ(r.overall.missing, 5);
  EXPECT_EQ(r.overall.ar, 0.0);
  EXPECT_EQ(*r.overall.add_auc, 0.0);
  EXPECT_EQ(*r.overall.add_01d, 0.0);
  EXPECT_FALSE(r.overall.mean_re_deg.has_value());
  for (const MotionScore& m : r.overall.motion) EXPECT_EQ(*m.value, 0.0);
  EXPECT_EQ(r.average_time_per_image_s, -1.0);
}

// Two instances of the box in one image, 80 mm apart.
TinyDataset TwoInstances(double visib0, double visib1, int inst_count) {
  TinyDataset spec;
  spec.objects = {DefaultBox(1)};
  TinyImage im;
  im.gt = {InstanceAtMm(1, Vec3(-40, 0, 800), Mat3::Identity(), visib0),
           InstanceAtMm(1, Vec3(40, 0, 800), Mat3::Identity(), visib1)};
  spec.images = {im};
  spec.targets = {TestTarget{0, 0, 1, inst_count}};
  spec.write_depth = false;
  return spec;
}

TEST(EvaluatorTest, SeveralInstancesAreMatchedGreedilyInScoreOrder) {
  const fs::path root = testing::TempDir();
  const TinyDataset spec = TwoInstances(0.9, 0.9, 2);
  WriteTinyDataset(spec, root);
  const TinyImage& im = spec.images[0];
  // Each estimate on its own instance (listed in the other order): both matched.
  const EvalReport both = Evaluate(
      root, {EstimateOf(0, 0, im.gt[1], 0.9), EstimateOf(0, 0, im.gt[0], 0.8, Vec3(0, 0, 12.5))},
      FastOptions());
  EXPECT_EQ(both.overall.gt_instances, 2);
  EXPECT_EQ(both.overall.missing, 0);
  EXPECT_DOUBLE_EQ(both.overall.ar_mssd, (10 + 8) / 20.0);
  // Both near instance 0; the higher score (12.5 mm off) goes first. theta >= 0.15: it takes
  // instance 0 and the exact one is left with instance 1 (0.8 d away): 1 of 2. theta <= 0.1: the
  // first matches nothing and the exact one takes instance 0: 1 of 2.
  const EvalReport one = Evaluate(
      root, {EstimateOf(0, 0, im.gt[0], 0.5), EstimateOf(0, 0, im.gt[0], 0.9, Vec3(0, 0, 12.5))},
      FastOptions());
  EXPECT_THAT(one.overall.recall_mssd, ::testing::Each(0.5));
  // ADD assignment: the top estimate takes instance 0, the other one instance 1.
  EXPECT_EQ(one.overall.missing, 0);
}

TEST(EvaluatorTest, InstCountKeepsTheMostVisibleInstances) {
  const fs::path root = testing::TempDir();
  const TinyDataset spec = TwoInstances(0.5, 0.9, 1);
  WriteTinyDataset(spec, root);
  const TinyImage& im = spec.images[0];
  // Only instance 1 (visib 0.9) is valid: an exact estimate of instance 0 fails.
  const EvalReport on_hidden = Evaluate(root, {EstimateOf(0, 0, im.gt[0])}, FastOptions());
  EXPECT_EQ(on_hidden.overall.gt_instances, 1);
  EXPECT_EQ(on_hidden.overall.ar, 0.0);
  const EvalReport on_visible = Evaluate(root, {EstimateOf(0, 0, im.gt[1])}, FastOptions());
  EXPECT_EQ(on_visible.overall.ar, 1.0);
  // inst_count 1 keeps only the top-scored estimate.
  const EvalReport top = Evaluate(
      root, {EstimateOf(0, 0, im.gt[0], 0.9), EstimateOf(0, 0, im.gt[1], 0.8)}, FastOptions());
  EXPECT_EQ(top.overall.ar, 0.0);
  EXPECT_EQ(top.num_estimates_evaluated, 1);
  EXPECT_EQ(top.num_estimates_ignored, 1);
}

TEST(EvaluatorTest, TiedScoresKeepFileOrder) {
  const fs::path root = testing::TempDir();
  const TinyDataset spec = TwoInstances(0.5, 0.9, 1);
  WriteTinyDataset(spec, root);
  const TinyImage& im = spec.images[0];
  const PoseEstimate right = EstimateOf(0, 0, im.gt[1], 0.7);
  const PoseEstimate wrong = EstimateOf(0, 0, im.gt[1], 0.7, Vec3(300, 0, 0));
  EXPECT_EQ(Evaluate(root, {right, wrong}, FastOptions()).overall.ar, 1.0);
  EXPECT_EQ(Evaluate(root, {wrong, right}, FastOptions()).overall.ar, 0.0);
}

TEST(EvaluatorTest, EstimatesForNonTargetsAreIgnored) {
  const fs::path root = testing::TempDir();
  TinyDataset spec;
  spec.objects = {DefaultBox(1), DefaultBox(2)};
  spec.write_depth = false;
  for (int im = 0; im < 3; ++im) {
    TinyImage image;
    image.im_id = im;
    image.gt = {InstanceAtMm(1, Vec3(0, 0, 800)), InstanceAtMm(2, Vec3(50, 0, 900))};
    spec.images.push_back(image);
  }
  // Targets: object 1 in images 0 and 1 only.
  spec.targets = {TestTarget{0, 0, 1, 1}, TestTarget{0, 1, 1, 1}};
  WriteTinyDataset(spec, root);
  std::vector<PoseEstimate> ests = {EstimateOf(0, 0, spec.images[0].gt[0]),
                                    EstimateOf(0, 1, spec.images[1].gt[0], 1.0, Vec3(0, 0, 12.5))};
  const EvalReport base = Evaluate(root, ests, FastOptions());
  ests.push_back(EstimateOf(0, 2, spec.images[2].gt[0]));       // image not a target
  ests.push_back(EstimateOf(0, 0, spec.images[0].gt[1], 5.0));  // object 2 not a target here
  ests.push_back(EstimateOf(7, 0, spec.images[0].gt[0]));       // scene not in the dataset
  const EvalReport more = Evaluate(root, ests, FastOptions());
  EXPECT_EQ(ReportToJson(base)["scores"].dump(), ReportToJson(more)["scores"].dump());
  EXPECT_EQ(more.num_estimates_input, 5);
  EXPECT_EQ(more.num_estimates_evaluated, 2);
  EXPECT_EQ(more.num_estimates_ignored, 3);
  EXPECT_EQ(more.overall.gt_instances, 2);
  EXPECT_FALSE(more.per_object.count(2));
}

TEST(EvaluatorTest, DiscreteSymmetryFromModelsInfo) {
  const fs::path root = testing::TempDir();
  TinyDataset spec;
  TinyObject symmetric = DefaultBox(1), plain = DefaultBox(2);
  Sim3d half_turn;
  half_turn.rotation = RotZ(180);
  symmetric.info.symmetries_discrete = {half_turn};
  spec.objects = {symmetric, plain};
  TinyImage im;
  im.gt = {InstanceAtMm(1, Vec3(-50, 0, 800), RotX(20)),
           InstanceAtMm(2, Vec3(50, 0, 800), RotX(20))};
  spec.images = {im};
  WriteTinyDataset(spec, root);
  // Both estimated turned by 180 deg about the model's z axis, which maps the box onto itself.
  std::vector<PoseEstimate> ests;
  for (const TinyInstance& inst : im.gt) {
    PoseEstimate e = EstimateOf(0, 0, inst);
    e.cam_from_obj.rotation = inst.cam_from_obj.rotation * RotZ(180);
    ests.push_back(e);
  }
  const EvalReport r = Evaluate(root, ests, FastOptions());
  const EvalScores& sym = r.per_object.at(1);
  const EvalScores& asym = r.per_object.at(2);
  EXPECT_EQ(sym.ar_mssd, 1.0);
  EXPECT_EQ(sym.ar_mspd, 1.0);
  EXPECT_NEAR(*sym.ar_vsd, 1.0, 1e-12);  // the same surface is rendered
  EXPECT_EQ(*sym.add_01d, 1.0);          // ADD-S for a symmetric object (0 here)
  // ADD-S is ~1e-14 mm (float rounding), not exactly 0: Y(0) = 0, hence 99.5.
  EXPECT_GE(*sym.adds_auc, 99.5);
  EXPECT_LT(*sym.add_auc, 100.0);  // ADD itself is 2 |(30, 20)| = 72 mm
  // Not declared: MSSD = 72.1 mm = 0.72 d fails every theta; ADD-0.1d uses ADD.
  EXPECT_EQ(asym.ar_mssd, 0.0);
  EXPECT_EQ(*asym.add_01d, 0.0);
  EXPECT_GE(*asym.adds_auc, 99.5);
}

TEST(EvaluatorTest, ContinuousSymmetryFromModelsInfo) {
  const fs::path root = testing::TempDir();
  TinyDataset spec;
  TinyObject declared, undeclared;
  declared.obj_id = 1;
  declared.mesh_mm = CylinderMesh(30, 40, 16);
  declared.info.diameter_m = 0.1;
  declared.info.symmetries_continuous = {ContinuousSymmetry{Vec3::UnitZ(), Vec3::Zero()}};
  undeclared = declared;
  undeclared.obj_id = 2;
  undeclared.info.symmetries_continuous.clear();
  spec.objects = {declared, undeclared};
  TinyImage im;
  im.gt = {InstanceAtMm(1, Vec3(-50, 0, 700), RotX(40)),
           InstanceAtMm(2, Vec3(50, 0, 700), RotX(40))};
  spec.images = {im};
  WriteTinyDataset(spec, root);
  // A quarter turn about the axis maps the 16-gon onto itself.
  std::vector<PoseEstimate> ests;
  for (const TinyInstance& inst : im.gt) {
    PoseEstimate e = EstimateOf(0, 0, inst);
    e.cam_from_obj.rotation = inst.cam_from_obj.rotation * RotZ(90);
    ests.push_back(e);
  }
  const EvalReport r = Evaluate(root, ests, FastOptions());
  // 90 deg is 0.29 deg from the nearest of the 315 steps: MSSD = 2 * 30 sin(0.14 deg) = 0.15 mm.
  EXPECT_EQ(r.per_object.at(1).ar, 1.0);
  EXPECT_EQ(*r.per_object.at(1).add_01d, 1.0);
  // Undeclared: MSSD = 2 * 30 * sin(45 deg) = 42.4 mm: correct at theta 0.45 and 0.5 only.
  EXPECT_DOUBLE_EQ(r.per_object.at(2).ar_mssd, 0.2);
  EXPECT_EQ(*r.per_object.at(2).add_01d, 0.0);
}

TEST(EvaluatorTest, ThreadsDoNotChangeResults) {
  const fs::path root = WriteSmallSynthDataset(testing::TempDir(), 3);
  std::vector<PoseEstimate> ests;
  for (const PoseEstimate& e : EstimatesFromGt(root)) {
    Rng rng(5, static_cast<uint64_t>(e.scene_id * 1000 + e.im_id), "eval-test-threads");
    ests.push_back(Perturbed(e, testing::RandomUnitVector(rng), rng.Uniform(0, 15),
                             testing::RandomUnitVector(rng), rng.Uniform(0, 0.02)));
  }
  ests.pop_back();  // one missing
  EvalOptions one = FastOptions();
  one.bootstrap_samples = 200;
  EvalOptions four = one;
  four.threads = 4;
  size_t progress_calls = 0;
  four.progress = [&](size_t done, size_t total) {
    ++progress_calls;
    EXPECT_LE(done, total);
  };
  const EvalReport r1 = Evaluate(root, ests, one);
  const EvalReport r4 = Evaluate(root, ests, four);
  EXPECT_EQ(progress_calls, static_cast<size_t>(r4.num_target_images));
  EXPECT_EQ(ReportToJson(r1).dump(), ReportToJson(r4).dump());
  EXPECT_GT(r1.overall.ar, 0.0);
  EXPECT_LT(r1.overall.ar, 1.0);
  ASSERT_TRUE(r1.ar_ci95.has_value());
  EXPECT_LE(r1.ar_ci95->lo, r1.ar_ci95->hi);
}

TEST(EvaluatorTest, ReportsAreWritten) {
  const fs::path root = testing::TempDir();
  const HandCase c = MakeHandCase(/*depth=*/false);
  WriteTinyDataset(c.spec, root);
  const EvalReport r = Evaluate(root, c.estimates, FastOptions());
  WriteReportJson(r, root / "r.json");
  WriteReportMarkdown(r, root / "r.md");
  const nlohmann::json j = nlohmann::json::parse(ReadText(root / "r.json"));
  EXPECT_EQ(j["format"], "grcpose-eval-1");
  EXPECT_THAT(ReadText(root / "r.md"), HasSubstr("VSD skipped"));
}

// ---- input validation ----

const char kHeader[] = "scene_id,im_id,obj_id,score,R,t,time\n";
const char kGoodRow[] = "0,0,1,0.9,1 0 0 0 1 0 0 0 1,0 0 800,0.5\n";

void ExpectCsvError(const std::string& body, const std::string& line) {
  const fs::path path = testing::TempDir() / "results.csv";
  WriteText(path, std::string(kHeader) + body);
  try {
    ReadResultsCsv(path);
    ADD_FAILURE() << "no error for\n" << body;
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), path);
    EXPECT_THAT(e.what(), HasSubstr(line)) << body;
  }
}

TEST(EvaluatorInputTest, MalformedResultsCsvNamesTheLine) {
  EXPECT_EQ(ReadResultsCsv([] {
              const fs::path p = testing::TempDir() / "ok.csv";
              WriteText(p, std::string(kHeader) + kGoodRow);
              return p;
            }())
                .size(),
            1u);
  ExpectCsvError(std::string(kGoodRow) + "0,1,1,0.9,1 0 0 0 1 0 0 0 1,0 0 800\n", "line 3");
  ExpectCsvError(std::string(kGoodRow) + "0,1,1,high,1 0 0 0 1 0 0 0 1,0 0 800,0.5\n", "line 3");
  ExpectCsvError(std::string(kGoodRow) + "0,1,1,0.9,1 0 0 0 1 0 0 0,0 0 800,0.5\n", "line 3");
  ExpectCsvError(std::string(kGoodRow) + "0,0,2,0.9,1 0 0 0 1 0 0 0 1,0 0 800,0.7\n", "line 3");
  ExpectCsvError(std::string(kGoodRow) + "\n" + kGoodRow, "line 3");
  ExpectCsvError("0,0,1,0.9,1 0 0 0 1 0 0 0 1,0 0 800,0.5,9\n", "line 2");
}

class EvaluatorBadDatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = testing::TempDir();
    const HandCase c = MakeHandCase(/*depth=*/false);
    WriteTinyDataset(c.spec, root_);
    estimates_ = c.estimates;
  }
  InputError EvaluateError(const std::vector<PoseEstimate>& ests) {
    try {
      Evaluate(root_, ests, FastOptions());
    } catch (const InputError& e) {
      return e;
    }
    ADD_FAILURE() << "no InputError";
    return InputError("", "");
  }
  fs::path root_;
  std::vector<PoseEstimate> estimates_;
};

TEST_F(EvaluatorBadDatasetTest, UnknownObjectIdNamesModelsInfo) {
  std::vector<PoseEstimate> ests = estimates_;
  ests[1].obj_id = 42;
  EvalOptions o = FastOptions();
  o.results_path = root_ / "results.csv";
  try {
    Evaluate(root_, ests, o);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), root_ / "results.csv");
    EXPECT_THAT(e.what(), HasSubstr("object 42"));
    EXPECT_THAT(e.what(), HasSubstr("models_info.json"));
  }
}

TEST_F(EvaluatorBadDatasetTest, MissingModelNamesItsPath) {
  fs::remove(root_ / "models_eval" / "obj_000001.ply");
  const InputError e = EvaluateError(estimates_);
  EXPECT_EQ(e.path(), root_ / "models_eval" / "obj_000001.ply");
}

TEST_F(EvaluatorBadDatasetTest, MissingModelsInfoNamesItsPath) {
  fs::remove(root_ / "models_eval" / "models_info.json");
  const InputError e = EvaluateError(estimates_);
  EXPECT_EQ(e.path(), root_ / "models_eval" / "models_info.json");
}

TEST_F(EvaluatorBadDatasetTest, TargetObjectMissingFromModelsInfo) {
  WriteTestTargets({TestTarget{0, 0, 9, 1}}, root_ / "test_targets_bop19.json");
  const InputError e = EvaluateError(estimates_);
  EXPECT_EQ(e.path(), root_ / "models_eval" / "models_info.json");
  EXPECT_THAT(e.what(), HasSubstr("object 9"));
}

TEST_F(EvaluatorBadDatasetTest, MissingSceneFilesAndDepthNameTheirPaths) {
  fs::remove(root_ / "test" / "000000" / "scene_gt_info.json");
  EXPECT_EQ(EvaluateError(estimates_).path(), root_ / "test" / "000000" / "scene_gt_info.json");
  fs::remove(root_ / "test" / "000000" / "scene_gt.json");
  EXPECT_EQ(EvaluateError(estimates_).path(), root_ / "test" / "000000" / "scene_gt.json");
  EXPECT_EQ(
      [&] {
        try {
          Evaluate(root_ / "nope", estimates_, FastOptions());
        } catch (const InputError& e) {
          return e.path();
        }
        return fs::path();
      }(),
      root_ / "nope");
}

TEST(EvaluatorInputTest, PartlyMissingDepthIsAnError) {
  const fs::path root = testing::TempDir();
  const HandCase c = MakeHandCase(/*depth=*/true);
  WriteTinyDataset(c.spec, root);
  const fs::path depth = root / "test" / "000000" / "depth" / "000003.png";
  fs::remove(depth);
  try {
    Evaluate(root, c.estimates, FastOptions());
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), depth);
  }
}

TEST(EvaluatorInputTest, InvalidOptions) {
  EvalOptions o;
  o.threads = -1;
  EXPECT_FALSE(o.Validate().empty());
  EXPECT_THROW(Evaluate(testing::TempDir(), {}, o), OptionsError);
  EXPECT_TRUE(EvalOptions().Validate().empty());
}

}  // namespace
}  // namespace grcpose
