#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "grcpose/features/descriptor.h"
#include "grcpose/features/template_bank.h"
#include "grcpose/track/emission.h"
#include "grcpose/track/fgh_solver.h"
#include "grcpose/track/frame_estimator.h"
#include "grcpose/track/geocorr_matcher.h"
#include "testing/testing.h"
#include "track/track_testing.h"

namespace grcpose {
namespace {

using testing::Sim3Near;

Sim3d TruePose() {
  Sim3d p;
  p.rotation = So3Exp(Vec3(0.4, -0.6, 0.3));
  p.translation = Vec3(0.02, -0.01, 0.55);
  return p;
}

// An observation built directly from object points: scene samples are the projections of the
// front-facing points at the true pose, with the points' own descriptors (plus noise).
struct MatcherProblem {
  std::vector<Vec3> points, normals;
  Eigen::MatrixXf descriptors;
  Observation obs;
  std::vector<int> sample_of_point;
};

MatcherProblem MakeMatcherProblem(Rng& rng, const Sim3d& cam_from_obj) {
  MatcherProblem p;
  const int n = 300, dim = 32;
  p.descriptors.resize(n, dim);
  for (int i = 0; i < n; ++i) {
    const Vec3 d = testing::RandomUnitVector(rng);
    p.points.push_back(0.05 * d);  // a sphere of 10 cm diameter
    p.normals.push_back(d);
    for (int c = 0; c < dim; ++c) p.descriptors(i, c) = static_cast<float>(rng.Normal());
    p.descriptors.row(i).normalize();
  }
  p.obs.camera = testing::TestCamera();
  p.obs.depth_kind = DepthKind::kMeasured;
  p.obs.visible = true;
  p.sample_of_point.assign(n, -1);
  std::vector<Eigen::VectorXf> rows;
  int x_min = 1 << 20, y_min = 1 << 20, x_max = 0, y_max = 0;
  for (int i = 0; i < n; ++i) {
    const Vec3 pc = cam_from_obj * p.points[i];
    if ((cam_from_obj.rotation * p.normals[i]).dot(pc) >= 0) continue;
    const Vec2 uv = *p.obs.camera.Project(pc);
    p.sample_of_point[i] = static_cast<int>(p.obs.pixels.size());
    p.obs.pixels.push_back(uv);
    p.obs.points_in_cam.push_back(pc);
    p.obs.points_in_world.push_back(pc);
    p.obs.depths_m.push_back(pc.z());
    p.obs.valid.push_back(1);
    Eigen::VectorXf f = p.descriptors.row(i).transpose();
    for (int c = 0; c < dim; ++c) f[c] += 0.05f * static_cast<float>(rng.Normal());
    rows.push_back(f.normalized());
    x_min = std::min(x_min, static_cast<int>(uv.x()));
    y_min = std::min(y_min, static_cast<int>(uv.y()));
    x_max = std::max(x_max, static_cast<int>(uv.x()));
    y_max = std::max(y_max, static_cast<int>(uv.y()));
  }
  p.obs.num_valid = static_cast<int>(rows.size());
  p.obs.descriptors.resize(static_cast<Eigen::Index>(rows.size()), dim);
  for (size_t j = 0; j < rows.size(); ++j)
    p.obs.descriptors.row(static_cast<Eigen::Index>(j)) = rows[j].transpose();
  p.obs.mask_bbox = cv::Rect(x_min, y_min, x_max - x_min + 1, y_max - y_min + 1);
  p.obs.mask_area = p.obs.mask_bbox.area();
  return p;
}

// Fraction of matched points whose expected image point lies within 1 px of its true sample.
double CorrectFraction(const MatcherProblem& p, const SoftCorrespondences& c) {
  if (c.size() == 0) return 0;
  int correct = 0;
  for (size_t k = 0; k < c.size(); ++k) {
    const int j = p.sample_of_point[c.point_index[k]];
    if (j >= 0 && (c.u_bar[k] - p.obs.pixels[j]).norm() < 1.0) ++correct;
  }
  return static_cast<double>(correct) / c.size();
}

TEST(GeoCorrMatcher, SoftCorrespondencesCollapseOntoTruthAsCandidateApproaches) {
  Rng rng(testing::TestSeed());
  const Sim3d truth = TruePose();
  const MatcherProblem p = MakeMatcherProblem(rng, truth);
  MatcherOptions options;
  GeoCorrMatcher matcher(options, p.points, p.normals, p.descriptors);
  matcher.SetFrame(p.obs, 0.1);
  std::vector<double> fractions;
  for (const double angle_deg : {12.0, 6.0, 2.0, 0.0}) {
    Sim3d candidate = truth;
    candidate.rotation = truth.rotation * So3Exp(Vec3(0, 1, 0) * angle_deg * M_PI / 180);
    const SoftCorrespondences c = matcher.Match(candidate);
    fractions.push_back(CorrectFraction(p, c));
  }
  for (size_t k = 1; k < fractions.size(); ++k) EXPECT_GE(fractions[k] + 1e-9, fractions[k - 1]);
  EXPECT_GT(fractions.back(), 0.9);
}

TEST(GeoCorrMatcher, GeometricBiasSeparatesIdenticalAppearance) {
  // All descriptors identical: only the pose-conditioned bias can assign points, so the
  // correspondences follow the candidate (pose conditioning, paper §3.2).
  Rng rng(testing::TestSeed());
  const Sim3d truth = TruePose();
  MatcherProblem p = MakeMatcherProblem(rng, truth);
  p.descriptors.setOnes();
  p.descriptors.rowwise().normalize();
  p.obs.descriptors.setOnes();
  p.obs.descriptors.rowwise().normalize();
  GeoCorrMatcher matcher(MatcherOptions{}, p.points, p.normals, p.descriptors);
  matcher.SetFrame(p.obs, 0.1);
  EXPECT_GT(CorrectFraction(p, matcher.Match(truth)), 0.6);
}

TEST(GeoCorrMatcher, MemoryTokensAreExpectedSceneDescriptorsAndOptional) {
  Rng rng(testing::TestSeed());
  const Sim3d truth = TruePose();
  const MatcherProblem p = MakeMatcherProblem(rng, truth);
  GeoCorrMatcher matcher(MatcherOptions{}, p.points, p.normals, p.descriptors);
  matcher.SetFrame(p.obs, 0.1);
  std::vector<int> slots(p.points.size(), -1);
  for (size_t i = 0; i < slots.size(); i += 2) slots[i] = static_cast<int>(i / 2);
  matcher.SetMemorySlots(slots);
  const SoftCorrespondences with = matcher.Match(truth);
  ASSERT_GT(with.size(), 10u);
  ASSERT_EQ(with.token_descriptors.rows(), static_cast<Eigen::Index>(with.token_slot.size()));
  ASSERT_EQ(with.token_weight.size(), with.token_slot.size());
  // At the true pose each slotted point's mass sits on its own sample, so its token is that
  // sample's descriptor.
  int near = 0, tokens = 0;
  for (size_t k = 0, t = 0; k < with.size(); ++k) {
    const int i = with.point_index[k];
    if (slots[i] < 0) continue;
    ASSERT_LT(t, with.token_slot.size());
    EXPECT_EQ(with.token_slot[t], slots[i]);
    EXPECT_EQ(with.token_weight[t], with.weight[k]);
    const int j = p.sample_of_point[i];
    const Eigen::VectorXf token = with.token_descriptors.row(static_cast<Eigen::Index>(t));
    if (j >= 0 && token.normalized().dot(p.obs.descriptors.row(j)) > 0.95f) ++near;
    ++tokens;
    ++t;
  }
  EXPECT_EQ(tokens, static_cast<int>(with.token_slot.size()));
  EXPECT_GT(near, 0.9 * tokens);
  // Without tokens the correspondences are the same, bit for bit.
  const SoftCorrespondences without = matcher.Match(truth, /*with_tokens=*/false);
  EXPECT_TRUE(without.token_slot.empty());
  EXPECT_EQ(without.token_descriptors.rows(), 0);
  EXPECT_EQ(without.point_index, with.point_index);
  EXPECT_EQ(without.weight, with.weight);
  EXPECT_EQ(without.u_bar, with.u_bar);
  EXPECT_EQ(without.match_mass, with.match_mass);
}

TEST(FghSolver, RecoversPoseFromExactSoftCorrespondences) {
  Rng rng(testing::TestSeed());
  const Sim3d truth = TruePose();
  const MatcherProblem p = MakeMatcherProblem(rng, truth);
  SoftCorrespondences c;
  for (size_t i = 0; i < p.points.size(); ++i) {
    const int j = p.sample_of_point[i];
    if (j < 0) continue;
    c.point_index.push_back(static_cast<int>(i));
    c.u_bar.push_back(p.obs.pixels[j]);
    c.p_bar_in_cam.push_back(p.obs.points_in_cam[j]);
    c.has_point.push_back(1);
    c.weight.push_back(1.0);
    c.row_mass.push_back(1.0);
  }
  Sim3d parent = truth;
  parent.rotation = truth.rotation * So3Exp(Vec3(0.05, 0.05, 0));
  parent.translation += Vec3(0.005, -0.004, 0.01);
  FghSolverOptions options;
  options.estimate_scale = false;
  const FghSolveResult r = SolveFgh(c, p.points, p.obs.camera, parent, 0.1, options);
  ASSERT_TRUE(r.proj.has_value());
  ASSERT_TRUE(r.sim.has_value());
  EXPECT_THAT(r.proj->cam_from_obj, Sim3Near(truth, 0.05, 1e-4, 1e-9));
  EXPECT_THAT(r.sim->cam_from_obj, Sim3Near(truth, 1e-4, 1e-6, 1e-9));
}

TEST(FghSolver, RejectsCandidatesWithoutSupport) {
  SoftCorrespondences c;
  const FghSolveResult r =
      SolveFgh(c, {}, testing::TestCamera(), TruePose(), 0.1, FghSolverOptions{});
  EXPECT_FALSE(r.proj.has_value());
  EXPECT_FALSE(r.sim.has_value());
}

// The observation of a test frame, with the built-in descriptors and a fixed sampling seed.
Observation ObserveTestFrame(const FrameInput& frame) {
  BuiltinDescriptorExtractor extractor;
  const DenseDescriptors d = extractor.Extract(frame.bgr, frame.mask, 0);
  Rng obs_rng(1);
  return BuildObservation(frame, d, ObservationOptions{}, obs_rng);
}

TEST(Emission, RanksTruePoseFirstOnCleanFrame) {
  Rng rng(testing::TestSeed());
  const Mesh box = testing::MakeTexturedBox(rng, Vec3(0.08, 0.12, 0.05));
  const Sim3d truth = TruePose();
  const FrameInput frame =
      testing::RenderTestFrame(box, truth, testing::TestCamera(), 0, DepthKind::kMeasured);
  const Observation obs = ObserveTestFrame(frame);
  ASSERT_TRUE(obs.visible);
  EmissionScorer scorer(EmissionOptions{}, box);
  scorer.SetFrame(frame, obs, 0.15);
  std::vector<CandidateResiduals> residuals;
  residuals.push_back(scorer.Score(truth, 0.5));
  for (int k = 0; k < 20; ++k) {
    Sim3d wrong = truth;
    wrong.rotation = truth.rotation * testing::RotationOfAngle(rng, rng.Uniform(0.1, 1.5));
    wrong.translation += 0.01 * testing::RandomUnitVector(rng);
    residuals.push_back(scorer.Score(wrong, 0.5));
  }
  const std::vector<double> e = scorer.Combine(residuals);
  const auto best = std::max_element(e.begin(), e.end()) - e.begin();
  EXPECT_EQ(best, 0);
  EXPECT_GT(residuals[0].mask_f1, 0.97);
  EXPECT_LT(residuals[0].depth_residual, 0.01);
  EXPECT_GT(EmissionConfidence(residuals[0]), 0.8);
}

// RGB only, an occluder hides half of the object: where FrameInput::occluded marks it, the
// hidden half is not held against the true pose, and the centre term (the visible centroid is
// off-centre) is left out; without it a smaller, farther pose fits the half mask better.
TEST(Emission, OccludedPixelsAreNotEvidenceAgainstAPose) {
  Rng rng(testing::TestSeed());
  const Mesh box = testing::MakeTexturedBox(rng, Vec3(0.08, 0.12, 0.05));
  const Sim3d truth = TruePose();
  FrameInput frame =
      testing::RenderTestFrame(box, truth, testing::TestCamera(), 0, DepthKind::kNone);
  const cv::Rect box_px = cv::boundingRect(frame.mask);
  const cv::Rect right_half(box_px.x + box_px.width / 2, 0,
                            frame.mask.cols - box_px.x - box_px.width / 2, frame.mask.rows);
  frame.occluded = cv::Mat::zeros(frame.mask.size(), CV_8U);
  frame.occluded(right_half).setTo(255, frame.mask(right_half));
  frame.mask(right_half).setTo(0);
  const Observation obs = ObserveTestFrame(frame);
  ASSERT_TRUE(obs.visible);
  // Farther by 40%, with its centre moved onto the visible half.
  Sim3d receded = truth;
  const Vec2 centroid = obs.mask_centroid;
  const PinholeCamera camera = testing::TestCamera();
  receded.translation =
      1.4 * truth.translation.z() *
      Vec3((centroid.x() - camera.cx) / camera.fx, (centroid.y() - camera.cy) / camera.fy, 1);
  EmissionScorer with_hint(EmissionOptions{}, box);
  with_hint.SetFrame(frame, obs, 0.15);
  const CandidateResiduals truth_hinted = with_hint.Score(truth, 0.5);
  const CandidateResiduals receded_hinted = with_hint.Score(receded, 0.5);
  FrameInput no_hint_frame = frame;
  no_hint_frame.occluded = cv::Mat();
  EmissionScorer without_hint(EmissionOptions{}, box);
  without_hint.SetFrame(no_hint_frame, obs, 0.15);
  const CandidateResiduals truth_plain = without_hint.Score(truth, 0.5);
  const CandidateResiduals receded_plain = without_hint.Score(receded, 0.5);
  EXPECT_GT(truth_hinted.mask_f1, 0.95);
  EXPECT_GT(truth_hinted.mask_f1, receded_hinted.mask_f1);
  EXPECT_LT(truth_plain.mask_f1, 0.75);
  EXPECT_GT(receded_plain.mask_f1, truth_plain.mask_f1);
  // The centre term is left out with the hint: only F1 and support decide.
  const std::vector<double> e_hinted = with_hint.Combine({truth_hinted, receded_hinted});
  EXPECT_GT(e_hinted[0], e_hinted[1]);
}

class FrameEstimatorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Rng rng(7);
    mesh_ = testing::MakeTexturedBox(rng, Vec3(0.08, 0.12, 0.05));
    object_ = testing::OnboardTestObject(mesh_);
    bank_ = TemplateBank::Build(object_, extractor_);
  }
  // A frame with measured depth of the test object at TruePose().
  FrameInput MeasuredFrame() const {
    return testing::RenderTestFrame(mesh_, TruePose(), testing::TestCamera(), 0,
                                    DepthKind::kMeasured);
  }
  Sim3d TruePoseInObjectFrame() const {
    // The onboarded frame is the mesh centred on its bounding box (here: the same frame).
    return TruePose() * object_.obj_from_mesh.Inverse();
  }
  Mesh mesh_;
  OnboardedObject object_;
  BuiltinDescriptorExtractor extractor_;
  TemplateBank bank_;
};

