#include "grcpose/track/temporal_filter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <set>

#include "grcpose/core/error.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using testing::RandomSim3;
using testing::RandomUnitVector;
using testing::RotationOfAngle;
using testing::TestSeed;

constexpr double kInf = std::numeric_limits<double>::infinity();

Sim3d Rigid(const Mat3& r, const Vec3& t) { return Sim3d{r, t, 1.0}; }

Sim3d Perturbed(const Sim3d& pose, Rng& rng, double rot_rad, double trans_m) {
  Sim3d p = pose;
  p.rotation = RotationOfAngle(rng, rot_rad) * pose.rotation;
  p.translation += RandomUnitVector(rng) * trans_m;
  return p;
}

// A synthetic sequence: the true track moves by known world-frame motions; a "flipped" track
// (the true pose turned 90 deg in the object frame) moves consistently with the same motion;
// a third candidate is random each frame. Candidates are shuffled per frame.
struct Sequence {
  std::vector<std::vector<Sim3d>> poses;  // [t][k]
  std::vector<int> true_index, wrong_index, random_index;
  std::vector<MotionEdge> edges;  // edges[t] links t-1 -> t (edges[0] unused)
  double diameter = 0.2;
};

Sequence MakeSequence(Rng& rng, int num_frames) {
  Sequence seq;
  const Sim3d flip = Rigid(So3Exp(Vec3(0, 0, M_PI / 2)), Vec3(0.02, 0, 0));
  Sim3d truth = Rigid(testing::RandomRotation(rng), Vec3(0.1, -0.05, 0.8));
  for (int t = 0; t < num_frames; ++t) {
    MotionEdge edge;
    if (t > 0) {
      const Sim3d motion = Rigid(RotationOfAngle(rng, 0.08), RandomUnitVector(rng) * 0.02);
      truth = motion * truth;
      // The measured edge is a little off (about 1 deg, 2 mm), as a real estimate would be.
      edge.rotation = RotationOfAngle(rng, 0.017) * motion.rotation;
      edge.translation = motion.translation + RandomUnitVector(rng) * 0.002;
      edge.quality = 0.8;
    }
    std::vector<Sim3d> frame = {
        Perturbed(truth, rng, 0.01, 0.001), Perturbed(truth * flip, rng, 0.01, 0.001),
        Rigid(testing::RandomRotation(rng), truth.translation + RandomUnitVector(rng) * 0.1)};
    std::vector<int> order = {0, 1, 2};
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<Sim3d> shuffled(3);
    for (int k = 0; k < 3; ++k) shuffled[k] = frame[order[k]];
    seq.poses.push_back(shuffled);
    const auto where = [&](int original) {
      return static_cast<int>(std::find(order.begin(), order.end(), original) - order.begin());
    };
    seq.true_index.push_back(where(0));
    seq.wrong_index.push_back(where(1));
    seq.random_index.push_back(where(2));
    seq.edges.push_back(edge);
  }
  return seq;
}

FrameSlice SliceOf(const Sequence& seq, int t, double e_true, double e_wrong, double e_random) {
  FrameSlice slice;
  slice.world_from_obj = seq.poses[t];
  slice.emission.assign(3, 0.0);
  slice.emission[seq.true_index[t]] = e_true;
  slice.emission[seq.wrong_index[t]] = e_wrong;
  slice.emission[seq.random_index[t]] = e_random;
  slice.edge_from_prev = seq.edges[t];
  slice.object_diameter_m = seq.diameter;
  return slice;
}

double SumProb(const std::vector<double>& log_q) {
  double s = 0;
  for (double v : log_q) s += std::exp(v);
  return s;
}

TEST(TemporalFilterOptions, DefaultsArePaperConstantsAndValidateCatchesBadValues) {
  const TemporalFilterOptions options;
  EXPECT_EQ(options.Validate(), "");
  EXPECT_DOUBLE_EQ(options.transport_gain, 1.0);
  EXPECT_DOUBLE_EQ(options.translation_weight, 0.02);
  EXPECT_DOUBLE_EQ(options.translation_cap, 9.0);
  EXPECT_DOUBLE_EQ(options.tau_floor, 0.05);
  EXPECT_DOUBLE_EQ(options.sigma_r_floor, 0.03);
  TemporalFilterOptions bad = options;
  bad.tau_floor = 0;
  EXPECT_NE(bad.Validate(), "");
  EXPECT_THROW(TemporalFilter{bad}, OptionsError);
  bad = options;
  bad.sigma_r_floor = -1;
  EXPECT_NE(bad.Validate(), "");
  bad = options;
  bad.transport_gain = std::nan("");
  EXPECT_NE(bad.Validate(), "");
  bad = options;
  bad.default_tau = 0;
  EXPECT_NE(bad.Validate(), "");
}

