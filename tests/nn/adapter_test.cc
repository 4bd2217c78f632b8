#include "grcpose/nn/adapter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numbers>

#include "grcpose/core/error.h"
#include "grcpose/geometry/chart.h"
#include "grcpose/geometry/so3.h"
#include "grcpose/nn/bank_io.h"
#include "grcpose/nn/posterior_adapter.h"
#include "nn/nn_testing.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using testing::Pointers;
using testing::RotationOfAngle;
using testing::SyntheticBank;
using testing::TestSeed;

AdaptOptions TinyOptions(int steps) {
  AdaptOptions o;
  o.training.steps = steps;
  o.training.window_frames = 0;
  o.training.patience = 0;
  o.training.threads = 1;
  return o;
}

// AdaptSequence with an untrained adapter (0 steps), `set` changing one option; one frame out
// per bank frame.
AdaptationResult AdaptUntrained(const CandidateBank& bank,
                                const std::vector<std::vector<double>>& parent,
                                const std::function<void(AdaptOptions&)>& set) {
  AdaptOptions options = TinyOptions(0);
  set(options);
  AdaptationResult r = AdaptSequence({&bank, parent}, options);
  EXPECT_EQ(r.frames.size(), bank.size());
  return r;
}

// A synthetic bank laid out for training `steps` steps at `learning_rate`.
struct SyntheticProblem {
  SyntheticProblem(int steps, double learning_rate) : bank(SyntheticBank(TestSeed())) {
    options = TinyOptions(steps);
    options.training.learning_rate = learning_rate;
    problem = MakeAdapterProblem(Pointers(bank), ForwardBackward(bank), options);
  }
  CandidateBank bank;
  AdaptOptions options;
  AdapterProblem problem;
};

TEST(PosteriorAdapter, HasAboutThePapersParameterCount) {
  PosteriorAdapter adapter(AdapterTraining{});
  // Paper: 1.27M. Attention and feed-forward blocks dominate (6 x 198k).
  EXPECT_GT(adapter.NumParameters(), 1'200'000);
  EXPECT_LT(adapter.NumParameters(), 1'350'000);
}

TEST(PosteriorAdapter, ZeroInitialisedHeadsReproduceTheParentRecursion) {
  const CandidateBank bank = SyntheticBank(TestSeed());
  const AdaptOptions options = TinyOptions(0);
  PosteriorAdapter adapter(options.training);
  const AdapterOutputs out = adapter.Infer(MakeAdapterProblem(Pointers(bank), {}, options));
  TemporalFilter filter(options.filter);
  for (size_t t = 0; t < bank.size(); ++t) {
    const std::vector<double> parent = filter.Step(bank[t]);
    ASSERT_EQ(out.log_q[t].size(), parent.size()) << "frame " << t;
    for (size_t h = 0; h < parent.size(); ++h) {
      EXPECT_NEAR(out.log_q[t][h], parent[h], 1e-9) << "frame " << t << " row " << h;
      EXPECT_EQ(out.emission_delta[t][h], 0.0);
      EXPECT_EQ(out.pose_update[t][h].norm(), 0.0);
    }
  }
}

TEST(PosteriorAdapter, UntrainedDecodingEqualsTheParentExactly) {
  const CandidateBank bank = SyntheticBank(TestSeed());
  const std::vector<std::vector<double>> parent = ForwardBackward(bank);
  const std::vector<int> parent_path = Viterbi(bank);
  for (const AdaptDecode decode : {AdaptDecode::kForwardBackward, AdaptDecode::kViterbi}) {
    const AdaptationResult r =
        AdaptUntrained(bank, parent, [&](AdaptOptions& o) { o.decode = decode; });
    for (size_t t = 0; t < r.frames.size(); ++t) {
      EXPECT_EQ(r.frames[t].log_q, parent[t]) << "frame " << t;  // bit for bit
      if (bank[t].size() == 0) continue;
      const int expected = decode == AdaptDecode::kViterbi ? parent_path[t] : MapIndex(parent[t]);
      EXPECT_EQ(r.frames[t].map_index, expected) << "frame " << t;
      EXPECT_EQ(r.frames[t].world_from_obj_update.rotation,
                r.frames[t].world_from_obj_map.rotation);
    }
  }
}

