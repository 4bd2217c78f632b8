#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "grcpose/geometry/sim3.h"
#include "grcpose/track/candidate.h"

namespace grcpose {

// Temporal Bayesian filter over per-frame candidate sets (paper §3 "Temporal Bayesian
// filtering", eq. 7, expanded in Appendix A eq. A4). Everything is in log space:
//
//   dR(i,h) = R_{t,h} R_{t-1,i}^T,  dt(i,h) = t_{t,h} - dR(i,h) t_{t-1,i}   (world_from_obj)
//   C_t(i,h) = d_SO3(dR(i,h), R_hat)^2 + w_t min(|dt(i,h) - t_hat|^2 / d_o^2, cap)
//   log P(h|i) = logsoftmax_h(-C_t(i,h) / sigma_R^2)
//   r_t(h) = logsumexp_i[log q_{t-1}(i) + log P(h|i)]
//   log q_t(h) = logsoftmax_h[o_t e_t(h) / tau_t + v_t gain r_t(h)]
//
// with v_t = 1 iff the motion edge is valid (quality >= 0.1); the first frame (and any frame
// after an invalid edge) uses only its emission.
struct TemporalFilterOptions {
  double transport_gain = 1.0;       // paper App. A (eq. A4): transport gain 1.0
  double translation_weight = 0.02;  // paper eq. A4: 0.02 x normalised translation cost
  double translation_cap = 9.0;      // paper eq. A4: min(., 9), i.e. 3 diameters
  double tau_floor = 0.05;           // paper App. A: tau_t >= 0.05
  double sigma_r_floor = 0.03;       // paper App. A: sigma_R,t >= 0.03
  // Training-free defaults for the learned temperature and rotation noise (the paper's adapter
  // predicts them per frame). Emissions are robust z-scores of order 1 (DESIGN.md §2), so
  // tau = 1 reads one robust standard deviation of emission as one nat of log-likelihood: a
  // candidate 1 sigma better is e ~ 2.7 times more likely, which lets a few frames of
  // consistently better evidence (several nats) outweigh a single outlier frame without a
  // single frame being decisive.
  double default_tau = 1.0;
  // sigma_R = 0.10 rad (~6 deg): scene-alignment motion estimates are off by a few degrees,
  // so a candidate that moved consistently with dG (error ~3 deg = 0.05 rad) keeps a cost
  // C/sigma^2 ~ 0.2 nat, while a jump of 20 deg costs ~8.5 nat and a symmetric flip (90-180
  // deg) ~170-690 nat: transport keeps tracks apart but forgives motion-estimate noise.
  double default_sigma_r = 0.10;
  // Departure from eq. A4 (whose kernel is normalised over the successors h only): a leak state
  // of cost leak_nats joins the normaliser. With the pure softmax, every previous candidate
  // hands all its mass to its nearest successor however inconsistent with dG it is, so a
  // dominant hypothesis persists against several frames of contrary evidence and can drift by
  // a few degrees per frame. With the leak, a successor more than sqrt(leak_nats) sigma_R
  // (~11 deg at the defaults) away from the transported pose receives little mass. +inf gives
  // the paper's kernel.
  double leak_nats = 4.0;
  // Second departure: P(h|i) = (1 - eps) kernel + eps / K_t. Without it a self-consistent wrong
  // chain (H_prop hands every hypothesis an exact successor) out-scores correct per-frame
  // candidates by tens of nats after a few frames and never lets go; with it, switching costs
  // log(eps / K_t) (~9 nats at K = 128) once, so a few frames of clearly better emission
  // re-acquire the object. 0 gives the paper's kernel.
  double jump_probability = 0.01;
  // After an edge lifted from the previous estimate (MotionEdge::lifted_from_estimate, the
  // RGB-only lane) the jump probability is multiplied by this factor (capped at 0.5): such an
  // edge fails whenever that estimate does, and RGB-only estimates are wrong far more often
  // than RGB-D ones, so the chain must be let go of more readily. 5 (eps = 0.05) was the only
  // other value tried (metric RGB-only on synth hard seed 11: causal AR 21.8 -> 22.6, smoothed
  // 21.7 -> 22.8, framewise 22.3); RGB-D edges are unaffected, and jump_probability = 0 still
  // gives the paper's kernel.
  double lifted_edge_jump_factor = 5.0;
  // Third departure: a frame whose motion could not be estimated (an invalid edge: too few
  // matches, typically under heavy occlusion) is not cut from the chain as in eq. A4 (v_t = 0,
  // emission only), which hands the posterior to whatever the partial view favours; motion is
  // then unknown, not absent: the kernel transports with the identity motion and a rotation
  // noise of at least this (0.35 rad, ~20 deg; the translation term widens with it), so a mode
  // keeps its identity (a 180 deg flip still costs ~80 nats) while the object may move.
  // 0 gives the paper's closed gate.
  double unknown_motion_sigma_r = 0.35;
  std::string Validate() const;  // empty when valid
};

// One frame of the candidate bank: the candidates' world-frame poses and emissions plus the
// motion edge that links this frame to the previous one (ignored for the first frame), and the
// stored evidence rows a_{t,h} and charts chi_{t,h} that the posterior adapter (nn/) reads.
// `tau` and `sigma_r` are the per-frame temperature and rotation noise; a non-finite value
// (the default) means "use the options' default"; finite values are raised to the floors.
struct FrameSlice {
  static constexpr double kUseDefault = std::numeric_limits<double>::quiet_NaN();

