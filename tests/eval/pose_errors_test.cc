// Pose errors, symmetries and numeric helpers against hand-computed values (METRICS.md "Pose
// errors", "Symmetries").

#include "grcpose/eval/pose_errors.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "eval/eval_testing.h"
#include "grcpose/eval/numeric.h"
#include "grcpose/eval/symmetries.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using eval_testing::RotX;
using eval_testing::RotZ;

constexpr double kInf = std::numeric_limits<double>::infinity();
const double kSqrt2 = std::sqrt(2.0);

// Four vertices in mm: distinct distances make nearest neighbours unambiguous.
std::vector<Vec3> Points() { return {{10, 0, 0}, {-10, 0, 0}, {0, 20, 0}, {0, 0, 30}}; }

PoseMm Pose(const Mat3& r, const Vec3& t_mm) {
  PoseMm p;
  p.rotation = r;
  p.translation_mm = t_mm;
  return p;
}

const std::vector<SymmetryTransform> kNoSymmetry = {SymmetryTransform{}};

TEST(PoseErrorsTest, TranslationOnlyGivesTheShiftForEveryDistanceError) {
  const PoseMm gt = Pose(Mat3::Identity(), Vec3(0, 0, 500));
  const PoseMm est = Pose(Mat3::Identity(), Vec3(3, 4, 500));  // |(3, 4, 0)| = 5 mm
  EXPECT_NEAR(Mssd(est, gt, Points(), kNoSymmetry), 5.0, 1e-12);
  EXPECT_NEAR(Add(est, gt, Points()), 5.0, 1e-12);
  EXPECT_NEAR(AddS(est, gt, Points()), 5.0, 1e-12);
  EXPECT_NEAR(TranslationErrorMm(est.translation_mm, gt.translation_mm), 5.0, 1e-12);
  EXPECT_EQ(RotationErrorDeg(est.rotation, gt.rotation), 0.0);
}

TEST(PoseErrorsTest, QuarterTurnAboutZ) {
  // x -> Rz(90) x: (10,0,0)->(0,10,0), (-10,0,0)->(0,-10,0), (0,20,0)->(-20,0,0), (0,0,30) fixed.
  const PoseMm gt = Pose(Mat3::Identity(), Vec3(0, 0, 500));
  const PoseMm est = Pose(RotZ(90), Vec3(0, 0, 500));
  // Per-vertex distances 10 sqrt2, 10 sqrt2, 20 sqrt2, 0.
  EXPECT_NEAR(Mssd(est, gt, Points(), kNoSymmetry), 20 * kSqrt2, 1e-9);
  EXPECT_NEAR(Add(est, gt, Points()), (10 * kSqrt2 + 10 * kSqrt2 + 20 * kSqrt2) / 4, 1e-9);
  // Nearest estimate vertex of each GT vertex: 10 sqrt2 (two at that distance), 10 (to
  // (-20,0,0)), 10 (to (0,10,0)), 0.
  EXPECT_NEAR(AddS(est, gt, Points()), (10 * kSqrt2 + 10 + 10 + 0) / 4, 1e-9);
  EXPECT_NEAR(RotationErrorDeg(est.rotation, gt.rotation), 90.0, 1e-9);
}

TEST(PoseErrorsTest, RotationAndTranslationErrors) {
  EXPECT_NEAR(RotationErrorDeg(RotX(30) * RotZ(10), RotZ(10)), 30.0, 1e-9);
  EXPECT_NEAR(RotationErrorDeg(RotZ(180), Mat3::Identity()), 180.0, 1e-6);
  // Clipping: a trace a hair above 3 still gives 0, not NaN.
  Mat3 r = Mat3::Identity();
  r(0, 0) = 1.0 + 1e-12;
  EXPECT_EQ(RotationErrorDeg(r, Mat3::Identity()), 0.0);
  EXPECT_NEAR(TranslationErrorMm(Vec3(3, 4, 12), Vec3::Zero()), 13.0, 1e-12);
}