// The release starts from the adapted MAP row (Algorithm 1 line 16) or, on request, from the
// geometric parent's. A parent posterior whose MAP is another row than the decoded one tells
// the two apart: untrained, the adapted decoding is the bank's own forward-backward.
TEST(PosteriorAdapter, ReleaseStartsFromTheAdaptedMapOrTheGeometricParent) {
  const CandidateBank bank = SyntheticBank(TestSeed());
  const std::vector<std::vector<double>> decoded = ForwardBackward(bank);
  std::vector<std::vector<double>> parent = decoded;
  for (std::vector<double>& q : parent) {
    if (q.size() >= 2) std::rotate(q.begin(), q.begin() + 1, q.end());  // MAP moves one row
  }
  int frames_apart = 0;
  for (const AdaptRelease release : {AdaptRelease::kAdaptedMap, AdaptRelease::kGeometricParent}) {
    const AdaptationResult r =
        AdaptUntrained(bank, parent, [&](AdaptOptions& o) { o.release = release; });
    for (size_t t = 0; t < r.frames.size(); ++t) {
      const AdaptedFrame& f = r.frames[t];
      if (bank[t].size() < 2) continue;
      EXPECT_EQ(f.map_index, MapIndex(decoded[t])) << "frame " << t;
      EXPECT_EQ(f.parent_index, MapIndex(parent[t])) << "frame " << t;
      const int expected = release == AdaptRelease::kAdaptedMap ? f.map_index : f.parent_index;
      EXPECT_EQ(f.release_index, expected) << "frame " << t;
      EXPECT_EQ(f.world_from_obj_release.rotation, bank[t].world_from_obj[expected].rotation);
      frames_apart += f.map_index != f.parent_index ? 1 : 0;
      if (!f.parent_supported) {
        const Sim3d released = FuseAdaptedPose(f, Sim3d::Identity(), TinyOptions(0));
        EXPECT_EQ(released.translation, bank[t].world_from_obj[expected].translation);
      }
    }
  }
  EXPECT_GT(frames_apart, 0);
}

TEST(PosteriorAdapter, LossDecreasesOnASyntheticBank) {
  const SyntheticProblem synthetic(40, 1e-3);
  const AdapterProblem& problem = synthetic.problem;
  PosteriorAdapter adapter(synthetic.options.training);
  const double before = adapter.Loss(problem);
  const TrainReport report = adapter.Train(problem);
  ASSERT_EQ(report.loss_curve.size(), 40u);
  const double after = adapter.Loss(problem);
  EXPECT_TRUE(std::isfinite(before));
  EXPECT_LT(after, before);
  EXPECT_LE(after, report.loss_curve.front());
}

TEST(PosteriorAdapter, PoseUpdateNeverExceedsItsClip) {
  const SyntheticProblem synthetic(25, 3e-2);  // large steps drive the head far beyond the clip
  PosteriorAdapter adapter(synthetic.options.training);
  adapter.Train(synthetic.problem);
  const AdapterOutputs out = adapter.Infer(synthetic.problem);
  double largest = 0;
  for (const auto& frame : out.pose_update) {
    for (const Vec6& d : frame) {
      EXPECT_LE(d.head<3>().norm(), kMaxUpdateAngleRad * (1 + 1e-12));
      EXPECT_LE(d.tail<3>().norm(), kMaxUpdateTranslationM * (1 + 1e-12));
      largest = std::max(largest, d.head<3>().norm());
    }
  }
  EXPECT_GT(largest, 0.0);  // the head did move
}

// Inference through oneDNN is the same network as torch's modules: equal to float rounding, on a
// trained adapter (non-zero heads) and a bank with frames of different sizes (padded keys).
TEST(PosteriorAdapter, OneDnnInferenceEqualsTheModules) {
  const SyntheticProblem synthetic(15, 3e-3);
  const AdapterProblem& problem = synthetic.problem;
  PosteriorAdapter adapter(synthetic.options.training);
  adapter.Train(problem);
  const std::filesystem::path weights = testing::TempDir() / "onednn.pt";
  adapter.Save(weights);
  AdapterTraining modules = synthetic.options.training;
  modules.onednn_inference = false;
  PosteriorAdapter reference(modules);
  reference.Load(weights);
  const AdapterOutputs fast = adapter.Infer(problem), slow = reference.Infer(problem);
  ASSERT_EQ(fast.log_q.size(), slow.log_q.size());
  double largest_delta = 0;
  for (size_t t = 0; t < fast.log_q.size(); ++t) {
    EXPECT_NEAR(fast.tau[t], slow.tau[t], 1e-5 * slow.tau[t]) << "frame " << t;
    EXPECT_NEAR(fast.sigma_r[t], slow.sigma_r[t], 1e-5 * slow.sigma_r[t]) << "frame " << t;
    for (size_t h = 0; h < fast.log_q[t].size(); ++h) {
      EXPECT_NEAR(fast.log_q[t][h], slow.log_q[t][h], 1e-4) << "frame " << t << " row " << h;
      EXPECT_NEAR(fast.emission_delta[t][h], slow.emission_delta[t][h], 1e-4);
      EXPECT_LT((fast.pose_update[t][h] - slow.pose_update[t][h]).norm(), 1e-6);
      largest_delta = std::max(largest_delta, std::abs(slow.emission_delta[t][h]));
    }
  }
  EXPECT_GT(largest_delta, 1e-3);  // the heads were trained: the comparison is not of zeros
}

