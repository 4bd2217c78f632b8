// Protocols, decoding and bounded output fusion of the posterior adapter (no torch here).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "grcpose/core/error.h"
#include "grcpose/geometry/so3.h"
#include "grcpose/nn/adapter.h"
#include "grcpose/nn/posterior_adapter.h"
#include "grcpose/refine/fusion.h"

namespace grcpose {
namespace {

constexpr double kMasked = -1e30;       // as in posterior_adapter.cc
constexpr double kEmissionClamp = 1e6;  // as TemporalFilter's SanitizedEmission

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

double SanitizedEmission(double e) {
  return std::isnan(e) ? -kEmissionClamp : std::clamp(e, -kEmissionClamp, kEmissionClamp);
}

double Effective(double value, double default_value, double floor) {
  return std::max(std::isfinite(value) ? value : default_value, floor);
}

// The jump probability TransitionLogKernel uses for this edge.
double JumpProbability(const MotionEdge& edge, const TemporalFilterOptions& f) {
  if (!edge.lifted_from_estimate) return f.jump_probability;
  return std::min(std::max(0.5, f.jump_probability),
                  f.lifted_edge_jump_factor * f.jump_probability);
}

// D_{t,h} of eq. A5 against G-bar_t.
double ParentDistance(const Sim3d& candidate, const Sim3d& parent, double diameter_m) {
  return GeodesicDistanceSo3(candidate.rotation, parent.rotation) +
         (candidate.translation - parent.translation).norm() / diameter_m;
}

// pi*_t = softmax_h(-D_{t,h} / temperature) (eq. A5).
std::vector<double> TargetPosterior(const FrameSlice& slice, int parent, double temperature) {
  std::vector<double> logits(slice.size());
  for (size_t h = 0; h < slice.size(); ++h) {
    const double d = ParentDistance(slice.world_from_obj[h], slice.world_from_obj[parent],
                                    slice.object_diameter_m);
    logits[h] = std::isfinite(d) ? -d / temperature : -std::numeric_limits<double>::infinity();
  }
  std::vector<double> pi = LogSoftmax(std::move(logits));
  for (double& v : pi) v = std::exp(v);
  return pi;
}

void AppendPose(const Sim3d& pose, std::vector<double>& out) {
  const Mat3 m = pose.scale * pose.rotation;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.push_back(m(r, c));
  }
  for (int j = 0; j < 3; ++j) out.push_back(pose.translation[j]);
}

void FillFrameInputs(const FrameSlice& s, const TemporalFilterOptions& f, int t, int max_k,
                     AdapterProblem& p) {
  const size_t base = static_cast<size_t>(t) * max_k;
  for (size_t h = 0; h < s.size(); ++h) {
    float* row = &p.features[(base + h) * kAdapterInputDim];
    for (int j = 0; j < kEvidenceDim && !s.evidence.empty(); ++j) {
      row[j] = std::isfinite(s.evidence[h][j]) ? static_cast<float>(s.evidence[h][j]) : 0.0f;
    }
    for (int j = 0; j < 10 && !s.chart.empty(); ++j) {
      row[kEvidenceDim + j] =
          std::isfinite(s.chart[h][j]) ? static_cast<float>(s.chart[h][j]) : 0.0f;
    }
    p.emission[base + h] = SanitizedEmission(s.emission[h]);
  }
  p.observability[t] = std::isfinite(s.observability) ? std::clamp(s.observability, 0.0, 1.0) : 0.0;
  p.tau[t] = Effective(s.tau, f.default_tau, f.tau_floor);
  p.sigma_r[t] = KernelSigmaR(s.edge_from_prev, s.sigma_r, f);
}

void FillTransport(const FrameSlice& prev, const FrameSlice& cur, const TemporalFilterOptions& f,
                   int t, int max_k, AdapterProblem& p) {
  p.transport_open[t] = prev.size() > 0 && cur.size() > 0 && TransportOpen(cur.edge_from_prev, f);
  const double eps = JumpProbability(cur.edge_from_prev, f);
  p.log_stay[t] = eps < 1 ? std::log1p(-eps) : kMasked;
  p.log_jump[t] = eps > 0 && cur.size() > 0 ? std::log(eps / double(cur.size())) : kMasked;
  const size_t base = static_cast<size_t>(t) * max_k * max_k;
  const MotionEdge edge = KernelEdge(cur.edge_from_prev, f);
  for (size_t i = 0; i < prev.size(); ++i) {
    for (size_t h = 0; h < cur.size(); ++h) {
      p.cost[base + i * max_k + h] = TransitionCost(prev.world_from_obj[i], cur.world_from_obj[h],
                                                    edge, cur.object_diameter_m, f);
    }
  }
}

void FillTargets(const std::vector<const FrameSlice*>& frames,
                 const std::vector<std::vector<double>>& parent_log_q, double temperature,
                 AdapterProblem& p) {
  const int max_k = p.max_k;
  p.target.assign(static_cast<size_t>(p.num_frames) * max_k, 0.0);
  p.frame_weight.assign(p.num_frames, 1.0);
  p.pose.assign(static_cast<size_t>(p.num_frames) * max_k * 12, 0.0);
  p.parent_pose.assign(static_cast<size_t>(p.num_frames) * 12, 0.0);
  for (int t = 0; t < p.num_frames; ++t) {
    const FrameSlice& s = *frames[t];
    if (s.size() == 0 || parent_log_q[t].size() != s.size()) {
      p.frame_weight[t] = 0.0;
      continue;
    }
    const int parent = MapIndex(parent_log_q[t]);
    const std::vector<double> pi = TargetPosterior(s, parent, temperature);
    std::vector<double> pose;
    for (size_t h = 0; h < s.size(); ++h) {
      p.target[static_cast<size_t>(t) * max_k + h] = pi[h];
      AppendPose(s.world_from_obj[h], pose);
    }
    std::copy(pose.begin(), pose.end(), p.pose.begin() + static_cast<size_t>(t) * max_k * 12);
    std::vector<double> parent_pose;
    AppendPose(s.world_from_obj[parent], parent_pose);
    std::copy(parent_pose.begin(), parent_pose.end(), p.parent_pose.begin() + t * 12);
  }
}

// The adapted bank: each slice's unary o_t (e + E) / tau_t folded into its emission (o = 1,
// tau = 1; an invisible frame keeps o = 0), its sigma_R,t set. ForwardBackward, Viterbi and
// TemporalFilter then decode the adapted chain exactly as they decode the parent's.
FrameSlice AdaptedSlice(const FrameSlice& s, const AdapterOutputs& out, int t) {
  FrameSlice a = s;
  const double o = out.observability[t];
  for (size_t h = 0; h < s.size(); ++h) {
    a.emission[h] = o * (SanitizedEmission(s.emission[h]) + out.emission_delta[t][h]) / out.tau[t];
  }
  a.observability = o > 0 ? 1.0 : 0.0;
  a.tau = 1.0;
  a.sigma_r = out.sigma_r[t];
  return a;
}

// Fills one output frame from its decoded posterior and the adapter's pose update.
AdaptedFrame MakeFrame(const FrameSlice& s, const std::vector<double>& parent_log_q,
                       std::vector<double> log_q, int map, const AdapterOutputs& out, int t,
                       const AdaptOptions& options) {
  AdaptedFrame f;
  if (s.size() == 0 || parent_log_q.size() != s.size() || log_q.size() != s.size()) return f;
  f.has_pose = true;
  f.parent_index = MapIndex(parent_log_q);
  f.map_index = map >= 0 && map < static_cast<int>(s.size()) ? map : MapIndex(log_q);
  f.observability = out.observability[t];
  f.tau = out.tau[t];
  f.sigma_r = out.sigma_r[t];
  f.world_from_obj_parent = s.world_from_obj[f.parent_index];
  f.world_from_obj_map = s.world_from_obj[f.map_index];
  const Vec6& d = out.pose_update[t][f.map_index];
  f.world_from_obj_update = f.world_from_obj_map;
  f.world_from_obj_update.rotation = So3Exp(d.head<3>()) * f.world_from_obj_map.rotation;
  f.world_from_obj_update.translation += d.tail<3>();
  f.release_index = options.release == AdaptRelease::kAdaptedMap ? f.map_index : f.parent_index;
  f.world_from_obj_release = s.world_from_obj[f.release_index];
  const std::vector<double> pi = TargetPosterior(s, f.parent_index, options.target_temperature);
  std::vector<Mat3> rotations;
  double nearest = std::numeric_limits<double>::infinity();
  for (size_t h = 0; h < s.size(); ++h) {
    rotations.push_back(s.world_from_obj[h].rotation);
    if (static_cast<int>(h) != f.release_index || s.size() == 1) {
      nearest = std::min(nearest, ParentDistance(s.world_from_obj[h], f.world_from_obj_release,
                                                 s.object_diameter_m));
    }
  }
  f.support_radius_rad = SupportRadius(rotations, pi, f.world_from_obj_release.rotation);
  f.parent_supported = nearest <= options.parent_support_distance;
  const double log_k = std::log(static_cast<double>(s.size()));
  const double entropy = std::log(std::max(1.0, EffectiveSupport(log_q)));
  f.fusion_confidence =
      FusionConfidence(std::clamp(f.observability, 0.0, 1.0), log_k > 0 ? entropy / log_k : 0.0);
  f.log_q = std::move(log_q);
  return f;
}

// Decodes frames [0, T) of the adapted chain (forward-backward marginals; Viterbi path).
std::vector<AdaptedFrame> DecodeAll(const std::vector<const FrameSlice*>& frames,
                                    const std::vector<std::vector<double>>& parent_log_q,
                                    const AdapterOutputs& out, const AdaptOptions& options) {
  CandidateBank adapted;
  for (size_t t = 0; t < frames.size(); ++t) adapted.Add(AdaptedSlice(*frames[t], out, int(t)));
  std::vector<std::vector<double>> marginals = ForwardBackward(adapted, options.filter);
  std::vector<int> path(frames.size(), -1);
  if (options.decode == AdaptDecode::kViterbi) path = Viterbi(adapted, options.filter);
  std::vector<AdaptedFrame> result(frames.size());
  for (size_t t = 0; t < frames.size(); ++t) {
    result[t] = MakeFrame(*frames[t], parent_log_q[t], std::move(marginals[t]), path[t], out,
                          int(t), options);
  }
  return result;
}

std::vector<const FrameSlice*> FramePointers(const CandidateBank& bank) {
  std::vector<const FrameSlice*> frames;
  for (const FrameSlice& s : bank.frames()) frames.push_back(&s);
  return frames;
}

void CheckInput(const AdaptationInput& input) {
  if (input.bank == nullptr) throw InputError("adaptation", "no candidate bank");
  if (input.parent_log_q.size() != input.bank->size()) {
    throw InputError("adaptation", "parent posterior has " +
                                       std::to_string(input.parent_log_q.size()) + " frames for " +
                                       std::to_string(input.bank->size()));
  }
}

void Absorb(const TrainReport& report, double seconds, AdaptationResult& result) {
  result.loss_curve.insert(result.loss_curve.end(), report.loss_curve.begin(),
                           report.loss_curve.end());
  result.steps_run += report.steps_run;
  result.trainings += 1;
  result.seconds_training += seconds;
}

AdaptationResult AdaptAllFrame(const AdaptationInput& input, const AdaptOptions& options,
                               const AdaptProgress& progress, int crossfit_folds) {
  const std::vector<const FrameSlice*> frames = FramePointers(*input.bank);
  const AdapterProblem problem = MakeAdapterProblem(frames, input.parent_log_q, options);
  const int folds = std::max(1, std::min<int>(crossfit_folds, problem.num_frames));
  const int planned = folds * options.training.steps;
  AdaptationResult result;
  result.frames.resize(frames.size());
  for (int fold = 0; fold < folds; ++fold) {
    // Cross-fit: the chunk [begin, end) is withheld from the loss of the adapter that decodes it.
    const size_t begin = frames.size() * fold / folds, end = frames.size() * (fold + 1) / folds;
    AdapterProblem train = problem;
    if (folds > 1)
      std::fill(train.frame_weight.begin() + begin, train.frame_weight.begin() + end, 0.0);
    PosteriorAdapter adapter(options.training);
    result.parameters = adapter.NumParameters();
    const auto t0 = std::chrono::steady_clock::now();
    const int done = result.steps_run;
    const TrainReport report = adapter.Train(train, -1, [&](int s, int) {
      if (progress) progress(std::min(done + s, planned), planned);
    });
    Absorb(report, Seconds(t0), result);
    const auto t1 = std::chrono::steady_clock::now();
    const std::vector<AdaptedFrame> decoded =
        DecodeAll(frames, input.parent_log_q, adapter.Infer(problem), options);
    for (size_t t = begin; t < end; ++t) result.frames[t] = decoded[t];
    if (folds == 1) result.frames = decoded;
    result.seconds_inference += Seconds(t1);
  }
  if (progress) progress(planned, planned);
  return result;
}

}  // namespace