TEST(PoseErrorsTest, MspdOfASmallShiftIsTheMaximalPixelShift) {
  Mat3 k;
  k << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  const PoseMm gt = Pose(Mat3::Identity(), Vec3(0, 0, 1000));
  const PoseMm est = Pose(Mat3::Identity(), Vec3(2, 0, 1000));
  // u = 500 X / Z + 320: a 2 mm shift moves points at Z = 1000 by 1 px and (0,0,30) (Z = 1030)
  // by 1000 / 1030 px.
  EXPECT_NEAR(Mspd(est, gt, k, Points(), kNoSymmetry), 1.0, 1e-9);
  // y shift of 3 mm: 1.5 px.
  EXPECT_NEAR(Mspd(Pose(Mat3::Identity(), Vec3(0, 3, 1000)), gt, k, Points(), kNoSymmetry), 1.5,
              1e-9);
  const Vec2 p = ProjectPoint(k, gt, Vec3(10, -20, 0));
  EXPECT_NEAR(p.x(), 325.0, 1e-12);
  EXPECT_NEAR(p.y(), 230.0, 1e-12);
}

TEST(PoseErrorsTest, DiscreteSymmetryWithTranslation) {
  // Symmetry x -> Rx(180) x + (0, 0, 30).
  SymmetryTransform flip;
  flip.rotation = RotX(180);
  flip.translation_mm = Vec3(0, 0, 30);
  const std::vector<SymmetryTransform> syms = SymmetryTransformations({flip}, {});
  ASSERT_EQ(syms.size(), 2u);
  EXPECT_TRUE(syms[0].rotation.isIdentity());
  EXPECT_TRUE(syms[0].translation_mm.isZero());

  const PoseMm gt = Pose(RotZ(20), Vec3(10, -5, 600));
  // The symmetric GT pose (R_g R_s, R_g t_s + t_g) itself: error 0.
  PoseMm sym_gt =
      Pose(gt.rotation * flip.rotation, gt.rotation * flip.translation_mm + gt.translation_mm);
  EXPECT_NEAR(Mssd(sym_gt, gt, Points(), syms), 0.0, 1e-9);
  // (R_g R_s, t_g): |R_g t_s| = 30 from the symmetric pose; from the identity the vertices
  // (0,20,0) and (0,0,30) flip to (0,-20,0) and (0,0,-30): 40 and 60, max 60. min(60, 30) = 30.
  const PoseMm est = Pose(gt.rotation * flip.rotation, gt.translation_mm);
  EXPECT_NEAR(Mssd(est, gt, Points(), syms), 30.0, 1e-9);
  EXPECT_NEAR(Mssd(est, gt, Points(), kNoSymmetry), 60.0, 1e-9);
  // MSPD also takes the minimum over S.
  Mat3 k;
  k << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  EXPECT_NEAR(Mspd(sym_gt, gt, k, Points(), syms), 0.0, 1e-9);
  EXPECT_GT(Mspd(sym_gt, gt, k, Points(), kNoSymmetry), 10.0);
  // ADD never uses symmetries.
  EXPECT_GT(Add(sym_gt, gt, Points()), 10.0);
}