// Emission renders an edge-collapsed copy of at most max_emission_faces faces of a mesh with
// vertex colours; a textured mesh keeps its texture (the render mesh). Mode refinement renders
// the render mesh (the mesh itself up to max_render_faces).
TEST_F(FrameEstimatorTest, EmissionRendersACopyWithinItsFaceBudget) {
  FrameEstimatorOptions options;
  options.max_emission_faces = 1000;
  ASSERT_GT(object_.mesh.faces.size(), 1000u);
  ASSERT_TRUE(object_.mesh.HasColors());  // the test box's blotches are vertex colours
  const FrameEstimator estimator(options, object_, bank_);
  EXPECT_LE(estimator.emission_mesh().faces.size(), 1000u);
  EXPECT_GE(estimator.emission_mesh().faces.size(), 500u);
  EXPECT_EQ(estimator.emission_mesh().vertex_colors.size(),
            estimator.emission_mesh().vertices.size());
  EXPECT_EQ(estimator.render_mesh().faces.size(), object_.mesh.faces.size());
  OnboardedObject textured = object_;
  textured.mesh.texture = cv::Mat(2, 2, CV_8UC3, cv::Scalar(40, 120, 200));
  textured.mesh.vertex_uvs.assign(textured.mesh.vertices.size(), Eigen::Vector2f(0.5f, 0.5f));
  const FrameEstimator kept(options, textured, bank_);
  EXPECT_TRUE(kept.emission_mesh().HasTexture());
  EXPECT_EQ(kept.emission_mesh().faces.size(), object_.mesh.faces.size());
  options.max_emission_faces = 50;
  EXPECT_FALSE(options.Validate().empty());
}