std::string AdapterTraining::Validate() const {
  if (steps < 0) return "steps must be >= 0";
  if (!(learning_rate > 0) || !std::isfinite(learning_rate)) return "learning_rate must be > 0";
  if (!(weight_decay >= 0) || !std::isfinite(weight_decay)) return "weight_decay must be >= 0";
  if (!(gradient_clip > 0) || !std::isfinite(gradient_clip)) return "gradient_clip must be > 0";
  if (!(dropout >= 0 && dropout < 1)) return "dropout must be in [0, 1)";
  if (window_frames < 0) return "window_frames must be >= 0";
  if (window_rows < 0) return "window_rows must be >= 0";
  if (patience < 0) return "patience must be >= 0";
  if (!(plateau_tolerance >= 0 && plateau_tolerance < 1))
    return "plateau_tolerance must be in [0, 1)";
  if (threads < 1) return "threads must be >= 1";
  return {};
}

AdapterTraining PaperAdapterTraining() {
  AdapterTraining t;
  t.steps = 600;
  t.window_frames = 0;
  t.window_rows = 0;
  t.patience = 0;
  return t;
}

std::string AdaptOptions::Validate() const {
  if (std::string e = training.Validate(); !e.empty()) return e;
  if (std::string e = filter.Validate(); !e.empty()) return e;
  if (causal_update_every < 1) return "causal_update_every must be >= 1";
  if (crossfit_folds < 2) return "crossfit_folds must be >= 2";
  if (!(target_temperature > 0) || !std::isfinite(target_temperature)) {
    return "target_temperature must be > 0";
  }
  if (!(min_support_radius_rad >= 0) || !std::isfinite(min_support_radius_rad)) {
    return "min_support_radius_rad must be >= 0";
  }
  if (!(parent_support_distance >= 0)) return "parent_support_distance must be >= 0";
  return {};
}