TEST(PoseErrorsTest, ContinuousSymmetryIsDiscretisedIn315Steps) {
  ContinuousSymmetryMm about_z;
  about_z.axis = Vec3(0, 0, 2);  // normalised inside
  const std::vector<SymmetryTransform> syms = SymmetryTransformations({}, {about_z});
  ASSERT_EQ(syms.size(), 315u);  // ceil(pi / 0.01)
  const double step = 2 * std::numbers::pi / 315;
  EXPECT_TRUE(syms[0].rotation.isApprox(Mat3::Identity(), 1e-15));
  EXPECT_TRUE(syms[7].rotation.isApprox(RotZ(7 * step * 180 / std::numbers::pi), 1e-12));

  // A rim of radius 20 about z: Rz(37 deg) against the nearest discretised rotation moves the
  // rim by 2 r sin(delta / 2), delta = the angular distance to the nearest multiple of step.
  const std::vector<Vec3> rim = {{20, 0, 0}, {0, 20, 0}, {-20, 0, 0}, {0, -20, 0}, {0, 0, 10}};
  const PoseMm gt = Pose(Mat3::Identity(), Vec3(0, 0, 500));
  const PoseMm est = Pose(RotZ(37), Vec3(0, 0, 500));
  const double angle = 37 * std::numbers::pi / 180;
  const double delta = std::abs(angle - std::round(angle / step) * step);
  EXPECT_GT(delta, 1e-4);
  EXPECT_NEAR(Mssd(est, gt, rim, syms), 2 * 20 * std::sin(delta / 2), 1e-9);
  EXPECT_NEAR(Mssd(est, gt, rim, kNoSymmetry), 2 * 20 * std::sin(angle / 2), 1e-9);

  // A coarser step: ceil(pi / 0.5) = 7 rotations.
  EXPECT_EQ(SymmetryTransformations({}, {about_z}, 0.5).size(), 7u);
}

TEST(PoseErrorsTest, ContinuousSymmetryWithOffsetKeepsTheAxisFixed) {
  ContinuousSymmetryMm sym;
  sym.axis = Vec3(0, 1, 0);
  sym.offset_mm = Vec3(5, 0, -3);
  const std::vector<SymmetryTransform> syms = SymmetryTransformations({}, {sym});
  for (const size_t i : {size_t{0}, size_t{1}, size_t{100}, size_t{314}}) {
    // t_i = -R_i offset + offset: points on the axis through the offset stay where they are.
    const Vec3 on_axis = sym.offset_mm + Vec3(0, 7, 0);
    EXPECT_TRUE((syms[i].rotation * on_axis + syms[i].translation_mm).isApprox(on_axis, 1e-12))
        << i;
  }
}

TEST(PoseErrorsTest, SymmetrySetOrderDiscreteOuterContinuousInner) {
  SymmetryTransform d;
  d.rotation = RotX(180);
  d.translation_mm = Vec3(1, 2, 3);
  ContinuousSymmetryMm c1, c2;
  c1.axis = Vec3::UnitZ();
  c2.axis = Vec3::UnitX();
  const std::vector<SymmetryTransform> cont = SymmetryTransformations({}, {c1, c2});
  ASSERT_EQ(cont.size(), 630u);  // continuous entries concatenated, not composed
  const std::vector<SymmetryTransform> all = SymmetryTransformations({d}, {c1, c2});
  ASSERT_EQ(all.size(), 2u * 630u);
  // S[j * |C| + i] = (R_c R_d, R_c t_d + t_c) with d = D[j], c = C[i].
  const SymmetryTransform& s = all[630 + 400];
  const SymmetryTransform& c = cont[400];
  EXPECT_TRUE(s.rotation.isApprox(c.rotation * d.rotation, 1e-12));
  EXPECT_TRUE(s.translation_mm.isApprox(c.rotation * d.translation_mm + c.translation_mm, 1e-12));
  EXPECT_TRUE(all[400].rotation.isApprox(c.rotation, 1e-15));
}

TEST(PoseErrorsTest, SymmetriesFromModelInfoAreInMillimetres) {
  ModelInfo info;
  info.diameter_m = 0.1;
  Sim3d flip;
  flip.rotation = RotZ(180);
  flip.translation = Vec3(0, 0, 0.0123);
  info.symmetries_discrete.push_back(flip);
  const std::vector<SymmetryTransform> syms = SymmetryTransformations(info);
  ASSERT_EQ(syms.size(), 2u);
  EXPECT_EQ(syms[1].translation_mm.z(), 12.3);  // the file's decimal, exactly
  info.symmetries_continuous.push_back(ContinuousSymmetry{Vec3::UnitZ(), Vec3(0.002, 0, 0)});
  EXPECT_EQ(SymmetryTransformations(info).size(), 630u);
}