TEST(TransitionCost, MatchesEquationA4) {
  Rng rng(TestSeed());
  const Sim3d prev = RandomSim3(rng, 1.0, 1.0, 1.0);
  const Sim3d motion = Rigid(RotationOfAngle(rng, 0.3), Vec3(0.05, 0.01, -0.02));
  MotionEdge edge{motion.rotation, motion.translation, 1.0};
  const double d_o = 0.2;
  EXPECT_NEAR(TransitionCost(prev, motion * prev, edge, d_o), 0.0, 1e-12);
  // Rotation off by 0.1 rad (in the world frame): cost 0.01.
  Sim3d cur = motion * prev;
  Sim3d rotated = cur;
  rotated.rotation = motion.rotation * So3Exp(Vec3(0.1, 0, 0)) * prev.rotation;
  // Same dt = t_h - dR t_i as the edge, so only dR differs (by 0.1 rad).
  rotated.translation =
      motion.translation + rotated.rotation * prev.rotation.transpose() * prev.translation;
  EXPECT_NEAR(TransitionCost(prev, rotated, edge, d_o), 0.01, 1e-9);
  // Translation off by 2 d_o: 0.02 x 4; off by 10 d_o: capped at 0.02 x 9.
  Sim3d shifted = cur;
  shifted.translation += Vec3(0, 2 * d_o, 0);
  EXPECT_NEAR(TransitionCost(prev, shifted, edge, d_o), 0.08, 1e-9);
  shifted.translation = cur.translation + Vec3(0, 0, 10 * d_o);
  EXPECT_NEAR(TransitionCost(prev, shifted, edge, d_o), 0.18, 1e-9);
  // Scale of the Sim(3) poses does not enter the rotation cost.
  Sim3d scaled_prev = prev, scaled_cur = cur;
  scaled_prev.scale = 0.5;
  scaled_cur.scale = 2.0;
  EXPECT_NEAR(TransitionCost(scaled_prev, scaled_cur, edge, d_o), 0.0, 1e-12);
  // Non-finite poses get the maximal cost, never NaN.
  Sim3d broken = cur;
  broken.translation.x() = std::nan("");
  EXPECT_NEAR(TransitionCost(prev, broken, edge, d_o), M_PI * M_PI + 0.18, 1e-12);
}

// The paper's kernel (eq. A4): no leak state, no jump mixture.
TemporalFilterOptions PaperKernel() {
  TemporalFilterOptions options;
  options.leak_nats = std::numeric_limits<double>::infinity();
  options.jump_probability = 0.0;
  options.unknown_motion_sigma_r = 0.0;
  return options;
}

// The default kernel with eq. A4's gate: an invalid edge cuts the chain.
TemporalFilterOptions ClosedGate() {
  TemporalFilterOptions options;
  options.unknown_motion_sigma_r = 0.0;
  return options;
}

TEST(TransitionLogKernel, RowsAreNormalisedAndPreferConsistentMotion) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 3);
  const Eigen::MatrixXd log_p = TransitionLogKernel(seq.poses[0], seq.poses[1], seq.edges[1], 0.1,
                                                    seq.diameter, PaperKernel());
  ASSERT_EQ(log_p.rows(), 3);
  ASSERT_EQ(log_p.cols(), 3);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(log_p.row(i).array().exp().sum(), 1.0, 1e-12);
  EXPECT_GT(std::exp(log_p(seq.true_index[0], seq.true_index[1])), 0.99);
  EXPECT_GT(std::exp(log_p(seq.wrong_index[0], seq.wrong_index[1])), 0.99);
}

