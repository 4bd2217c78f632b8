#include "grcpose/track/temporal_filter.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "grcpose/core/error.h"

namespace grcpose {
namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();
// Emissions are z-scores of order 1; anything beyond +-1e6 is a bug upstream or a sentinel
// (+-inf). Clamping keeps o e / tau finite (|.| <= 2e7 at tau = 0.05) so no inf - inf arises:
// a -inf (or NaN) emission makes its candidate negligible (exp(-2e7) = 0) without NaNs, and a
// frame whose emissions are all -inf falls back to transport alone.
constexpr double kEmissionClamp = 1e6;

double SanitizedEmission(double e) {
  if (std::isnan(e)) return -kEmissionClamp;
  return std::clamp(e, -kEmissionClamp, kEmissionClamp);
}

double EffectiveValue(double value, double default_value, double floor) {
  const double v = std::isfinite(value) ? value : default_value;
  return std::max(v, floor);
}

double ClampedObservability(double o) { return std::isfinite(o) ? std::clamp(o, 0.0, 1.0) : 0.0; }

void CheckSlice(const FrameSlice& slice) {
  if (slice.emission.size() != slice.world_from_obj.size()) {
    std::ostringstream s;
    s << "emission has " << slice.emission.size() << " entries for " << slice.world_from_obj.size()
      << " poses";
    throw InputError("FrameSlice", s.str());
  }
  if (!(slice.object_diameter_m > 0) || !std::isfinite(slice.object_diameter_m)) {
    throw InputError("FrameSlice", "object_diameter_m must be positive and finite");
  }
  if ((!slice.evidence.empty() && slice.evidence.size() != slice.size()) ||
      (!slice.chart.empty() && slice.chart.size() != slice.size())) {
    throw InputError("FrameSlice", "evidence and chart must be empty or have one row per pose");
  }
}

// Unary term o_t e_t(h) / tau_t (eq. A4), finite by construction.
std::vector<double> UnaryTerm(const FrameSlice& slice, const TemporalFilterOptions& options) {
  const double o = ClampedObservability(slice.observability);
  const double tau = EffectiveValue(slice.tau, options.default_tau, options.tau_floor);
  std::vector<double> unary(slice.size(), 0.0);
  if (o == 0.0) return unary;  // invisible: no emission term (avoids 0 x clamp artefacts)
  for (size_t h = 0; h < slice.size(); ++h)
    unary[h] = o * SanitizedEmission(slice.emission[h]) / tau;
  return unary;
}

// Kernel from frame t-1 to frame t of the bank, with the slice's own sigma_R and d_o.
Eigen::MatrixXd SliceKernel(const FrameSlice& prev, const FrameSlice& cur,
                            const TemporalFilterOptions& options) {
  return TransitionLogKernel(prev.world_from_obj, cur.world_from_obj, cur.edge_from_prev,
                             cur.sigma_r, cur.object_diameter_m, options);
}

bool PoseFinite(const Sim3d& pose) {
  return pose.rotation.allFinite() && pose.translation.allFinite();
}

void ThrowIfInvalid(const TemporalFilterOptions& options) {
  if (const std::string error = options.Validate(); !error.empty()) {
    throw OptionsError("TemporalFilterOptions: " + error);
  }
}

}  // namespace

std::string TemporalFilterOptions::Validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!std::isfinite(transport_gain) || transport_gain < 0) {
    return "transport_gain must be finite and >= 0";
  }
  if (!std::isfinite(translation_weight) || translation_weight < 0) {
    return "translation_weight must be finite and >= 0";
  }
  if (!positive(translation_cap)) return "translation_cap must be positive";
  if (!positive(tau_floor)) return "tau_floor must be positive";
  if (!positive(sigma_r_floor)) return "sigma_r_floor must be positive";
  if (!positive(default_tau)) return "default_tau must be positive";
  if (!positive(default_sigma_r)) return "default_sigma_r must be positive";
  if (std::isnan(leak_nats)) return "leak_nats must be a number (+inf disables the leak)";
  if (!(jump_probability >= 0 && jump_probability < 1)) return "jump_probability must be in [0, 1)";
  if (!(lifted_edge_jump_factor >= 1) || !std::isfinite(lifted_edge_jump_factor)) {
    return "lifted_edge_jump_factor must be finite and >= 1";
  }
  if (!std::isfinite(unknown_motion_sigma_r) || unknown_motion_sigma_r < 0) {
    return "unknown_motion_sigma_r must be finite and >= 0 (0 closes the gate as in eq. A4)";
  }
  return {};
}