TEST(PoseErrorsTest, BopAxisRotationMatchesAngleAxis) {
  const Vec3 axis(1, -2, 0.5);
  const Mat3 expected = Eigen::AngleAxisd(0.7, axis.normalized()).toRotationMatrix();
  EXPECT_TRUE(BopAxisRotation(0.7, axis).isApprox(expected, 1e-14));
}

TEST(PoseErrorsTest, TranslationGateIsStrict) {
  // ||t_e - t_g|| = |(30, 40, 0)| = 50 exactly.
  const Vec3 tg(0, 0, 500), te(30, 40, 500);
  EXPECT_FALSE(BoundingSpheresOverlap(te, tg, 50.0));
  EXPECT_TRUE(BoundingSpheresOverlap(te, tg, std::nextafter(50.0, 100.0)));

  const PoseMm gt = Pose(Mat3::Identity(), tg), est = Pose(Mat3::Identity(), te);
  Mat3 k;
  k << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  const std::vector<Vec3> pts = Points();  // EstimatePoseErrors keeps a reference
  const EstimatePoseErrors gated(est, pts, 50.0, kNoSymmetry);
  EXPECT_EQ(gated.Mssd(gt), kInf);
  EXPECT_EQ(gated.Add(gt), kInf);
  EXPECT_EQ(gated.AddS(gt), kInf);
  EXPECT_TRUE(std::isfinite(gated.Mspd(gt, k)));  // never gated
  EXPECT_NEAR(gated.Mspd(gt, k), Mspd(est, gt, k, Points(), kNoSymmetry), 1e-12);

  const EstimatePoseErrors open(est, pts, std::nextafter(50.0, 100.0), kNoSymmetry);
  EXPECT_NEAR(open.Mssd(gt), 50.0, 1e-12);
  EXPECT_NEAR(open.Add(gt), 50.0, 1e-12);
  // Shifted 50 mm, some GT vertices are closer to other estimate vertices than to their own.
  EXPECT_NEAR(open.AddS(gt), AddS(est, gt, Points()), 1e-12);
  EXPECT_LT(open.AddS(gt), 50.0);
}

TEST(PoseErrorsTest, EstimatePoseErrorsAgreesWithTheFreeFunctions) {
  ContinuousSymmetryMm about_z;
  const std::vector<SymmetryTransform> syms = SymmetryTransformations({}, {about_z});
  Mat3 k;
  k << 600, 0, 320, 0, 610, 240, 0, 0, 1;
  const PoseMm est = Pose(RotX(10) * RotZ(50), Vec3(4, -3, 480));
  const std::vector<Vec3> pts = Points();
  const EstimatePoseErrors errors(est, pts, 100.0, syms);
  for (const PoseMm& gt : {Pose(RotZ(5), Vec3(0, 0, 500)), Pose(RotX(-20), Vec3(10, 5, 470))}) {
    EXPECT_EQ(errors.Mssd(gt), Mssd(est, gt, Points(), syms));
    EXPECT_EQ(errors.Mspd(gt, k), Mspd(est, gt, k, Points(), syms));
    EXPECT_EQ(errors.Add(gt), Add(est, gt, Points()));
    EXPECT_EQ(errors.AddS(gt), AddS(est, gt, Points()));
  }
}