TEST(TemporalFilter, CausalPosteriorStaysOnTrueTrackWhileFramewiseArgmaxFlips) {
  Rng rng(TestSeed());
  const int num_frames = 16;
  const Sequence seq = MakeSequence(rng, num_frames);
  const std::set<int> bad_frames = {4, 9, 13};
  TemporalFilter filter;
  TemporalFilter no_transport(ClosedGate());
  int framewise_flips = 0, closed_flips = 0;
  for (int t = 0; t < num_frames; ++t) {
    const bool bad = bad_frames.count(t) > 0;
    FrameSlice slice = bad ? SliceOf(seq, t, -0.3, 0.5, -1.0) : SliceOf(seq, t, 0.5, 0.0, -1.0);
    const std::vector<double> log_q = filter.Step(slice);
    ASSERT_EQ(log_q.size(), 3u);
    EXPECT_NEAR(SumProb(log_q), 1.0, 1e-12);
    EXPECT_EQ(MapIndex(log_q), seq.true_index[t]) << "frame " << t;
    if (MapIndex(slice.emission) != seq.true_index[t]) ++framewise_flips;
    // Control: the same frames with the transport gate closed follow the framewise argmax.
    slice.edge_from_prev.quality = 0.05;
    if (MapIndex(no_transport.Step(slice)) != seq.true_index[t]) ++closed_flips;
  }
  EXPECT_EQ(framewise_flips, 3);
  EXPECT_EQ(closed_flips, 3);
}

TEST(TemporalFilter, SmoothingFixesAnEarlyMistake) {
  Rng rng(TestSeed());
  const int num_frames = 15;
  const Sequence seq = MakeSequence(rng, num_frames);
  CandidateBank bank;
  TemporalFilter filter;
  std::vector<std::vector<double>> causal;
  for (int t = 0; t < num_frames; ++t) {
    FrameSlice slice = t < 3 ? SliceOf(seq, t, 0.0, 0.6, -1.0) : SliceOf(seq, t, 0.6, 0.0, -1.0);
    causal.push_back(filter.Step(slice));
    bank.Add(slice);
  }
  ASSERT_EQ(bank.size(), static_cast<size_t>(num_frames));
  // The causal filter is wrong at the start ...
  EXPECT_EQ(MapIndex(causal[0]), seq.wrong_index[0]);
  EXPECT_EQ(MapIndex(causal[2]), seq.wrong_index[2]);
  // ... forward-backward and Viterbi use the future and are right everywhere.
  const std::vector<std::vector<double>> smoothed = ForwardBackward(bank);
  const std::vector<int> path = Viterbi(bank);
  ASSERT_EQ(smoothed.size(), static_cast<size_t>(num_frames));
  ASSERT_EQ(path.size(), static_cast<size_t>(num_frames));
  for (int t = 0; t < num_frames; ++t) {
    EXPECT_NEAR(SumProb(smoothed[t]), 1.0, 1e-12);
    EXPECT_EQ(MapIndex(smoothed[t]), seq.true_index[t]) << "frame " << t;
    EXPECT_EQ(path[t], seq.true_index[t]) << "frame " << t;
  }
  // At the last frame the smoothed marginal is the causal posterior (gain 1).
  for (int h = 0; h < 3; ++h) EXPECT_NEAR(smoothed.back()[h], causal.back()[h], 1e-9);
}

TEST(TemporalFilter, InvalidEdgeClosesTransportWithThePapersGate) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 3);
  TemporalFilter filter(ClosedGate());
  filter.Step(SliceOf(seq, 0, 2.0, 0.0, 0.0));
  FrameSlice slice = SliceOf(seq, 1, 0.1, 0.4, -0.2);
  slice.edge_from_prev.quality = 0.099;
  slice.tau = 0.5;
  slice.observability = 0.8;
  const std::vector<double> log_q = filter.Step(slice);
  EXPECT_FALSE(filter.LastTransportOpen());
  std::vector<double> expected(3);
  for (int h = 0; h < 3; ++h) expected[h] = 0.8 * slice.emission[h] / 0.5;
  expected = LogSoftmax(expected);
  for (int h = 0; h < 3; ++h) EXPECT_NEAR(log_q[h], expected[h], 1e-12);
  // A valid edge at the same frame differs (the previous posterior matters).
  TemporalFilter open_filter(ClosedGate());
  open_filter.Step(SliceOf(seq, 0, 2.0, 0.0, 0.0));
  slice.edge_from_prev.quality = 0.1;
  const std::vector<double> open = open_filter.Step(slice);
  EXPECT_TRUE(open_filter.LastTransportOpen());
  EXPECT_GT(std::abs(open[seq.true_index[1]] - log_q[seq.true_index[1]]), 0.5);
}

