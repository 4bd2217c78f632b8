#pragma once

// Sequence-specific self-supervised adaptation (paper §3.4; Appendix A "Posterior adapter",
// "Sequence-Specific Self-Supervised Adaptation", "Bounded output fusion"; Algorithm 1 lines
// 12-15). A plain C++ interface: the network and its training live in posterior_adapter_torch.cc,
// the only translation unit that includes torch, built as a module that is loaded at run time
// (adapter_backend.h), so nothing else in the build links or loads torch.

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "grcpose/geometry/sim3.h"
#include "grcpose/track/temporal_filter.h"

namespace grcpose {

// Whether grcpose's libtorch module (libgrcpose_torch.so, nn/adapter_backend.h) can be loaded; it
// is loaded on the first call. Without it every function below that needs the network throws
// OptionsError naming the files tried and the build option (GRCPOSE_WITH_TORCH).
bool AdapterAvailable();
// Throws that OptionsError, prefixed with `who` (e.g. "--adapt"), when the module cannot be used.
void RequireAdapter(const std::string& who);

enum class AdaptProtocol {
  kAllFrame,      // adapt on the whole recording, decode it
  kPrefixCausal,  // the output of frame t uses only frames 0..t (online)
  kCrossFit,      // each temporal chunk is decoded by an adapter whose loss withheld it
};
enum class AdaptDecode { kForwardBackward, kViterbi };
// The pose the released output starts from: eq. A10's parent, which its fusion moves in rotation
// only (and which the tracker's dense refinement then refines, with `grcpose track --adapt`).
enum class AdaptRelease {
  // G-bar_t, the geometric parent's MAP row (eq. A10 read literally): the adapted posterior can
  // then move the output by no more than eta_t, a rotation near the parent.
  kGeometricParent,
  // G_{t,h*}, the adapted posterior's MAP row (Algorithm 1 line 16: G^par_t <- G_{t,h*}).
  kAdaptedMap,
};

// Training settings. The defaults are the shipped CPU configuration (chosen by measurement,
// docs/ARCHITECTURE.md §7); PaperAdapterTraining() is Appendix A's.
struct AdapterTraining {
  int steps = 120;              // AdamW steps (paper: 600 full-sequence steps)
  double learning_rate = 2e-4;  // paper
  double weight_decay = 1e-4;   // paper
  double gradient_clip = 1.0;   // paper (global norm)
  uint64_t seed = 41;           // paper
  double dropout = 0.05;        // paper
  // Frames per step: 0 = the whole sequence (paper); otherwise a window of this many
  // consecutive frames, its start drawn from the seed (the CPU default).
  int window_frames = 32;
  // When > 0, the window holds about this many candidate rows instead: window_rows / K frames
  // (at least 8), K the bank's largest frame, so that a step costs about as much at K = 128 as
  // at K = 64.
  int window_rows = 0;
  // Frames per step for a bank of at most max_k rows a frame (0 = the whole sequence).
  int FramesPerStep(int max_k) const {
    if (window_frames == 0 || window_rows <= 0 || max_k <= 0) return window_frames;
    return std::max(8, window_rows / max_k);
  }
  // Early stopping at a loss plateau: stop when the lowest loss has not fallen by
  // plateau_tolerance (relative) for `patience` steps; 0 = never (paper).
  int patience = 40;
  double plateau_tolerance = 1e-3;
  int threads = 1;  // torch intra-op threads (--threads)
  // Inference through oneDNN (libtorch's mkldnn_linear) rather than torch's modules on the BLAS:
  // the same network, values equal to float rounding, faster on CPUs newer than the BLAS.
  bool onednn_inference = true;
  std::string Validate() const;
};
AdapterTraining PaperAdapterTraining();

// Everything that fixes the adaptation of one recording.
struct AdaptOptions {
  AdapterTraining training;
  AdaptProtocol protocol = AdaptProtocol::kAllFrame;
  AdaptDecode decode = AdaptDecode::kForwardBackward;
  AdaptRelease release = AdaptRelease::kAdaptedMap;
  int causal_update_every = 20;      // prefix-causal: re-adapt after every N observed frames
  int crossfit_folds = 2;            // temporal cross-fit: contiguous chunks
  TemporalFilterOptions filter;      // the geometric parent's filter (its leak and jump are kept)
  double target_temperature = 0.01;  // pi* = softmax(-D / 0.01) (eq. A5)
  // Bounded output fusion (eq. A10): below this support radius eta_t the release's parent is
  // kept, and so it is when that parent is farther than parent_support_distance (D of eq. A5)
  // from every other retained candidate.
  double min_support_radius_rad = 0.0;
  double parent_support_distance = 0.1;
  std::string Validate() const;
};

// The adapter's inputs for one recording: the stored bank and the smoothed geometric parent.
struct AdaptationInput {
  const CandidateBank* bank = nullptr;
  std::vector<std::vector<double>> parent_log_q;  // smoothed log marginals per frame (FB)
};

// Per frame of the recording.
struct AdaptedFrame {
  bool has_pose = false;      // false for an empty frame
  int parent_index = -1;      // smoothed parent MAP row
  int map_index = -1;         // h*_t of the adapted decoding
  std::vector<double> log_q;  // the adapted posterior (decoded marginal, or filtered)
  double observability = 0, tau = 0, sigma_r = 0;  // o_t, tau_t, sigma_R,t
  Sim3d world_from_obj_parent;                     // G-bar_t
  Sim3d world_from_obj_map;                        // G_{t,h*} (no update)
  Sim3d world_from_obj_update;                     // G^upd_{t,h*}: the bounded Lie update applied
  // The release's parent (AdaptOptions::release): parent_index's or map_index's row.
  int release_index = -1;
  Sim3d world_from_obj_release;
  double support_radius_rad = 0;  // eta_t around the release's parent (pi*-weighted, eq. A10)
  double fusion_confidence = 0;   // iota_t
  bool parent_supported = false;  // the release's parent within the retained support
};

struct AdaptationResult {
  std::vector<AdaptedFrame> frames;
  std::vector<double> loss_curve;  // L_seq per training step (all trainings, in order)
  int trainings = 0;               // adapter trainings run (cross-fit: folds; causal: updates)
  int steps_run = 0;               // summed over trainings
  double seconds_training = 0, seconds_inference = 0;
  int64_t parameters = 0;
};

// Progress: (steps done, steps planned); may be called from the calling thread only.
using AdaptProgress = std::function<void(int, int)>;

// Runs the protocol on one recording. Throws InputError for an inconsistent input (sizes),
// OptionsError for invalid options or a build without torch.
AdaptationResult AdaptSequence(const AdaptationInput& input, const AdaptOptions& options,
                               const AdaptProgress& progress = {});

// The prefix-causal protocol over frames read one at a time: read_frame(t) returns frame t (or
// nullptr past the end) and is called in increasing t; emit(t, frame) is called once per frame
// before any frame after t is read. AdaptSequence uses it for kPrefixCausal.
using BankFrameReader = std::function<const FrameSlice*(size_t t)>;
using AdaptedFrameSink = std::function<void(size_t t, const AdaptedFrame& frame)>;
AdaptationResult AdaptPrefixCausal(const BankFrameReader& read_frame, const AdaptedFrameSink& emit,
                                   const AdaptOptions& options, const AdaptProgress& progress = {});

// The released pose of eq. A10 in the camera frame: the release's parent's translation and scale
// (world_from_obj_release), rotation fused towards the update inside the support radius; that
// parent itself when the support is insufficient (eta_t below the minimum, or the parent outside
// the retained support).
Sim3d FuseAdaptedPose(const AdaptedFrame& frame, const Sim3d& cam_from_world,
                      const AdaptOptions& options);

}  // namespace grcpose
