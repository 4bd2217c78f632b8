#pragma once

// The posterior adapter network and its training (Appendix A), behind a plain C++ interface:
// posterior_adapter.cc is the only file that includes torch (posterior_adapter_stub.cc replaces
// it in a build without torch). Everything here is in flat row-major arrays padded to K_max.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include "grcpose/nn/adapter.h"

namespace grcpose {

inline constexpr int kAdapterInputDim = 27;                               // [a (17), chi (10)]
inline constexpr double kMaxUpdateAngleRad = 8.0 * 0.017453292519943295;  // 8 degrees
inline constexpr double kMaxUpdateTranslationM = 0.015;                   // 1.5 cm

// One recording (or a part of it) laid out for the adapter. T frames, rows padded to max_k.
struct AdapterProblem {
  int num_frames = 0;
  int max_k = 0;
  std::vector<int> k;            // K_t
  std::vector<float> features;   // T x K x 27, [a, chi]; zero in padding
  std::vector<double> emission;  // T x K, the parent's e_t(h) (sanitised as the filter does)
  std::vector<double> observability, tau, sigma_r;  // T, the parent's effective o_t, tau_t, sigma
  std::vector<double> cost;          // T x K x K: C_t(i, h) from frame t-1 (row i) to t (col h)
  std::vector<char> transport_open;  // T: v_t (edge valid, both frames non-empty, t > first)
  std::vector<double> log_stay, log_jump;  // T: log(1 - eps_t), log(eps_t / K_t) (-inf as -1e30)
  double leak_nats = 0;                    // +inf: no leak state
  double transport_gain = 1.0;
  double tau_floor = 0.05, sigma_r_floor = 0.03;
  std::vector<double> time_code;  // T: tau = t / (T_total - 1) of each frame
  // Training targets (empty for inference only).
  std::vector<double> target;        // T x K: pi*_t(h)
  std::vector<double> frame_weight;  // T: 1 for frames whose loss counts, 0 withheld
  std::vector<double> pose;          // T x K x 12: world_from_obj [sR (row-major 9), t (3)]
  std::vector<double> parent_pose;   // T x 12: G-bar_t, same layout
};

// What the network says for each frame (padding dropped).
struct AdapterOutputs {
  std::vector<std::vector<double>> emission_delta;  // E_theta(z_{t,h})
  std::vector<double> observability, tau, sigma_r;  // o_t, tau_t (floored), sigma_R,t (floored)
  std::vector<std::vector<Vec6>> pose_update;       // [omega (rad), v (m)], bounded
  std::vector<std::vector<double>> log_q;           // the causal recursion (eq. A6)
};

struct TrainReport {
  std::vector<double> loss_curve;
  int steps_run = 0;
  double best_loss = 0;
};

class PosteriorAdapter {
 public:
  // A fresh parameter set, initialised from training.seed (zero final emission, pose-update and
  // reliability layers). Throws OptionsError in a build without torch.
  explicit PosteriorAdapter(const AdapterTraining& training);
  ~PosteriorAdapter();
  PosteriorAdapter(const PosteriorAdapter&) = delete;
  PosteriorAdapter& operator=(const PosteriorAdapter&) = delete;

  // AdamW on L_seq; ends with the lowest-loss parameters. `steps` overrides training.steps when
  // >= 0. progress(step, steps) after every step.
  TrainReport Train(const AdapterProblem& problem, int steps = -1,
                    const AdaptProgress& progress = {});
  // Evaluation mode (no dropout), no gradients.
  AdapterOutputs Infer(const AdapterProblem& problem) const;
  // L_seq in evaluation mode (for tests).
  double Loss(const AdapterProblem& problem) const;

  int64_t NumParameters() const;
  // The weights as a TorchScript-loadable archive (torch::save of the named parameters).
  void Save(const std::filesystem::path& path) const;
  void Load(const std::filesystem::path& path);  // InputError for a bad file

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Builds the problem for frames [begin, end) of `frames` (all of them when end <= begin).
// `parent_log_q` (same frames) gives G-bar_t and pi*; empty: inference only.
AdapterProblem MakeAdapterProblem(const std::vector<const FrameSlice*>& frames,
                                  const std::vector<std::vector<double>>& parent_log_q,
                                  const AdaptOptions& options);

}  // namespace grcpose