// Default kernel: a frame whose motion could not be estimated keeps the previous mode (the
// flipped pose, 90 deg away, gets only the jump mass), where eq. A4's closed gate hands the frame
// to its emission, which favours the flip.
TEST(TemporalFilter, UnknownMotionKeepsTheModeAcrossAnInvalidEdge) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 3);
  TemporalFilter open_filter, closed_filter(ClosedGate());
  open_filter.Step(SliceOf(seq, 0, 2.0, 0.0, 0.0));
  closed_filter.Step(SliceOf(seq, 0, 2.0, 0.0, 0.0));
  FrameSlice slice = SliceOf(seq, 1, 0.0, 1.5, -0.5);
  slice.edge_from_prev.quality = 0.05;                          // invalid
  slice.edge_from_prev.rotation = So3Exp(Vec3(0.4, 0.0, 0.0));  // ignored: motion unknown
  const std::vector<double> open = open_filter.Step(slice);
  const std::vector<double> closed = closed_filter.Step(slice);
  EXPECT_TRUE(open_filter.LastTransportOpen());
  EXPECT_FALSE(closed_filter.LastTransportOpen());
  EXPECT_EQ(MapIndex(open), seq.true_index[1]);
  EXPECT_EQ(MapIndex(closed), seq.wrong_index[1]);
  // The kernel assumes no motion with the widened noise, whatever the invalid edge says.
  const TemporalFilterOptions options;
  EXPECT_TRUE(TransportOpen(slice.edge_from_prev, options));
  EXPECT_FALSE(TransportOpen(slice.edge_from_prev, ClosedGate()));
  EXPECT_DOUBLE_EQ(KernelSigmaR(slice.edge_from_prev, 0.1, options), 0.35);
  EXPECT_DOUBLE_EQ(KernelSigmaR(seq.edges[1], 0.1, options), 0.1);
  EXPECT_TRUE(KernelEdge(slice.edge_from_prev, options).rotation.isIdentity());
  EXPECT_FALSE(KernelEdge(slice.edge_from_prev, ClosedGate()).rotation.isIdentity());
  MotionEdge no_motion;
  no_motion.quality = 1.0;
  const Eigen::MatrixXd expected =
      TransitionLogKernel(seq.poses[0], seq.poses[1], no_motion, 0.35, seq.diameter, options);
  EXPECT_LT((open_filter.LastLogKernel() - expected).norm(), 1e-12);
  TemporalFilterOptions bad;
  bad.unknown_motion_sigma_r = -0.1;
  EXPECT_FALSE(bad.Validate().empty());
}

TEST(TemporalFilter, FirstFrameUsesOnlyEmissionAndFloorsAreEnforced) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 2);
  auto run = [&](double tau, double sigma_r) {
    TemporalFilter filter;
    FrameSlice first = SliceOf(seq, 0, 0.3, 0.1, -0.4);
    first.tau = tau;
    const std::vector<double> q0 = filter.Step(first);
    FrameSlice second = SliceOf(seq, 1, 0.0, 0.2, 0.1);
    second.tau = tau;
    second.sigma_r = sigma_r;
    std::vector<double> q1 = filter.Step(second);
    q1.insert(q1.end(), q0.begin(), q0.end());
    return q1;
  };
  const std::vector<double> floored = run(0.05, 0.03);
  const std::vector<double> below = run(0.01, 0.001);
  const std::vector<double> negative = run(-3.0, -1.0);
  const std::vector<double> looser = run(0.1, 0.3);
  for (size_t k = 0; k < floored.size(); ++k) {
    EXPECT_DOUBLE_EQ(below[k], floored[k]);
    EXPECT_DOUBLE_EQ(negative[k], floored[k]);
  }
  double diff = 0;
  for (size_t k = 0; k < floored.size(); ++k) diff += std::abs(looser[k] - floored[k]);
  EXPECT_GT(diff, 1e-3);
  // First frame: exactly softmax(o e / tau) with tau floored to 0.05.
  const std::vector<double> expected = LogSoftmax({0.3 / 0.05, 0.1 / 0.05, -0.4 / 0.05});
  const Sequence& s = seq;
  EXPECT_NEAR(floored[3 + s.true_index[0]], expected[0], 1e-12);
  EXPECT_NEAR(floored[3 + s.wrong_index[0]], expected[1], 1e-12);
  EXPECT_NEAR(floored[3 + s.random_index[0]], expected[2], 1e-12);
  // Default tau (NaN in the slice) is the options' default.
  TemporalFilterOptions options;
  options.default_tau = 2.0;
  TemporalFilter filter(options);
  FrameSlice first = SliceOf(seq, 0, 1.0, 0.0, 0.0);
  const std::vector<double> q = filter.Step(first);
  EXPECT_NEAR(q[seq.true_index[0]] - q[seq.wrong_index[0]], 0.5, 1e-12);
}