TEST(PoseErrorsTest, MinimumOverSymmetriesEqualsTheExhaustiveMinimumBitForBit) {
  // The per-symmetry maxima stop early once they exceed the best so far; the result must be
  // exactly min_s max_x of the exhaustive computation.
  std::vector<Vec3> pts;
  Rng rng(testing::TestSeed());
  for (int i = 0; i < 500; ++i) {
    pts.emplace_back(rng.Uniform(-40, 40), rng.Uniform(-40, 40), rng.Uniform(-20, 20));
  }
  SymmetryTransform flip;
  flip.rotation = RotX(180);
  ContinuousSymmetryMm about_z;
  const std::vector<SymmetryTransform> syms = SymmetryTransformations({flip}, {about_z});
  Mat3 k;
  k << 600, 0, 320, 0, 600, 240, 0, 0, 1;
  for (int trial = 0; trial < 5; ++trial) {
    const PoseMm gt = Pose(RotX(rng.Uniform(-90, 90)) * RotZ(rng.Uniform(0, 360)),
                           Vec3(rng.Uniform(-50, 50), rng.Uniform(-50, 50), 600));
    const PoseMm est = Pose(gt.rotation * RotZ(rng.Uniform(0, 360)) * RotX(rng.Uniform(-5, 5)),
                            gt.translation_mm + Vec3(rng.Uniform(-9, 9), 0, rng.Uniform(-9, 9)));
    double mssd = kInf, mspd = kInf;
    for (const SymmetryTransform& s : syms) {
      mssd = std::min(mssd, Mssd(est, gt, pts, {s}));
      mspd = std::min(mspd, Mspd(est, gt, k, pts, {s}));
    }
    EXPECT_EQ(Mssd(est, gt, pts, syms), mssd) << trial;
    EXPECT_EQ(Mspd(est, gt, k, pts, syms), mspd) << trial;
    const EstimatePoseErrors errors(est, pts, 1000.0, syms);
    EXPECT_EQ(errors.Mssd(gt), mssd);
    EXPECT_EQ(errors.Mspd(gt, k), mspd);
  }
}

TEST(PoseErrorsTest, AddSUsesTheExactNearestNeighbourOnManyPoints) {
  // A 7 x 7 x 7 grid with 10 mm spacing; nanoflann's answer against brute force.
  std::vector<Vec3> grid;
  for (int i = 0; i < 7; ++i) {
    for (int j = 0; j < 7; ++j) {
      for (int l = 0; l < 7; ++l) grid.emplace_back(10.0 * i, 10.0 * j, 10.0 * l);
    }
  }
  const PoseMm gt = Pose(RotZ(3), Vec3(1, 2, 400));
  const PoseMm est = Pose(RotX(17) * RotZ(-8), Vec3(6, -2, 404));
  double sum = 0;
  for (const Vec3& x : grid) {
    const Vec3 g = gt.rotation * x + gt.translation_mm;
    double best = kInf;
    for (const Vec3& y : grid)
      best = std::min(best, (g - (est.rotation * y + est.translation_mm)).norm());
    sum += best;
  }
  EXPECT_NEAR(AddS(est, gt, grid), sum / grid.size(), 1e-9);
  // The shared model-frame tree (the evaluator's path) gives the same exact nearest distances.
  const ModelPointIndex model_index(grid);
  const std::vector<SymmetryTransform> no_syms = SymmetryTransformations({}, {});
  const EstimatePoseErrors shared(est, grid, 200.0, no_syms, &model_index);
  EXPECT_NEAR(shared.AddS(gt), sum / grid.size(), 1e-9);
  EXPECT_NEAR(shared.AddS(gt), AddS(est, gt, grid), 1e-12);
}

TEST(PoseErrorsTest, SphereProjectionGateIsStrict) {
  // z = 1024 and r = 32: ||p1.xy/z - p2.xy/z|| = 64 / 1024 = 0.0625 = 32 (2 / 1024), all exact.
  EXPECT_FALSE(SphereProjectionsOverlap(32.0, Vec3(0, 0, 1024), Vec3(64, 0, 1024)));
  EXPECT_TRUE(SphereProjectionsOverlap(32.0, Vec3(0, 0, 1024), Vec3(63.9, 0, 1024)));
  EXPECT_FALSE(SphereProjectionsOverlap(32.0, Vec3(0, 0, 0), Vec3(0, 0, 1024)));
  EXPECT_FALSE(SphereProjectionsOverlap(32.0, Vec3(0, 0, 1024), Vec3(0, 0, 0)));
  // Different depths: thresh = 32 (1/1024 + 1/512) = 0.09375; |0 - 48/512| = 0.09375.
  EXPECT_FALSE(SphereProjectionsOverlap(32.0, Vec3(0, 0, 1024), Vec3(48, 0, 512)));
  EXPECT_TRUE(SphereProjectionsOverlap(32.0, Vec3(0, 0, 1024), Vec3(0, 47, 512)));
}