AdapterProblem MakeAdapterProblem(const std::vector<const FrameSlice*>& frames,
                                  const std::vector<std::vector<double>>& parent_log_q,
                                  const AdaptOptions& options) {
  AdapterProblem p;
  p.num_frames = static_cast<int>(frames.size());
  for (const FrameSlice* s : frames) p.max_k = std::max(p.max_k, static_cast<int>(s->size()));
  p.max_k = std::max(p.max_k, 1);
  const size_t tk = static_cast<size_t>(p.num_frames) * p.max_k;
  p.features.assign(tk * kAdapterInputDim, 0.0f);
  p.emission.assign(tk, 0.0);
  p.observability.assign(p.num_frames, 0.0);
  p.tau.assign(p.num_frames, 1.0);
  p.sigma_r.assign(p.num_frames, 1.0);
  p.cost.assign(tk * p.max_k, 0.0);
  p.transport_open.assign(p.num_frames, 0);
  p.log_stay.assign(p.num_frames, 0.0);
  p.log_jump.assign(p.num_frames, kMasked);
  p.time_code.assign(p.num_frames, 0.0);
  const TemporalFilterOptions& f = options.filter;
  p.leak_nats = f.leak_nats;
  p.transport_gain = f.transport_gain;
  p.tau_floor = f.tau_floor;
  p.sigma_r_floor = f.sigma_r_floor;
  for (int t = 0; t < p.num_frames; ++t) {
    p.k.push_back(static_cast<int>(frames[t]->size()));
    FillFrameInputs(*frames[t], f, t, p.max_k, p);
    if (t > 0) FillTransport(*frames[t - 1], *frames[t], f, t, p.max_k, p);
    p.time_code[t] = p.num_frames > 1 ? double(t) / double(p.num_frames - 1) : 0.0;
  }
  if (!parent_log_q.empty()) FillTargets(frames, parent_log_q, options.target_temperature, p);
  return p;
}