double LogSumExp(const double* values, size_t n) {
  double max_value = kNegInf;
  for (size_t i = 0; i < n; ++i) {
    if (values[i] > max_value) max_value = values[i];  // NaN never wins
  }
  if (max_value == kNegInf) return kNegInf;     // empty or all -inf: no NaN from -inf - -inf
  if (std::isinf(max_value)) return max_value;  // +inf
  double sum = 0.0;
  for (size_t i = 0; i < n; ++i) {
    if (values[i] > kNegInf) sum += std::exp(values[i] - max_value);
  }
  return max_value + std::log(sum);
}

double LogSumExp(const std::vector<double>& values) {
  return LogSumExp(values.data(), values.size());
}

std::vector<double> LogSoftmax(std::vector<double> logits) {
  if (logits.empty()) return logits;
  const double n = static_cast<double>(logits.size());
  size_t num_pos_inf = 0;
  for (double v : logits) num_pos_inf += (v == std::numeric_limits<double>::infinity()) ? 1 : 0;
  if (num_pos_inf > 0) {
    // Mass shared by the +inf entries.
    for (double& v : logits) {
      v = (v == std::numeric_limits<double>::infinity()) ? -std::log(double(num_pos_inf)) : kNegInf;
    }
    return logits;
  }
  for (double& v : logits) {
    if (std::isnan(v)) v = kNegInf;
  }
  const double max_value = *std::max_element(logits.begin(), logits.end());
  if (max_value == kNegInf) {
    std::fill(logits.begin(), logits.end(), -std::log(n));
    return logits;
  }
  // Shift by the maximum first, then by log sum: exact for the leading entries even when the
  // logits are large (|v| ~ 1e7 after the emission clamp).
  double sum = 0.0;
  for (double& v : logits) {
    v -= max_value;
    sum += std::exp(v);
  }
  const double log_sum = std::log(sum);
  for (double& v : logits) v -= log_sum;
  return logits;
}

bool TransportOpen(const MotionEdge& edge, const TemporalFilterOptions& options) {
  return edge.Valid() || options.unknown_motion_sigma_r > 0;
}

MotionEdge KernelEdge(const MotionEdge& edge, const TemporalFilterOptions& options) {
  MotionEdge used = edge;
  if (!edge.Valid() && options.unknown_motion_sigma_r > 0) {  // motion unknown: none assumed
    used.rotation = Mat3::Identity();
    used.translation = Vec3::Zero();
  }
  return used;
}

double KernelSigmaR(const MotionEdge& edge, double sigma_r, const TemporalFilterOptions& options) {
  const double sigma = EffectiveValue(sigma_r, options.default_sigma_r, options.sigma_r_floor);
  return edge.Valid() ? sigma : std::max(sigma, options.unknown_motion_sigma_r);
}

double TransitionCost(const Sim3d& prev_world_from_obj, const Sim3d& cur_world_from_obj,
                      const MotionEdge& edge, double object_diameter_m,
                      const TemporalFilterOptions& options) {
  const double max_cost =
      std::numbers::pi * std::numbers::pi + options.translation_weight * options.translation_cap;
  if (!PoseFinite(prev_world_from_obj) || !PoseFinite(cur_world_from_obj) ||
      !edge.rotation.allFinite() || !edge.translation.allFinite()) {
    return max_cost;
  }
  // Sim3d.rotation is the scale-free SO(3) part already (Sim(3) scale removed, eq. A3/A4).
  const Mat3 delta_rotation =
      cur_world_from_obj.rotation * prev_world_from_obj.rotation.transpose();
  const Vec3 delta_translation =
      cur_world_from_obj.translation - delta_rotation * prev_world_from_obj.translation;
  const double angle = RotationAngle(edge.rotation.transpose() * delta_rotation);
  const double normalised_sq = (delta_translation - edge.translation).squaredNorm() /
                               (object_diameter_m * object_diameter_m);
  const double cost =
      angle * angle + options.translation_weight * std::min(normalised_sq, options.translation_cap);
  return std::isfinite(cost) ? cost : max_cost;
}