// ---- VSD ----

RenderedDistance Row(int x0, const std::vector<double>& values) {
  RenderedDistance r;
  r.box = cv::Rect(x0, 0, static_cast<int>(values.size()), 1);
  r.dist = cv::Mat(1, static_cast<int>(values.size()), CV_64F);
  for (size_t i = 0; i < values.size(); ++i) r.dist.at<double>(0, static_cast<int>(i)) = values[i];
  return r;
}

TEST(VsdTest, HandComputedErrorsAtTheTenTaus) {
  // One image row, d = 100 mm, delta = 15 mm.
  //   x:        0    1    2    3    4    5    6    7
  //   test:     0  500  500  500  480  500    0  500
  //   gt:       -  500  503  510  500  515    -    -
  //   est:      -    -  503  531  560  520  540    -
  // visib_gt: x1, x2, x3 (diff <= 15), x5 (diff == 15 exactly: visible); x4 occluded (20).
  // visib_est: x2 (own), x3 and x5 (own diff 31 / 20 but visib_gt there and est > 0),
  //   x6 (test depth 0); x4: own diff 80, not visib_gt.
  // union = {1, 2, 3, 5, 6} (5), inter = {2, 3, 5} (3), dists = {0, 0.21, 0.05}.
  cv::Mat test(1, 8, CV_64F);
  const double test_values[8] = {0, 500, 500, 500, 480, 500, 0, 500};
  for (int x = 0; x < 8; ++x) test.at<double>(0, x) = test_values[x];
  const RenderedDistance gt = Row(1, {500, 503, 510, 500, 515});
  const RenderedDistance est = Row(2, {503, 531, 560, 520, 540});
  const auto taus = BopFractionThresholds();
  const VsdErrors e = VsdFromDistances(test, gt, est, 100.0, kVsdDeltaMm, taus);
  // e(tau) = (count(dists >= tau) + 5 - 3) / 5: tau 0.05: 2 (0.05 >= 0.05); 0.10-0.20: 1;
  // 0.25-0.50: 0.
  const double expected[10] = {0.8, 0.6, 0.6, 0.6, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4};
  for (int i = 0; i < 10; ++i) EXPECT_DOUBLE_EQ(e[i], expected[i]) << "tau " << taus[i];

  // A smaller delta (ITODD's 5 mm) hides x3 and x5 from the GT too: union = {1, 2, 6} and
  // x3, x5 are no longer visible for the estimate: inter = {2}, e = (0 + 2) / 3.
  const VsdErrors e5 = VsdFromDistances(test, gt, est, 100.0, 5.0, taus);
  for (int i = 0; i < 10; ++i) EXPECT_DOUBLE_EQ(e5[i], 2.0 / 3.0);
}

TEST(VsdTest, FromTestDepthEqualsFromFullDistance) {
  Mat3 k;
  k << 100, 0, 15.5, 0, 110, 12, 0, 0, 1;
  const DistanceConverter conv(k, 32, 24);
  Rng rng(testing::TestSeed());
  cv::Mat depth(24, 32, CV_32F), gt_depth(24, 32, CV_32F, cv::Scalar(0.0f)),
      est_depth(24, 32, CV_32F, cv::Scalar(0.0f));
  for (int y = 0; y < 24; ++y) {
    for (int x = 0; x < 32; ++x) {
      depth.at<float>(y, x) =
          rng.Uniform() < 0.1 ? 0.0f : static_cast<float>(rng.Uniform(480, 520));
      if (x > 4 && x < 20 && y > 3)
        gt_depth.at<float>(y, x) = static_cast<float>(rng.Uniform(490, 510));
      if (x > 8 && x < 28 && y < 20)
        est_depth.at<float>(y, x) = static_cast<float>(rng.Uniform(470, 530));
    }
  }
  const RenderedDistance gt = DistanceFromDepth(gt_depth, conv);
  const RenderedDistance est = DistanceFromDepth(est_depth, conv);
  const VsdErrors a = VsdFromDistances(DepthToDistance(depth, conv), gt, est, 80.0, kVsdDeltaMm,
                                       BopFractionThresholds());
  const VsdErrors b =
      VsdFromTestDepth(depth, conv, gt, est, 80.0, kVsdDeltaMm, BopFractionThresholds());
  EXPECT_EQ(a, b);
  EXPECT_GT(a[0], 0.0);
  EXPECT_LT(a[9], 1.0);
}