AdaptationResult AdaptPrefixCausal(const BankFrameReader& read_frame, const AdaptedFrameSink& emit,
                                   const AdaptOptions& options, const AdaptProgress& progress) {
  if (const std::string e = options.Validate(); !e.empty())
    throw OptionsError("AdaptOptions: " + e);
  AdaptationResult result;
  PosteriorAdapter adapter(options.training);
  result.parameters = adapter.NumParameters();
  TemporalFilter parent_filter(options.filter), adapted_filter(options.filter);
  std::vector<const FrameSlice*> prefix;
  std::vector<std::vector<double>> parent_causal;  // the causal parent's log q_t
  for (size_t t = 0;; ++t) {
    const FrameSlice* slice = read_frame(t);
    if (slice == nullptr) break;
    prefix.push_back(slice);
    parent_causal.push_back(parent_filter.Step(*slice));
    if ((t + 1) % options.causal_update_every == 0) {
      // Re-adapt on frames 0..t, the target from the prefix's own smoothed parent.
      CandidateBank bank;
      for (const FrameSlice* s : prefix) bank.Add(*s);
      const AdapterProblem problem =
          MakeAdapterProblem(prefix, ForwardBackward(bank, options.filter), options);
      const auto t0 = std::chrono::steady_clock::now();
      const int done = result.steps_run;
      const TrainReport report = adapter.Train(problem, -1, [&](int s, int n) {
        if (progress) progress(done + s, done + n);
      });
      Absorb(report, Seconds(t0), result);
    }
    const auto t1 = std::chrono::steady_clock::now();
    const AdapterOutputs out =
        adapter.Infer(MakeAdapterProblem(prefix, {}, options));  // frames 0..t only
    const int last = static_cast<int>(t);
    std::vector<double> log_q = adapted_filter.Step(AdaptedSlice(*slice, out, last));
    AdaptedFrame frame =
        MakeFrame(*slice, parent_causal.back(), std::move(log_q), -1, out, last, options);
    result.seconds_inference += Seconds(t1);
    emit(t, frame);
    result.frames.push_back(std::move(frame));
  }
  return result;
}