Eigen::MatrixXd TransitionLogKernel(const std::vector<Sim3d>& prev_world_from_obj,
                                    const std::vector<Sim3d>& cur_world_from_obj,
                                    const MotionEdge& edge, double sigma_r,
                                    double object_diameter_m,
                                    const TemporalFilterOptions& options) {
  const int kp = static_cast<int>(prev_world_from_obj.size());
  const int kc = static_cast<int>(cur_world_from_obj.size());
  Eigen::MatrixXd log_kernel(kp, kc);
  if (kp == 0 || kc == 0) return log_kernel;
  const double sigma = KernelSigmaR(edge, sigma_r, options);
  const MotionEdge used = KernelEdge(edge, options);
  const double inv_var = 1.0 / (sigma * sigma);
  std::vector<double> row(static_cast<size_t>(kc));
  for (int i = 0; i < kp; ++i) {
    for (int h = 0; h < kc; ++h) {
      row[h] = -TransitionCost(prev_world_from_obj[i], cur_world_from_obj[h], used,
                               object_diameter_m, options) *
               inv_var;
    }
    // Normaliser over the successors plus the leak state (weight exp(-leak_nats)): mass of a
    // candidate without any motion-consistent successor is lost instead of handed to the
    // nearest one, however far it is.
    if (std::isfinite(options.leak_nats)) row.push_back(-options.leak_nats);
    const double lse = LogSumExp(row);  // finite: costs are bounded
    if (std::isfinite(options.leak_nats)) row.pop_back();
    // Jump mixture: with probability jump_probability the successor is any of the K_t
    // candidates (re-acquisition after a wrong or lost chain costs log(eps / K_t) once).
    const double eps = edge.lifted_from_estimate
                           ? std::min(std::max(0.5, options.jump_probability),
                                      options.lifted_edge_jump_factor * options.jump_probability)
                           : options.jump_probability;
    const double log_stay = eps < 1 ? std::log1p(-eps) : -std::numeric_limits<double>::infinity();
    const double log_jump = eps > 0 ? std::log(eps / kc) : -std::numeric_limits<double>::infinity();
    for (int h = 0; h < kc; ++h) {
      const double stay = log_stay + row[h] - lse;
      const double hi = std::max(stay, log_jump), lo = std::min(stay, log_jump);
      log_kernel(i, h) = std::isfinite(lo) ? hi + std::log1p(std::exp(lo - hi)) : hi;
    }
  }
  return log_kernel;
}

Eigen::MatrixXd TransportWeights(const std::vector<double>& prev_log_q,
                                 const Eigen::MatrixXd& log_kernel, bool transport_open) {
  const int kp = static_cast<int>(prev_log_q.size());
  const int kc = static_cast<int>(log_kernel.cols());
  if (kp == 0 || kc == 0 || log_kernel.rows() != kp) return Eigen::MatrixXd(0, 0);
  Eigen::MatrixXd weights(kc, kp);
  std::vector<double> log_w(static_cast<size_t>(kp));
  for (int h = 0; h < kc; ++h) {
    for (int i = 0; i < kp; ++i) {
      log_w[i] = transport_open ? prev_log_q[i] + log_kernel(i, h) : prev_log_q[i];
    }
    const std::vector<double> normalised = LogSoftmax(log_w);
    for (int i = 0; i < kp; ++i) weights(h, i) = std::exp(normalised[i]);
  }
  return weights;
}

FrameSlice MakeFrameSlice(const std::vector<PoseCandidate>& candidates, const MotionEdge& edge,
                          double observability, double object_diameter_m) {
  FrameSlice slice;
  slice.world_from_obj.reserve(candidates.size());
  slice.emission.reserve(candidates.size());
  slice.evidence.reserve(candidates.size());
  slice.chart.reserve(candidates.size());
  for (const PoseCandidate& c : candidates) {
    slice.world_from_obj.push_back(c.world_from_obj);
    slice.emission.push_back(c.emission);
    slice.evidence.push_back(c.evidence);
    slice.chart.push_back(c.chart);
  }
  slice.edge_from_prev = edge;
  slice.observability = observability;
  slice.object_diameter_m = object_diameter_m;
  return slice;
}