TEST_F(FrameEstimatorTest, FindsPoseWithMeasuredDepth) {
  const FrameInput frame =
      testing::RenderTestFrame(mesh_, TruePose(), testing::TestCamera(), 0, DepthKind::kMeasured);
  FrameEstimatorOptions options;
  options.top_k = 32;
  FrameEstimator estimator(options, object_, bank_);
  const FrameEstimate e = estimator.Estimate(frame, extractor_.Extract(frame.bgr, frame.mask, 0));
  ASSERT_TRUE(e.visible);
  ASSERT_GE(e.best, 0);
  const Sim3d truth = TruePoseInObjectFrame();
  const Sim3d& best = e.candidates[e.best].cam_from_obj;
  EXPECT_LT(RotationDistance(best, truth) * 180 / M_PI, 10.0) << best.ToString();
  EXPECT_LT(TranslationDistance(best, truth), 0.01);
  EXPECT_GT(e.confidence, 0.5);
  EXPECT_LE(static_cast<int>(e.candidates.size()), 32);
  for (const PoseCandidate& c : e.candidates) {
    for (const double v : c.evidence) EXPECT_TRUE(std::isfinite(v));
    EXPECT_TRUE(c.chart.allFinite());
  }
}

TEST_F(FrameEstimatorTest, ResultsDoNotDependOnTheThreadCount) {
  const FrameInput frame =
      testing::RenderTestFrame(mesh_, TruePose(), testing::TestCamera(), 0, DepthKind::kMeasured);
  const DenseDescriptors descriptors = extractor_.Extract(frame.bgr, frame.mask, 0);
  FrameEstimatorOptions options;
  options.top_k = 16;
  std::vector<FrameEstimate> estimates;
  for (const int threads : {1, 3}) {
    options.num_threads = threads;
    estimates.push_back(FrameEstimator(options, object_, bank_).Estimate(frame, descriptors));
  }
  ASSERT_EQ(estimates[0].candidates.size(), estimates[1].candidates.size());
  EXPECT_EQ(estimates[0].best, estimates[1].best);
  for (size_t h = 0; h < estimates[0].candidates.size(); ++h) {
    const PoseCandidate& a = estimates[0].candidates[h];
    const PoseCandidate& b = estimates[1].candidates[h];
    EXPECT_EQ(a.cam_from_obj.ToMatrix(), b.cam_from_obj.ToMatrix()) << h;  // bit-identical
    EXPECT_EQ(a.emission, b.emission) << h;
  }
}