AdaptationResult AdaptSequence(const AdaptationInput& input, const AdaptOptions& options,
                               const AdaptProgress& progress) {
  if (const std::string e = options.Validate(); !e.empty())
    throw OptionsError("AdaptOptions: " + e);
  RequireAdapter("--adapt");
  CheckInput(input);
  switch (options.protocol) {
    case AdaptProtocol::kAllFrame:
      return AdaptAllFrame(input, options, progress, 1);
    case AdaptProtocol::kCrossFit:
      return AdaptAllFrame(input, options, progress, options.crossfit_folds);
    case AdaptProtocol::kPrefixCausal:
      break;
  }
  const CandidateBank& bank = *input.bank;
  return AdaptPrefixCausal([&](size_t t) { return t < bank.size() ? &bank[t] : nullptr; },
                           [](size_t, const AdaptedFrame&) {}, options, progress);
}

Sim3d FuseAdaptedPose(const AdaptedFrame& frame, const Sim3d& cam_from_world,
                      const AdaptOptions& options) {
  const Sim3d parent = cam_from_world * frame.world_from_obj_release;
  if (!frame.has_pose || !frame.parent_supported) return parent;
  FusionOptions fusion;
  fusion.confidence = frame.fusion_confidence;
  fusion.min_support_radius_rad = options.min_support_radius_rad;
  const Sim3d update = cam_from_world * frame.world_from_obj_update;
  const Sim3d fused = FuseRotationTrustRegion(parent, update, frame.support_radius_rad, fusion);
  return fused.AllFinite() ? fused : parent;
}

}  // namespace grcpose