void CandidateBank::Add(FrameSlice slice) {
  CheckSlice(slice);
  frames_.push_back(std::move(slice));
}

TemporalFilter::TemporalFilter(TemporalFilterOptions options) : options_(options) {
  ThrowIfInvalid(options_);
}

void TemporalFilter::Reset() {
  has_previous_ = false;
  prev_world_from_obj_.clear();
  prev_log_q_.clear();
  last_transport_weights_.resize(0, 0);
  last_log_kernel_.resize(0, 0);
  last_transport_open_ = false;
}

std::vector<double> TemporalFilter::Step(const FrameSlice& slice) {
  CheckSlice(slice);
  last_transport_weights_.resize(0, 0);
  last_log_kernel_.resize(0, 0);
  last_transport_open_ = false;
  if (slice.size() == 0) {
    Reset();
    return {};
  }
  std::vector<double> logits = UnaryTerm(slice, options_);
  if (has_previous_) {
    last_log_kernel_ =
        TransitionLogKernel(prev_world_from_obj_, slice.world_from_obj, slice.edge_from_prev,
                            slice.sigma_r, slice.object_diameter_m, options_);
    const bool open = TransportOpen(slice.edge_from_prev, options_);
    last_transport_weights_ = TransportWeights(prev_log_q_, last_log_kernel_, open);
    if (open) {
      last_transport_open_ = true;
      std::vector<double> terms(prev_log_q_.size());
      for (size_t h = 0; h < slice.size(); ++h) {
        for (size_t i = 0; i < prev_log_q_.size(); ++i) {
          terms[i] = prev_log_q_[i] + last_log_kernel_(static_cast<int>(i), static_cast<int>(h));
        }
        logits[h] += options_.transport_gain * LogSumExp(terms);  // v_t gain r_t(h)
      }
    }
  }
  std::vector<double> log_q = LogSoftmax(std::move(logits));
  has_previous_ = true;
  prev_world_from_obj_ = slice.world_from_obj;
  prev_log_q_ = log_q;
  return log_q;
}

Eigen::MatrixXd TemporalFilter::TransportWeightsTo(const std::vector<Sim3d>& world_from_obj,
                                                   const MotionEdge& edge, double sigma_r,
                                                   double object_diameter_m) const {
  if (!has_previous_ || world_from_obj.empty()) return Eigen::MatrixXd(0, 0);
  if (!(object_diameter_m > 0) || !std::isfinite(object_diameter_m)) {
    throw InputError("TransportWeightsTo", "object_diameter_m must be positive and finite");
  }
  const Eigen::MatrixXd log_kernel = TransitionLogKernel(prev_world_from_obj_, world_from_obj, edge,
                                                         sigma_r, object_diameter_m, options_);
  return TransportWeights(prev_log_q_, log_kernel, TransportOpen(edge, options_));
}

std::vector<std::vector<double>> ForwardBackward(const CandidateBank& bank,
                                                 const TemporalFilterOptions& options) {
  ThrowIfInvalid(options);
  const size_t num_frames = bank.size();
  std::vector<std::vector<double>> alpha(num_frames), unary(num_frames);
  // kernels[t]: gain x log P_t(h|i) linking frame t-1 to t; empty when the chain is cut.
  std::vector<Eigen::MatrixXd> kernels(num_frames);
  for (size_t t = 0; t < num_frames; ++t) {
    const FrameSlice& cur = bank[t];
    unary[t] = UnaryTerm(cur, options);
    if (cur.size() == 0) continue;
    std::vector<double> logits = unary[t];
    if (t > 0 && bank[t - 1].size() > 0 && TransportOpen(cur.edge_from_prev, options)) {
      kernels[t] = options.transport_gain * SliceKernel(bank[t - 1], cur, options);
      std::vector<double> terms(bank[t - 1].size());
      for (size_t h = 0; h < cur.size(); ++h) {
        for (size_t i = 0; i < terms.size(); ++i) {
          terms[i] = alpha[t - 1][i] + kernels[t](static_cast<int>(i), static_cast<int>(h));
        }
        logits[h] += LogSumExp(terms);
      }
    }
    alpha[t] = LogSoftmax(std::move(logits));
  }

  std::vector<std::vector<double>> marginals(num_frames);
  std::vector<double> beta;  // beta_t over frame t's candidates, normalised (log)
  for (size_t t = num_frames; t-- > 0;) {
    const FrameSlice& cur = bank[t];
    if (cur.size() == 0) {
      beta.clear();
      continue;
    }
    const bool linked_next = t + 1 < num_frames && kernels[t + 1].size() > 0;
    std::vector<double> new_beta(cur.size(), 0.0);
    if (linked_next) {
      const size_t kn = bank[t + 1].size();
      std::vector<double> terms(kn);
      for (size_t i = 0; i < cur.size(); ++i) {
        for (size_t h = 0; h < kn; ++h) {
          terms[h] =
              kernels[t + 1](static_cast<int>(i), static_cast<int>(h)) + unary[t + 1][h] + beta[h];
        }
        new_beta[i] = LogSumExp(terms);
      }
      new_beta = LogSoftmax(std::move(new_beta));  // rescaling keeps it bounded
    }
    beta = std::move(new_beta);
    std::vector<double> combined(cur.size());
    for (size_t h = 0; h < cur.size(); ++h) combined[h] = alpha[t][h] + beta[h];
    marginals[t] = LogSoftmax(std::move(combined));
  }
  return marginals;
}