TEST_F(FrameEstimatorTest, FindsPoseRgbOnly) {
  const FrameInput frame =
      testing::RenderTestFrame(mesh_, TruePose(), testing::TestCamera(), 0, DepthKind::kNone);
  FrameEstimatorOptions options;
  options.top_k = 32;
  FrameEstimator estimator(options, object_, bank_);
  const FrameEstimate e = estimator.Estimate(frame, extractor_.Extract(frame.bgr, frame.mask, 0));
  ASSERT_GE(e.best, 0);
  const Sim3d truth = TruePoseInObjectFrame();
  const Sim3d& best = e.candidates[e.best].cam_from_obj;
  EXPECT_LT(RotationDistance(best, truth) * 180 / M_PI, 15.0) << best.ToString();
  EXPECT_LT(TranslationDistance(best, truth), 0.05);
}

// A pool of one pose near the truth (8 degrees, 1 cm off) and wrong ones: with mode refinement
// the near one is refined densely and scored again, and the best row is then precise.
TEST_F(FrameEstimatorTest, RefinedModesAreScoredAgain) {
  const FrameInput frame = MeasuredFrame();
  const DenseDescriptors descriptors = extractor_.Extract(frame.bgr, frame.mask, 0);
  const Sim3d truth = TruePoseInObjectFrame();
  Rng rng(3);
  std::vector<Sim3d> pool;
  Sim3d near = truth;
  near.rotation = truth.rotation * testing::RotationOfAngle(rng, 8 * M_PI / 180);
  near.translation += 0.01 * testing::RandomUnitVector(rng);
  pool.push_back(near);
  for (int k = 0; k < 3; ++k) {
    Sim3d wrong = truth;
    wrong.rotation = truth.rotation * testing::RotationOfAngle(rng, (40 + 20 * k) * M_PI / 180);
    pool.push_back(wrong);
  }
  FrameEstimatorOptions options;
  options.refine_top = 0;  // no matcher + solver refinement: only the stage under test moves rows
  std::vector<FrameEstimate> estimates;
  for (const int modes : {0, 8}) {
    options.refine_modes = modes;
    estimates.push_back(
        FrameEstimator(options, object_, bank_)
            .Estimate(frame, descriptors, pool, std::nullopt, {}, PoolKind::kReduced));
  }
  const FrameEstimate& plain = estimates[0];
  const FrameEstimate& refined = estimates[1];
  ASSERT_GE(plain.best, 0);
  ASSERT_GE(refined.best, 0);
  EXPECT_EQ(plain.diagnostics.modes_refined, 0);
  EXPECT_GE(refined.diagnostics.modes_refined, 2);
  EXPECT_GE(refined.diagnostics.modes_accepted, 1);
  const Sim3d& best = refined.candidates[refined.best].cam_from_obj;
  EXPECT_LT(RotationDistance(best, truth) * 180 / M_PI, 1.5) << best.ToString();
  EXPECT_LT(TranslationDistance(best, truth), 0.003);
  EXPECT_LE(RotationDistance(best, truth),
            RotationDistance(plain.candidates[plain.best].cam_from_obj, truth));
  // A mask the tracker predicted and did not find reliable: no mode is refined against it.
  options.refine_modes = 8;
  const FrameEstimate unreliable = FrameEstimator(options, object_, bank_)
                                       .Estimate(frame, descriptors, pool, std::nullopt, {},
                                                 PoolKind::kReduced, MaskTrust::kUntrusted);
  EXPECT_EQ(unreliable.diagnostics.modes_refined, 0);
  // A predicted mask found reliable: refine_modes_predicted modes (and the prior mode at most).
  options.refine_modes_predicted = 1;
  const FrameEstimate predicted = FrameEstimator(options, object_, bank_)
                                      .Estimate(frame, descriptors, pool, std::nullopt, {},
                                                PoolKind::kReduced, MaskTrust::kPredicted);
  EXPECT_GE(predicted.diagnostics.modes_refined, 1);
  EXPECT_LE(predicted.diagnostics.modes_refined, 2);
  EXPECT_LT(predicted.diagnostics.modes_refined, refined.diagnostics.modes_refined);
  // RGB only: refined against the silhouette and colour unless switched off; proxy depth: never.
  auto modes_refined = [&](DepthKind kind, bool without_depth) {
    FrameInput f = frame;
    f.depth_kind = kind;
    if (kind == DepthKind::kNone) f.depth = cv::Mat();
    FrameEstimatorOptions o = options;
    o.refine_modes_without_depth = without_depth;
    const FrameEstimate e = FrameEstimator(o, object_, bank_)
                                .Estimate(f, descriptors, pool, std::nullopt, {},
                                          PoolKind::kReduced, MaskTrust::kGiven);
    EXPECT_TRUE(e.candidates[e.best].cam_from_obj.AllFinite());
    return e.diagnostics.modes_refined;
  };
  EXPECT_GE(modes_refined(DepthKind::kNone, true), 2);
  EXPECT_EQ(modes_refined(DepthKind::kNone, false), 0);
  EXPECT_EQ(modes_refined(DepthKind::kProxy, true), 0);
  // The best row is a refined pose (none of the unrefined rows), scored at that pose.
  for (const PoseCandidate& c : plain.candidates)
    EXPECT_NE(c.cam_from_obj.ToMatrix(), best.ToMatrix());
}