  std::vector<Sim3d> world_from_obj;  // K poses; world_from_obj = world_from_cam * cam_from_obj
  std::vector<double> emission;       // e_t(h), K values (higher is better)
  MotionEdge edge_from_prev;          // dG_{t-1->t}, world frame
  double observability = 1.0;         // o_t in [0, 1] (clamped; non-finite counts as 0)
  double tau = kUseDefault;           // tau_t
  double sigma_r = kUseDefault;       // sigma_R,t in radians
  double object_diameter_m = 1.0;     // d_o (same unit as the translations), > 0
  // Per candidate, parallel to world_from_obj, or empty (not stored): a_{t,h} (eq. A2) and
  // chi_{t,h} (eq. A1). The filter does not read them.
  std::vector<EvidenceRow> evidence;
  std::vector<Vec10> chart;

  size_t size() const { return world_from_obj.size(); }
};

// Builds a slice from pose candidates (their world_from_obj, emission, evidence and chart).
FrameSlice MakeFrameSlice(const std::vector<PoseCandidate>& candidates, const MotionEdge& edge,
                          double observability, double object_diameter_m);

// The stored candidate bank: T frames x K_t candidate rows (poses, emissions, evidence rows,
// charts, edges); no images.
class CandidateBank {
 public:
  void Add(FrameSlice slice);
  size_t size() const { return frames_.size(); }
  bool empty() const { return frames_.empty(); }
  const FrameSlice& operator[](size_t t) const { return frames_[t]; }
  const std::vector<FrameSlice>& frames() const { return frames_; }
  void Clear() { frames_.clear(); }

 private:
  std::vector<FrameSlice> frames_;
};

// The transition log-kernel log P_t(h | i) between the candidates of the previous frame (rows
// i, K_{t-1}) and of the current frame (columns h, K_t) for a given motion edge (an invalid
// one as the identity), rotation noise KernelSigmaR(edge, sigma_r) and object
// diameter d_o. Each row is a log-softmax over h plus the leak state (options.leak_nats),
// mixed with the uniform jump (options.jump_probability); with leak_nats = inf and
// jump_probability = 0 (the paper's kernel) rows sum to 1. Non-finite poses get the maximal cost.
Eigen::MatrixXd TransitionLogKernel(const std::vector<Sim3d>& prev_world_from_obj,
                                    const std::vector<Sim3d>& cur_world_from_obj,
                                    const MotionEdge& edge, double sigma_r,
                                    double object_diameter_m,
                                    const TemporalFilterOptions& options = {});

// Whether frame t's kernel carries the previous posterior forward: a valid edge, or an invalid
// one while options.unknown_motion_sigma_r > 0.
bool TransportOpen(const MotionEdge& edge, const TemporalFilterOptions& options = {});
// The motion the kernel assumes for `edge`: the edge itself, or the identity for an invalid one
// while the transport stays open.
MotionEdge KernelEdge(const MotionEdge& edge, const TemporalFilterOptions& options = {});
// The rotation noise the kernel uses for `edge`: sigma_r (or the default), floored, and at least
// options.unknown_motion_sigma_r when the edge is invalid.
double KernelSigmaR(const MotionEdge& edge, double sigma_r,
                    const TemporalFilterOptions& options = {});

// Transition cost C_t(i, h) of eq. A4 for one pair (before division by sigma_R^2).
double TransitionCost(const Sim3d& prev_world_from_obj, const Sim3d& cur_world_from_obj,
                      const MotionEdge& edge, double object_diameter_m,
                      const TemporalFilterOptions& options = {});

// Memory transport weights w(i -> h) (K_t x K_{t-1}, rows sum to 1) used to carry per-candidate
// state from frame t-1 to frame t (paper eq. 5: "transported across pose candidates using
// filtering posteriors q_{t-1}"): the backward responsibility
//   w(i -> h) = q_{t-1}(i) P(h|i) / sum_i' q_{t-1}(i') P(h|i')
// while the transport is open (TransportOpen); when it is closed the kernel carries no
// information and every h inherits the posterior, w(i -> h) = q_{t-1}(i). Empty when either set
// is empty.
Eigen::MatrixXd TransportWeights(const std::vector<double>& prev_log_q,
                                 const Eigen::MatrixXd& log_kernel, bool transport_open);

// Causal filter: Step() consumes one frame and returns log q_t; it keeps only the previous
// frame's poses and posterior.
class TemporalFilter {
 public:
  explicit TemporalFilter(TemporalFilterOptions options = {});