TEST(TransitionLogKernel, LeakAndJumpBoundWhatAnInconsistentSuccessorReceives) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 3);
  TemporalFilterOptions options;  // defaults: leak 4 nats, jump 0.01
  const Eigen::MatrixXd log_p =
      TransitionLogKernel(seq.poses[0], seq.poses[1], seq.edges[1], 0.1, seq.diameter, options);
  const double jump_floor = options.jump_probability / 3;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(log_p.row(i).array().exp().sum(), 1.0 + 1e-12);
    for (int h = 0; h < 3; ++h) EXPECT_GE(std::exp(log_p(i, h)), jump_floor * (1 - 1e-9));
  }
  // The consistent successor still gets almost all of what stays.
  EXPECT_GT(std::exp(log_p(seq.true_index[0], seq.true_index[1])), 0.95);
  // A lone successor 30 degrees off the transported pose: with the paper's kernel it takes all
  // the mass; with the leak it takes e^-4 / (e^-4 + e^-(0.52/0.1)^2)... i.e. almost nothing but
  // the jump floor.
  const std::vector<Sim3d> prev = {seq.poses[0][seq.true_index[0]]};
  Sim3d far = seq.edges[1].Valid()
                  ? Sim3d{seq.edges[1].rotation, seq.edges[1].translation, 1.0} * prev[0]
                  : prev[0];
  far.rotation = So3Exp(Vec3(0, 0, 30 * M_PI / 180)) * far.rotation;
  EXPECT_NEAR(std::exp(TransitionLogKernel(prev, {far}, seq.edges[1], 0.1, seq.diameter,
                                           PaperKernel())(0, 0)),
              1.0, 1e-12);
  EXPECT_LT(
      std::exp(TransitionLogKernel(prev, {far}, seq.edges[1], 0.1, seq.diameter, options)(0, 0)),
      0.05);
}

// An edge lifted from the previous estimate (RGB only) mixes in lifted_edge_jump_factor times
// the jump probability; with jump_probability = 0 the paper's kernel is unchanged.
TEST(TransitionLogKernel, EdgesLiftedFromTheEstimateJumpMoreReadily) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 3);
  MotionEdge lifted = seq.edges[1];
  lifted.lifted_from_estimate = true;
  TemporalFilterOptions options;
  TemporalFilterOptions scaled = options;
  scaled.jump_probability = options.lifted_edge_jump_factor * options.jump_probability;
  const Eigen::MatrixXd log_lifted =
      TransitionLogKernel(seq.poses[0], seq.poses[1], lifted, 0.1, seq.diameter, options);
  const Eigen::MatrixXd log_expected =
      TransitionLogKernel(seq.poses[0], seq.poses[1], seq.edges[1], 0.1, seq.diameter, scaled);
  EXPECT_LT((log_lifted - log_expected).cwiseAbs().maxCoeff(), 1e-12);
  for (int h = 0; h < 3; ++h) EXPECT_GE(std::exp(log_lifted(0, h)), 0.05 / 3 * (1 - 1e-9));
  const TemporalFilterOptions paper = PaperKernel();
  EXPECT_LT(
      (TransitionLogKernel(seq.poses[0], seq.poses[1], lifted, 0.1, seq.diameter, paper) -
       TransitionLogKernel(seq.poses[0], seq.poses[1], seq.edges[1], 0.1, seq.diameter, paper))
          .cwiseAbs()
          .maxCoeff(),
      0.0 + 1e-15);
  TemporalFilterOptions bad;
  bad.lifted_edge_jump_factor = 0.5;
  EXPECT_FALSE(bad.Validate().empty());
}