TEST(VsdTest, IdenticalRendersGiveZeroAndEmptyUnionGivesOne) {
  cv::Mat test(1, 6, CV_64F, cv::Scalar(400.0));
  const RenderedDistance r = Row(1, {400, 401, 402});
  const VsdErrors same = VsdFromDistances(test, r, r, 50.0, kVsdDeltaMm, BopFractionThresholds());
  for (const double v : same) EXPECT_EQ(v, 0.0);
  // Both renders hidden behind the test surface: no visible pixel, e = 1 for every tau.
  cv::Mat front(1, 6, CV_64F, cv::Scalar(300.0));
  const VsdErrors hidden =
      VsdFromDistances(front, r, r, 50.0, kVsdDeltaMm, BopFractionThresholds());
  for (const double v : hidden) EXPECT_EQ(v, 1.0);
  const VsdErrors empty = VsdFromDistances(test, RenderedDistance{}, RenderedDistance{}, 50.0,
                                           kVsdDeltaMm, BopFractionThresholds());
  for (const double v : empty) EXPECT_EQ(v, 1.0);
  // Estimate outside the GT render entirely (on background): e = 1 (no intersection).
  cv::Mat zeros(1, 10, CV_64F, cv::Scalar(0.0));
  const VsdErrors apart = VsdFromDistances(zeros, Row(0, {400, 400}), Row(5, {400, 400}), 50.0,
                                           kVsdDeltaMm, BopFractionThresholds());
  for (const double v : apart) EXPECT_EQ(v, 1.0);
}

TEST(VsdTest, DistanceUsesIntegerPixelCoordinates) {
  Mat3 k;
  k << 100, 0, 2, 0, 200, 1, 0, 0, 1;
  const DistanceConverter conv(k, 8, 6);
  // pre_x = (5 - 2) / 100 = 0.03, pre_y = (3 - 1) / 200 = 0.01: sqrt(30^2 + 10^2 + 1000^2).
  EXPECT_NEAR(conv(5, 3, 1000.0f), std::sqrt(900.0 + 100.0 + 1e6), 1e-9);
  EXPECT_EQ(conv(2, 1, 750.0f), 750.0);
  EXPECT_EQ(conv(4, 4, 0.0f), 0.0);
  cv::Mat depth(6, 8, CV_32F, cv::Scalar(0.0f));
  depth.at<float>(3, 5) = 1000.0f;
  depth.at<float>(4, 6) = 500.0f;
  const cv::Mat dist = DepthToDistance(depth, conv);
  EXPECT_EQ(dist.at<double>(3, 5), conv(5, 3, 1000.0f));
  EXPECT_EQ(dist.at<double>(0, 0), 0.0);
  const RenderedDistance cropped = DistanceFromDepth(depth, conv);
  EXPECT_EQ(cropped.box, cv::Rect(5, 3, 2, 2));
  EXPECT_EQ(cropped.dist.at<double>(1, 1), conv(6, 4, 500.0f));
  EXPECT_EQ(cropped.dist.at<double>(0, 1), 0.0);
}