std::vector<int> Viterbi(const CandidateBank& bank, const TemporalFilterOptions& options) {
  ThrowIfInvalid(options);
  const size_t num_frames = bank.size();
  std::vector<std::vector<double>> delta(num_frames);
  std::vector<std::vector<int>> backpointer(num_frames);  // empty when the chain is cut
  for (size_t t = 0; t < num_frames; ++t) {
    const FrameSlice& cur = bank[t];
    if (cur.size() == 0) continue;
    std::vector<double> score = UnaryTerm(cur, options);
    if (t > 0 && bank[t - 1].size() > 0 && TransportOpen(cur.edge_from_prev, options)) {
      const Eigen::MatrixXd kernel =
          options.transport_gain * SliceKernel(bank[t - 1], cur, options);
      backpointer[t].assign(cur.size(), 0);
      for (size_t h = 0; h < cur.size(); ++h) {
        double best = kNegInf;
        int best_i = 0;
        for (size_t i = 0; i < bank[t - 1].size(); ++i) {
          const double v = delta[t - 1][i] + kernel(static_cast<int>(i), static_cast<int>(h));
          if (v > best) {  // strict: ties keep the lower index
            best = v;
            best_i = static_cast<int>(i);
          }
        }
        score[h] += best;
        backpointer[t][h] = best_i;
      }
    }
    // Subtracting the maximum keeps the scores bounded and does not change any argmax.
    const double max_score = *std::max_element(score.begin(), score.end());
    for (double& s : score) s -= max_score;
    delta[t] = std::move(score);
  }

  std::vector<int> path(num_frames, -1);
  int next = -1;  // chosen index at frame t+1, -1 when frame t+1 is cut from t
  for (size_t t = num_frames; t-- > 0;) {
    if (bank[t].size() == 0) {
      next = -1;
      continue;
    }
    const bool linked_next = t + 1 < num_frames && !backpointer[t + 1].empty() && next >= 0;
    path[t] = linked_next ? backpointer[t + 1][next] : MapIndex(delta[t]);
    next = path[t];
  }
  return path;
}

double EffectiveSupport(const std::vector<double>& log_q) {
  if (log_q.empty()) return 0.0;
  // Renormalise defensively so any log-weights work; entropy H = -sum q log q.
  const std::vector<double> normalised = LogSoftmax(log_q);
  double entropy = 0.0;
  for (double lq : normalised) {
    if (lq > kNegInf) entropy -= std::exp(lq) * lq;
  }
  const double support = std::exp(std::max(entropy, 0.0));
  return std::clamp(support, 1.0, static_cast<double>(log_q.size()));
}

int MapIndex(const std::vector<double>& log_q) {
  if (log_q.empty()) return -1;
  int best = 0;
  for (size_t h = 1; h < log_q.size(); ++h) {
    if (log_q[h] > log_q[best]) best = static_cast<int>(h);
  }
  return best;
}

}  // namespace grcpose