  // log q_t (K_t entries, finite, logsumexp = 0). An empty slice returns an empty vector and
  // restarts the filter: the next frame uses only its emission. With o_t = 0 and a valid edge
  // the posterior is carried by transport alone (object invisible but candidates propagated).
  // Throws InputError when the slice's sizes disagree or d_o is not positive.
  std::vector<double> Step(const FrameSlice& slice);

  // Forgets the previous frame: the next Step uses only its emission.
  void Reset();

  // Transport weights (K_t x K_{t-1}) of the last Step; 0 x 0 when that step had no previous
  // frame (first frame or after Reset / an empty slice).
  const Eigen::MatrixXd& LastTransportWeights() const { return last_transport_weights_; }
  // log P(h|i) of the last Step (K_{t-1} x K_t); 0 x 0 without a previous frame.
  const Eigen::MatrixXd& LastLogKernel() const { return last_log_kernel_; }
  // Whether the last Step used transport (previous frame present and edge valid).
  bool LastTransportOpen() const { return last_transport_open_; }

  // Transport weights from the previous frame (the last Step) to a prospective candidate set
  // of the next frame, before its emissions exist (e.g. to give the matcher transported
  // memory). Empty when there is no previous frame.
  Eigen::MatrixXd TransportWeightsTo(const std::vector<Sim3d>& world_from_obj,
                                     const MotionEdge& edge, double sigma_r,
                                     double object_diameter_m) const;

  bool HasPrevious() const { return has_previous_; }
  const std::vector<double>& PreviousLogPosterior() const { return prev_log_q_; }
  const TemporalFilterOptions& options() const { return options_; }

 private:
  TemporalFilterOptions options_;
  bool has_previous_ = false;
  std::vector<Sim3d> prev_world_from_obj_;
  std::vector<double> prev_log_q_;
  Eigen::MatrixXd last_transport_weights_;
  Eigen::MatrixXd last_log_kernel_;
  bool last_transport_open_ = false;
};

// Offline smoothing over the bank (the chain with unary o_t e_t / tau_t and pairwise
// v_t gain log P_t(h|i)): per-frame log marginals log p(h_t | all frames), each normalised.
// For gain 1 the forward pass equals TemporalFilter::Step. Empty frames give empty entries and
// cut the chain.
std::vector<std::vector<double>> ForwardBackward(const CandidateBank& bank,
                                                 const TemporalFilterOptions& options = {});

// Max-product decoding of the same chain: the best candidate index per frame (-1 for an empty
// frame). Ties go to the lower index.
std::vector<int> Viterbi(const CandidateBank& bank, const TemporalFilterOptions& options = {});

// Effective support H_eff = exp(entropy of q) in [1, K]; 0 for an empty vector.
double EffectiveSupport(const std::vector<double>& log_q);
// argmax of log q, ties to the lower index; -1 for an empty vector.
int MapIndex(const std::vector<double>& log_q);

// Numerically guarded helpers (log-space): logsumexp of all -inf (or empty) is -inf, never NaN;
// LogSoftmax of all -inf (or non-finite) entries is uniform.
double LogSumExp(const double* values, size_t n);
double LogSumExp(const std::vector<double>& values);
std::vector<double> LogSoftmax(std::vector<double> logits);

}  // namespace grcpose