TEST(VsdTest, RenderedPlaneHasItsDistance) {
  // A 100 mm square facing the camera at z = 500 mm: with f = 100 it covers +-10 px around
  // the centre (16, 16) of a 32 x 32 image.
  Mesh quad;
  quad.vertices = {{-50, -50, 0}, {50, -50, 0}, {50, 50, 0}, {-50, 50, 0}};
  quad.faces = {{0, 1, 2}, {0, 2, 3}};
  Mat3 k;
  k << 100, 0, 16, 0, 100, 16, 0, 0, 1;
  const DistanceConverter conv(k, 32, 32);
  const VsdModel model(quad);
  EXPECT_FALSE(model.closed_surface);
  const RenderedDistance r = RenderDistance(model, Pose(Mat3::Identity(), Vec3(0, 0, 500)),
                                            PinholeCamera::FromK(k, 32, 32), conv);
  EXPECT_EQ(r.box, cv::Rect(6, 6, 20, 20));
  EXPECT_NEAR(r.dist.at<double>(16 - 6, 16 - 6), 500.0, 1e-3);
  // Pixel (10, 20): pre = (-0.06, 0.04).
  EXPECT_NEAR(r.dist.at<double>(20 - 6, 10 - 6), std::sqrt(30.0 * 30 + 20.0 * 20 + 500.0 * 500),
              1e-3);
}

TEST(VsdTest, TestDepthIsFloat32PngTimesScale) {
  const double scale = 0.1;
  cv::Mat values(1, 3, CV_16U);
  const int png[3] = {12345, 0, 65535};
  for (int x = 0; x < 3; ++x) values.at<uint16_t>(0, x) = static_cast<uint16_t>(png[x]);
  const cv::Mat mm = BopDepthMm(values, scale);
  for (int x = 0; x < 3; ++x) {
    EXPECT_EQ(mm.at<float>(0, x), static_cast<float>(png[x]) * static_cast<float>(scale)) << x;
  }
}

// ---- numeric ----

TEST(NumericTest, NumpySumIsPairwise) {
  // np.sum([0.1] * 10) == 1.0 (8 accumulators), unlike the left-to-right sum.
  const std::vector<double> tenths(10, 0.1);
  double naive = 0;
  for (const double v : tenths) naive += v;
  EXPECT_NE(naive, 1.0);
  EXPECT_EQ(NumpySum(tenths), 1.0);
  EXPECT_EQ(NumpyMean(tenths), 0.1);
  EXPECT_TRUE(std::isnan(NumpyMean(std::vector<double>{})));
  std::vector<double> many(1000);
  for (size_t i = 0; i < many.size(); ++i) many[i] = static_cast<double>(i);
  EXPECT_EQ(NumpySum(many), 999.0 * 1000.0 / 2.0);
}

TEST(NumericTest, ThresholdsAreComputedAsArange) {
  const auto th = BopFractionThresholds();
  EXPECT_EQ(th[0], 0.05);
  EXPECT_EQ(th[2], 0.05 + 2 * 0.05);
  EXPECT_NE(th[2], 0.15);  // 0.15000000000000002, as np.arange gives
  EXPECT_EQ(th[9], 0.5);
  const auto px = BopMspdThresholdsPx();
  EXPECT_EQ(px[0], 5.0);
  EXPECT_EQ(px[9], 50.0);
}

TEST(NumericTest, BopMillimetresRecoversTheFileDecimal) {
  for (const double mm : {123.4, 0.1, 412.5, -37.21, 1234.5678, 0.0}) {
    EXPECT_EQ(BopMillimetres(mm / 1000.0), mm) << mm;
  }
}

TEST(NumericTest, PercentileInterpolatesLinearly) {
  const std::vector<double> v = {1, 2, 3, 4};
  EXPECT_EQ(PercentileOfSorted(v, 0), 1.0);
  EXPECT_EQ(PercentileOfSorted(v, 100), 4.0);
  EXPECT_DOUBLE_EQ(PercentileOfSorted(v, 50), 2.5);
  EXPECT_DOUBLE_EQ(PercentileOfSorted(v, 2.5), 1.075);
}

}  // namespace
}  // namespace grcpose