TEST(TemporalFilter, InvisibleFramesAreCarriedByTransport) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 4);
  TemporalFilter filter(PaperKernel());
  const std::vector<double> q0 = filter.Step(SliceOf(seq, 0, 1.0, 0.0, -1.0));
  FrameSlice invisible = SliceOf(seq, 1, -5.0, 5.0, 5.0);  // emissions must be ignored
  invisible.observability = 0.0;
  const std::vector<double> q1 = filter.Step(invisible);
  const Eigen::MatrixXd log_p =
      TransitionLogKernel(seq.poses[0], seq.poses[1], seq.edges[1], FrameSlice::kUseDefault,
                          seq.diameter, PaperKernel());
  for (int h = 0; h < 3; ++h) {
    std::vector<double> terms(3);
    for (int i = 0; i < 3; ++i) terms[i] = q0[i] + log_p(i, h);
    EXPECT_NEAR(q1[h], LogSumExp(terms), 1e-9);  // r_t is already normalised
  }
  EXPECT_EQ(MapIndex(q1), seq.true_index[1]);
  // Invisible and no motion: nothing is known, the posterior is uniform.
  FrameSlice lost = SliceOf(seq, 2, 3.0, 0.0, 0.0);
  lost.observability = 0.0;
  lost.edge_from_prev.quality = 0.0;
  for (double v : filter.Step(lost)) EXPECT_NEAR(v, -std::log(3.0), 1e-12);
}

TEST(TemporalFilter, NeverNanWithExtremeEmissionsSingleCandidateAndEmptyFrames) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 6);
  TemporalFilter filter;
  FrameSlice extreme;
  extreme.world_from_obj = {seq.poses[0][0], seq.poses[0][1], seq.poses[0][2], seq.poses[0][0],
                            seq.poses[0][1]};
  extreme.emission = {-kInf, kInf, std::nan(""), 1e300, -1e300};
  extreme.object_diameter_m = seq.diameter;
  const std::vector<double> q = filter.Step(extreme);
  ASSERT_EQ(q.size(), 5u);
  for (double v : q) EXPECT_FALSE(std::isnan(v));
  EXPECT_NEAR(SumProb(q), 1.0, 1e-12);
  EXPECT_NEAR(std::exp(q[1]) + std::exp(q[3]), 1.0, 1e-12);  // the two largest share the mass
  // All -inf: emission carries nothing, transport decides.
  FrameSlice hopeless = SliceOf(seq, 1, -kInf, -kInf, -kInf);
  hopeless.world_from_obj = seq.poses[1];
  const std::vector<double> q_hopeless = filter.Step(hopeless);
  for (double v : q_hopeless) EXPECT_TRUE(std::isfinite(v));
  EXPECT_NEAR(SumProb(q_hopeless), 1.0, 1e-12);
  // K = 1.
  FrameSlice single;
  single.world_from_obj = {seq.poses[2][0]};
  single.emission = {std::nan("")};
  single.edge_from_prev = seq.edges[2];
  single.object_diameter_m = seq.diameter;
  const std::vector<double> q_single = filter.Step(single);
  ASSERT_EQ(q_single.size(), 1u);
  EXPECT_DOUBLE_EQ(q_single[0], 0.0);
  EXPECT_DOUBLE_EQ(EffectiveSupport(q_single), 1.0);
  // Empty frame: empty result, and the next frame restarts from its emission.
  FrameSlice empty;
  empty.object_diameter_m = seq.diameter;
  EXPECT_TRUE(filter.Step(empty).empty());
  EXPECT_FALSE(filter.HasPrevious());
  FrameSlice restart = SliceOf(seq, 4, 0.2, 0.0, 0.1);
  const std::vector<double> q_restart = filter.Step(restart);
  EXPECT_EQ(filter.LastTransportWeights().size(), 0);
  std::vector<double> expected(3);
  for (int h = 0; h < 3; ++h) expected[h] = restart.emission[h] / 1.0;
  expected = LogSoftmax(expected);
  for (int h = 0; h < 3; ++h) EXPECT_NEAR(q_restart[h], expected[h], 1e-12);
  // Size mismatch is an input error.
  FrameSlice mismatched = restart;
  mismatched.emission.pop_back();
  EXPECT_THROW(filter.Step(mismatched), InputError);
  FrameSlice no_diameter = restart;
  no_diameter.object_diameter_m = 0;
  EXPECT_THROW(filter.Step(no_diameter), InputError);
  // Guarded helpers.
  EXPECT_EQ(LogSumExp(std::vector<double>{-kInf, -kInf}), -kInf);
  EXPECT_EQ(LogSumExp(std::vector<double>{}), -kInf);
  for (double v : LogSoftmax({-kInf, -kInf})) EXPECT_NEAR(v, std::log(0.5), 1e-15);
}