// H_prop's leading pose (pool rank 0) is refined as one more mode when the modes leave it out,
// and only once when it is a mode itself.
TEST_F(FrameEstimatorTest, TheTracksOwnHypothesisIsRefinedAsAMode) {
  const FrameInput frame = MeasuredFrame();
  const DenseDescriptors descriptors = extractor_.Extract(frame.bgr, frame.mask, 0);
  const Sim3d truth = TruePoseInObjectFrame();
  Rng rng(5);
  Sim3d near = truth, wrong = truth;
  near.rotation = truth.rotation * testing::RotationOfAngle(rng, 5 * M_PI / 180);
  wrong.rotation = truth.rotation * testing::RotationOfAngle(rng, 60 * M_PI / 180);
  FrameEstimatorOptions options;
  options.refine_top = 0;
  options.refine_modes = 1;  // the near pose leads
  auto estimate = [&](const std::vector<Sim3d>& propagated, bool prior_mode) {
    options.refine_prior_mode = prior_mode;
    return FrameEstimator(options, object_, bank_)
        .Estimate(frame, descriptors, propagated, std::nullopt, {}, PoolKind::kReduced);
  };
  const FrameEstimate with_prior = estimate({wrong, near}, true);
  const FrameEstimate without = estimate({wrong, near}, false);
  EXPECT_EQ(without.diagnostics.modes_refined, 1);
  EXPECT_EQ(with_prior.diagnostics.modes_refined, 2);
  // The best row is still the refined near pose.
  ASSERT_GE(with_prior.best, 0);
  EXPECT_LT(
      RotationDistance(with_prior.candidates[with_prior.best].cam_from_obj, truth) * 180 / M_PI,
      2.0);
  EXPECT_EQ(estimate({near, wrong}, true).diagnostics.modes_refined, 1);
}