TEST(PosteriorAdapter, TrainingIsBitIdenticalForASeed) {
  const CandidateBank bank = SyntheticBank(TestSeed());
  AdaptOptions options = TinyOptions(6);
  options.training.window_frames = 6;  // windows and the plateau check are seeded too
  options.training.patience = 3;
  const AdapterProblem problem = MakeAdapterProblem(Pointers(bank), ForwardBackward(bank), options);
  PosteriorAdapter a(options.training), b(options.training);
  const TrainReport ra = a.Train(problem), rb = b.Train(problem);
  EXPECT_EQ(ra.loss_curve, rb.loss_curve);
  const AdapterOutputs oa = a.Infer(problem), ob = b.Infer(problem);
  EXPECT_EQ(oa.log_q, ob.log_q);
  EXPECT_EQ(oa.emission_delta, ob.emission_delta);
  EXPECT_EQ(oa.tau, ob.tau);
}

TEST(PosteriorAdapter, PrefixCausalNeverReadsAFrameAfterTheOneItOutputs) {
  const CandidateBank bank = SyntheticBank(TestSeed());
  AdaptOptions options = TinyOptions(2);
  options.protocol = AdaptProtocol::kPrefixCausal;
  options.causal_update_every = 4;
  long max_read = -1;
  std::vector<size_t> emitted;
  const AdaptationResult r = AdaptPrefixCausal(
      [&](size_t t) -> const FrameSlice* {
        max_read = std::max(max_read, static_cast<long>(t));
        return t < bank.size() ? &bank[t] : nullptr;
      },
      [&](size_t t, const AdaptedFrame&) {
        EXPECT_LE(max_read, static_cast<long>(t)) << "frame " << max_read << " read before " << t;
        emitted.push_back(t);
      },
      options);
  ASSERT_EQ(emitted.size(), bank.size());
  for (size_t t = 0; t < emitted.size(); ++t) EXPECT_EQ(emitted[t], t);
  EXPECT_EQ(r.trainings, static_cast<int>(bank.size()) / 4);
}

TEST(PosteriorAdapter, UntrainedPrefixCausalEqualsTheCausalParent) {
  const CandidateBank bank = SyntheticBank(TestSeed());
  AdaptOptions options = TinyOptions(0);
  options.protocol = AdaptProtocol::kPrefixCausal;
  const AdaptationResult r = AdaptSequence({&bank, ForwardBackward(bank)}, options);
  TemporalFilter filter(options.filter);
  for (size_t t = 0; t < bank.size(); ++t) EXPECT_EQ(r.frames[t].log_q, filter.Step(bank[t]));
}

TEST(PosteriorAdapter, CrossFitDecodesEveryFrame) {
  const CandidateBank bank = SyntheticBank(TestSeed());
  AdaptOptions options = TinyOptions(2);
  options.protocol = AdaptProtocol::kCrossFit;
  const AdaptationResult r = AdaptSequence({&bank, ForwardBackward(bank)}, options);
  EXPECT_EQ(r.trainings, 2);
  EXPECT_EQ(r.loss_curve.size(), 4u);
  for (size_t t = 0; t < bank.size(); ++t) EXPECT_EQ(r.frames[t].has_pose, bank[t].size() > 0);
}

TEST(PosteriorAdapter, WeightsSurviveATorchScriptRoundTrip) {
  const CandidateBank bank = SyntheticBank(TestSeed());
  AdaptOptions options = TinyOptions(3);
  const AdapterProblem problem = MakeAdapterProblem(Pointers(bank), ForwardBackward(bank), options);
  PosteriorAdapter trained(options.training);
  trained.Train(problem);
  const std::filesystem::path path = testing::TempDir() / "adapter.pt";
  trained.Save(path);
  AdapterTraining other = options.training;
  other.seed = 7;
  PosteriorAdapter loaded(other);
  loaded.Load(path);
  EXPECT_EQ(loaded.Infer(problem).log_q, trained.Infer(problem).log_q);
  std::ofstream(testing::TempDir() / "bad.pt") << "not a model";
  EXPECT_THROW(loaded.Load(testing::TempDir() / "bad.pt"), InputError);
}

}  // namespace
}  // namespace grcpose
