#pragma once

// The posterior adapter (nn/) in the command line: after a track (grcpose track --adapt) and
// offline on stored banks (grcpose adapt --bank).

#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <utility>
#include <vector>

#include "grcpose/io/bop.h"
#include "grcpose/nn/adapter.h"
#include "grcpose/nn/bank_io.h"
#include "grcpose/track/tracker.h"

namespace grcpose::app {

// Adapter steps one track of `frames` frames plans (for the progress bar).
int PlannedAdaptSteps(const AdaptOptions& options, size_t frames);

// The adapted outputs of one track, per frame, in the onboarded object chart (cam_from_obj).
struct AdaptedOutputs {
  std::vector<std::pair<Sim3d, double>> released;  // eq. A10 fusion (pose, confidence)
  std::vector<std::pair<Sim3d, double>> raw;       // h*_t with its Lie update, no fusion
  std::vector<std::pair<Sim3d, double>> parent;    // G-bar_t as the protocol saw it
  std::vector<char> has_pose;
  nlohmann::json diagnostics;  // protocol, steps, timings, loss curve, per-frame o/tau/sigma
  double seconds = 0;          // training + inference
};

// Runs the protocol on a stored track. `has_pose[k]` false (skipped frames) gives no output.
// on_step() once per adapter step. Confidence: the row's confidence x sqrt(q_t(h*)), as the
// smoothed output's.
AdaptedOutputs AdaptTrack(const StoredTrack& track, const AdaptOptions& options,
                          const std::function<void()>& on_step);

// The track as a stored bank (for --bank-out and for AdaptTrack).
StoredTrack StoreTrack(SequenceResult seq, int scene_id, int obj_id, const std::vector<int>& im_ids,
                       const std::vector<char>& skipped, const Sim3d& model_from_obj);

// BOP row of a pose in the onboarded chart (scale dropped); nullopt for a non-finite pose.
std::optional<PoseEstimate> AdaptedRow(const StoredTrack& track, size_t k,
                                       const Sim3d& cam_from_obj, double confidence, double time_s);

struct AdaptJobOptions {
  std::filesystem::path bank;  // grcpose track --bank-out
  std::filesystem::path out;   // results CSV of the fused output; also <out>_parent, _raw
  std::optional<std::filesystem::path> diagnostics_json;
  AdaptOptions adapt;
  bool progress = true;
};
// grcpose adapt: every track of the bank file (one after the other). Returns tracks adapted.
int RunAdaptJob(const AdaptJobOptions& options);

}  // namespace grcpose::app

namespace CLI {
class App;
}
namespace grcpose::app {

// The --adapt-* flags shared by grcpose track and grcpose adapt. `steps` < 0 and `paper` are
// resolved by ResolveAdapterFlags (after parsing), which also sets the thread count.
struct AdapterFlags {
  AdaptOptions options;
  std::string protocol = "all", decode = "fb", release = "map";
  int steps = -1;
  bool paper = false;
};
void AddAdapterFlags(CLI::App& cmd, AdapterFlags& flags);
AdaptOptions ResolveAdapterFlags(const AdapterFlags& flags, int threads);

}  // namespace grcpose::app