TEST_F(FrameEstimatorTest, EmptyMaskIsAResultNotAnError) {
  FrameInput frame =
      testing::RenderTestFrame(mesh_, TruePose(), testing::TestCamera(), 0, DepthKind::kMeasured);
  frame.mask.setTo(0);
  FrameEstimator estimator(FrameEstimatorOptions{}, object_, bank_);
  const FrameEstimate e = estimator.Estimate(frame, extractor_.Extract(frame.bgr, frame.mask, 0));
  EXPECT_FALSE(e.visible);
  EXPECT_EQ(e.best, -1);
  EXPECT_TRUE(e.candidates.empty());
}

TEST_F(FrameEstimatorTest, GeneratedMeshScaleIsEstimatedFromDepth) {
  // The tracker's mesh is the model scaled by 2.5 (an image-to-3D output of unknown scale).
  Mesh generated = mesh_;
  TransformMesh(generated, Sim3d{Mat3::Identity(), Vec3::Zero(), 2.5});
  const OnboardedObject object = testing::OnboardTestObject(generated);
  const TemplateBank bank = TemplateBank::Build(object, extractor_);
  const FrameInput frame =
      testing::RenderTestFrame(mesh_, TruePose(), testing::TestCamera(), 0, DepthKind::kMeasured);
  FrameEstimatorOptions options;
  options.top_k = 32;
  options.metric_scale = false;
  FrameEstimator estimator(options, object, bank);
  const FrameEstimate e = estimator.Estimate(frame, extractor_.Extract(frame.bgr, frame.mask, 0));
  ASSERT_GE(e.best, 0);
  const Sim3d& best = e.candidates[e.best].cam_from_obj;
  EXPECT_NEAR(best.scale, 1.0 / 2.5, 0.04);
  EXPECT_LT(RotationDistance(best, TruePose()) * 180 / M_PI, 12.0);
}

}  // namespace
}  // namespace grcpose