TEST(ForwardBackwardAndViterbi, HandleEmptyFramesByCuttingTheChain) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 5);
  CandidateBank bank;
  for (int t = 0; t < 5; ++t) {
    if (t == 2) {
      FrameSlice empty;
      empty.object_diameter_m = seq.diameter;
      bank.Add(empty);
    } else {
      bank.Add(SliceOf(seq, t, 0.5, 0.0, -0.5));
    }
  }
  const auto marginals = ForwardBackward(bank);
  const auto path = Viterbi(bank);
  ASSERT_EQ(marginals.size(), 5u);
  EXPECT_TRUE(marginals[2].empty());
  EXPECT_EQ(path[2], -1);
  for (int t : {0, 1, 3, 4}) {
    EXPECT_NEAR(SumProb(marginals[t]), 1.0, 1e-12);
    EXPECT_EQ(path[t], seq.true_index[t]);
  }
  EXPECT_TRUE(ForwardBackward(CandidateBank{}).empty());
  EXPECT_TRUE(Viterbi(CandidateBank{}).empty());
}

TEST(EffectiveSupport, IsBetweenOneAndK) {
  Rng rng(TestSeed());
  EXPECT_NEAR(EffectiveSupport(std::vector<double>(7, -std::log(7.0))), 7.0, 1e-9);
  EXPECT_NEAR(EffectiveSupport({0.0, -kInf, -kInf}), 1.0, 1e-12);
  EXPECT_EQ(EffectiveSupport({}), 0.0);
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<double> logits(1 + rng.UniformInt(10));
    for (double& v : logits) v = rng.Normal(0, 3);
    const double h_eff = EffectiveSupport(LogSoftmax(logits));
    EXPECT_GE(h_eff, 1.0);
    EXPECT_LE(h_eff, static_cast<double>(logits.size()) + 1e-12);
  }
  // Two equal modes: exactly 2.
  EXPECT_NEAR(EffectiveSupport({std::log(0.5), std::log(0.5), -kInf}), 2.0, 1e-12);
  EXPECT_EQ(MapIndex({1.0, 3.0, 3.0}), 1);  // ties to the lower index
  EXPECT_EQ(MapIndex({}), -1);
}

// Tiny bank: Viterbi and forward-backward against enumeration of all paths.
TEST(ForwardBackwardAndViterbi, MatchBruteForceOnTinyBank) {
  Rng rng(TestSeed());
  const std::vector<int> sizes = {2, 3, 2, 3};
  const Sim3d base = RandomSim3(rng, 0.5, 1.0, 1.0);
  CandidateBank bank;
  for (int trial = 0; trial < 4; ++trial) {
    // Trial 1 cuts the chain at an invalid edge (eq. A4's gate); trial 3 carries it across.
    const TemporalFilterOptions options = trial == 1 ? ClosedGate() : TemporalFilterOptions{};
    bank.Clear();
    for (size_t t = 0; t < sizes.size(); ++t) {
      FrameSlice slice;
      for (int k = 0; k < sizes[t]; ++k) {
        slice.world_from_obj.push_back(Perturbed(base, rng, 0.3, 0.05));
        slice.emission.push_back(rng.Normal());
      }
      slice.edge_from_prev.rotation = RotationOfAngle(rng, 0.1);
      slice.edge_from_prev.translation = RandomUnitVector(rng) * 0.02;
      slice.edge_from_prev.quality = (trial % 2 == 1 && t == 2) ? 0.0 : 0.9;
      slice.sigma_r = 0.3;
      slice.tau = rng.Uniform(0.3, 1.5);
      slice.observability = rng.Uniform(0.5, 1.0);
      slice.object_diameter_m = 0.15;
      bank.Add(slice);
    }
    // Path score: sum_t o e / tau + sum_{linked t} log P_t(h_{t-1} -> h_t).
    std::vector<Eigen::MatrixXd> kernels(sizes.size());
    for (size_t t = 1; t < sizes.size(); ++t) {
      kernels[t] = TransitionLogKernel(bank[t - 1].world_from_obj, bank[t].world_from_obj,
                                       bank[t].edge_from_prev, bank[t].sigma_r,
                                       bank[t].object_diameter_m, options);
    }
    double best = -kInf;
    std::vector<int> best_path;
    std::vector<std::vector<double>> marginal(sizes.size());
    for (size_t t = 0; t < sizes.size(); ++t) marginal[t].assign(sizes[t], 0.0);
    double total = 0;
    std::vector<int> p(4);
    for (p[0] = 0; p[0] < sizes[0]; ++p[0])
      for (p[1] = 0; p[1] < sizes[1]; ++p[1])
        for (p[2] = 0; p[2] < sizes[2]; ++p[2])
          for (p[3] = 0; p[3] < sizes[3]; ++p[3]) {
            double score = 0;
            for (size_t t = 0; t < sizes.size(); ++t) {
              const FrameSlice& s = bank[t];
              score += s.observability * s.emission[p[t]] / s.tau;
              if (t > 0 && TransportOpen(s.edge_from_prev, options))
                score += kernels[t](p[t - 1], p[t]);
            }
            if (score > best) {
              best = score;
              best_path = p;
            }
            total += std::exp(score);
            for (size_t t = 0; t < sizes.size(); ++t) marginal[t][p[t]] += std::exp(score);
          }
    EXPECT_EQ(Viterbi(bank, options), best_path) << "trial " << trial;
    const auto smoothed = ForwardBackward(bank, options);
    for (size_t t = 0; t < sizes.size(); ++t) {
      for (int h = 0; h < sizes[t]; ++h) {
        EXPECT_NEAR(std::exp(smoothed[t][h]), marginal[t][h] / total, 1e-9)
            << "trial " << trial << " frame " << t;
      }
    }
  }
}

TEST(TransportWeights, RowsAreBackwardResponsibilitiesOrThePosterior) {
  Rng rng(TestSeed());
  const Sequence seq = MakeSequence(rng, 3);
  TemporalFilter filter;
  const std::vector<double> q0 = filter.Step(SliceOf(seq, 0, 0.4, 0.1, 0.0));
  const Eigen::MatrixXd predicted =
      filter.TransportWeightsTo(seq.poses[1], seq.edges[1], FrameSlice::kUseDefault, seq.diameter);
  filter.Step(SliceOf(seq, 1, 0.4, 0.1, 0.0));
  const Eigen::MatrixXd& w = filter.LastTransportWeights();
  ASSERT_EQ(w.rows(), 3);
  ASSERT_EQ(w.cols(), 3);
  EXPECT_LT((w - predicted).norm(), 1e-12);
  for (int h = 0; h < 3; ++h) EXPECT_NEAR(w.row(h).sum(), 1.0, 1e-12);
  // Each track inherits from its own predecessor.
  EXPECT_GT(w(seq.true_index[1], seq.true_index[0]), 0.99);
  EXPECT_GT(w(seq.wrong_index[1], seq.wrong_index[0]), 0.99);
  // Invalid edge: every row is q_{t-1}.
  const Eigen::MatrixXd closed = TransportWeights(q0, filter.LastLogKernel(), false);
  for (int h = 0; h < 3; ++h) {
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(closed(h, i), std::exp(q0[i]), 1e-12);
  }
  filter.Reset();
  EXPECT_EQ(filter.TransportWeightsTo(seq.poses[2], seq.edges[2], 0.1, seq.diameter).size(), 0);
}

}  // namespace
}  // namespace grcpose
