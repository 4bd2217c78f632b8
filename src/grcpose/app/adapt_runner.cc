#include "grcpose/app/adapt_runner.h"

#include <fmt/core.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include "grcpose/app/cli_common.h"
#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"

namespace grcpose::app {
namespace {

namespace fs = std::filesystem;

const char* ProtocolName(AdaptProtocol p) {
  switch (p) {
    case AdaptProtocol::kAllFrame:
      return "all";
    case AdaptProtocol::kPrefixCausal:
      return "causal";
    case AdaptProtocol::kCrossFit:
      return "crossfit";
  }
  return "?";
}

nlohmann::json FrameDiagnostics(const AdaptedFrame& f) {
  if (!f.has_pose) return {{"has_pose", false}};
  return {{"has_pose", true},
          {"parent_row", f.parent_index},
          {"map_row", f.map_index},
          {"release_row", f.release_index},
          {"posterior_mass", std::exp(f.log_q[f.map_index])},
          {"observability", f.observability},
          {"tau", f.tau},
          {"sigma_r", f.sigma_r},
          {"support_radius_rad", f.support_radius_rad},
          {"fusion_confidence", f.fusion_confidence},
          {"parent_supported", f.parent_supported}};
}

nlohmann::json ResultDiagnostics(const AdaptationResult& r, const AdaptOptions& options) {
  nlohmann::json frames = nlohmann::json::array();
  for (const AdaptedFrame& f : r.frames) frames.push_back(FrameDiagnostics(f));
  return {{"protocol", ProtocolName(options.protocol)},
          {"decode", options.decode == AdaptDecode::kViterbi ? "viterbi" : "forward-backward"},
          {"release", options.release == AdaptRelease::kAdaptedMap ? "map" : "parent"},
          {"trainings", r.trainings},
          {"steps_run", r.steps_run},
          {"steps_per_training", options.training.steps},
          {"window_frames", options.training.window_frames},
          {"window_rows", options.training.window_rows},
          {"patience", options.training.patience},
          {"threads", options.training.threads},
          {"parameters", r.parameters},
          {"seconds_training", r.seconds_training},
          {"seconds_inference", r.seconds_inference},
          {"loss_curve", r.loss_curve},
          {"frames", frames}};
}

// A released pose and its score: the row's confidence times the square root of the adapted
// posterior's mass on that row.
std::pair<Sim3d, double> Output(const Sim3d& cam_from_obj, const StoredTrack& track, size_t k,
                                const AdaptedFrame& f, int row) {
  const double mass = std::exp(f.log_q[row]);
  return {cam_from_obj, std::clamp(track.row_confidence[k][row] * std::sqrt(mass), 0.0, 1.0)};
}

}  // namespace

int PlannedAdaptSteps(const AdaptOptions& options, size_t frames) {
  const int steps = options.training.steps;
  switch (options.protocol) {
    case AdaptProtocol::kAllFrame:
      return steps;
    case AdaptProtocol::kCrossFit:
      return steps * std::min<int>(options.crossfit_folds, static_cast<int>(frames));
    case AdaptProtocol::kPrefixCausal:
      return steps * static_cast<int>(frames / options.causal_update_every);
  }
  return steps;
}

AdaptedOutputs AdaptTrack(const StoredTrack& track, const AdaptOptions& options,
                          const std::function<void()>& on_step) {
  const auto t0 = std::chrono::steady_clock::now();
  int reported = 0;
  const AdaptationResult r =
      AdaptSequence({&track.bank, track.smoothed_log_q}, options, [&](int done, int) {
        for (; reported < done; ++reported) on_step();
      });
  for (const int planned = PlannedAdaptSteps(options, track.bank.size()); reported < planned;
       ++reported) {
    on_step();  // early stopping: the bar still reaches its end
  }
  AdaptedOutputs out;
  const size_t n = track.bank.size();
  out.released.resize(n);
  out.raw.resize(n);
  out.parent.resize(n);
  out.has_pose.assign(n, 0);
  for (size_t k = 0; k < n; ++k) {
    const AdaptedFrame& f = r.frames[k];
    if (!track.has_pose[k] || !f.has_pose) continue;
    const Sim3d& cam_from_world = track.cam_from_world[k];
    out.released[k] =
        Output(FuseAdaptedPose(f, cam_from_world, options), track, k, f, f.release_index);
    out.raw[k] = Output(cam_from_world * f.world_from_obj_update, track, k, f, f.map_index);
    out.parent[k] = Output(cam_from_world * f.world_from_obj_parent, track, k, f, f.parent_index);
    out.has_pose[k] = 1;
  }
  out.diagnostics = ResultDiagnostics(r, options);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

StoredTrack StoreTrack(SequenceResult seq, int scene_id, int obj_id, const std::vector<int>& im_ids,
                       const std::vector<char>& skipped, const Sim3d& model_from_obj) {
  StoredTrack t;
  t.scene_id = scene_id;
  t.obj_id = obj_id;
  t.im_ids = im_ids;
  t.has_pose.resize(im_ids.size());
  for (size_t k = 0; k < im_ids.size(); ++k) t.has_pose[k] = seq.has_pose[k] && !skipped[k];
  t.bank = std::move(seq.bank);
  t.cam_from_world = std::move(seq.cam_from_world);
  t.smoothed_log_q = std::move(seq.smoothed_log_q);
  t.row_confidence = std::move(seq.row_confidence);
  t.model_from_obj = model_from_obj;
  return t;
}

std::optional<PoseEstimate> AdaptedRow(const StoredTrack& track, size_t k,
                                       const Sim3d& cam_from_obj, double confidence,
                                       double time_s) {
  const Sim3d cam_from_model = cam_from_obj * track.model_from_obj.Inverse();
  if (!cam_from_model.AllFinite()) return std::nullopt;
  PoseEstimate row;
  row.scene_id = track.scene_id;
  row.im_id = track.im_ids[k];
  row.obj_id = track.obj_id;
  row.score = std::clamp(confidence, 0.0, 1.0);
  row.cam_from_obj = Sim3d{cam_from_model.rotation, cam_from_model.translation, 1.0};
  row.time_s = time_s;
  return row;
}

int RunAdaptJob(const AdaptJobOptions& options) {
  if (const std::string e = options.adapt.Validate(); !e.empty()) throw OptionsError(e);
  RequireAdapter("grcpose adapt");
  const std::vector<StoredTrack> tracks = ReadBankFile(options.bank);
  size_t planned = 0;
  for (const StoredTrack& t : tracks) planned += PlannedAdaptSteps(options.adapt, t.bank.size());
  ProgressBar bar("adapt", planned);
  size_t done = 0;
  std::map<std::string, std::vector<PoseEstimate>> rows;
  nlohmann::json diagnostics = nlohmann::json::array();
  for (const StoredTrack& t : tracks) {
    const AdaptedOutputs out = AdaptTrack(t, options.adapt, [&] {
      if (options.progress) bar.Update(++done);
    });
    const double per_frame = out.seconds / std::max<size_t>(1, t.bank.size());
    for (size_t k = 0; k < t.bank.size(); ++k) {
      if (!out.has_pose[k]) continue;
      for (const auto& [name, pose] :
           {std::pair{"", &out.released[k]}, std::pair{"_raw", &out.raw[k]},
            std::pair{"_parent", &out.parent[k]}}) {
        const double time_s = std::string(name) == "_parent" ? 0.0 : per_frame;
        if (auto row = AdaptedRow(t, k, pose->first, pose->second, time_s))
          rows[name].push_back(*row);
      }
    }
    diagnostics.push_back(
        {{"scene_id", t.scene_id}, {"obj_id", t.obj_id}, {"adaptation", out.diagnostics}});
  }
  if (options.progress) bar.Finish();
  for (const auto& [name, r] : rows) {
    const fs::path path =
        name.empty() ? options.out
                     : options.out.parent_path() /
                           (options.out.stem().string() + name + options.out.extension().string());
    WriteResultsCsv(r, path);
  }
  if (options.diagnostics_json) WriteFileAtomically(*options.diagnostics_json, diagnostics.dump(1));
  return static_cast<int>(tracks.size());
}

}  // namespace grcpose::app

namespace grcpose::app {

void AddAdapterFlags(CLI::App& cmd, AdapterFlags& f) {
  AdapterTraining& t = f.options.training;
  cmd.add_option("--adapt-protocol", f.protocol,
                 "all (whole recording) | causal (prefix-causal: frame t sees frames 0..t) | "
                 "crossfit (each temporal chunk decoded by an adapter trained without it)")
      ->check(CLI::IsMember({"all", "causal", "crossfit"}))
      ->capture_default_str();
  cmd.add_option("--adapt-steps", f.steps,
                 "AdamW steps per adapter training (default 120; 600 with --adapt-paper)");
  cmd.add_option("--adapt-decode", f.decode, "fb (forward-backward) | viterbi")
      ->check(CLI::IsMember({"fb", "viterbi"}))
      ->capture_default_str();
  cmd.add_flag("--adapt-paper", f.paper,
               "The paper's configuration: 600 full-sequence steps, no early stopping");
  cmd.add_option("--adapt-window", t.window_frames,
                 "Frames per training step (consecutive, seeded start; 0 = whole sequence)")
      ->capture_default_str();
  cmd.add_option("--adapt-window-rows", t.window_rows,
                 "Size the training window in candidate rows instead: this many / K frames (at "
                 "least 8); 0 = --adapt-window frames")
      ->capture_default_str();
  cmd.add_option("--adapt-patience", t.patience,
                 "Stop when the lowest loss has not fallen by 0.1% for this many steps (0 = never)")
      ->capture_default_str();
  cmd.add_option("--adapt-seed", t.seed, "Seed of the adapter's initialisation and dropout")
      ->capture_default_str();
  cmd.add_option("--adapt-causal-every", f.options.causal_update_every,
                 "Prefix-causal: re-adapt after every N frames")
      ->capture_default_str();
  cmd.add_option("--adapt-folds", f.options.crossfit_folds, "Cross-fit: temporal chunks")
      ->capture_default_str();
  cmd.add_option("--adapt-release", f.release,
                 "The released pose starts from: map (the adapted posterior's MAP row, Algorithm "
                 "1 line 16) | parent (the geometric parent's, eq. A10 read literally); then "
                 "bounded fusion (and, with grcpose track, refinement)")
      ->check(CLI::IsMember({"map", "parent"}))
      ->capture_default_str();
  cmd.add_option("--adapt-min-support", f.options.min_support_radius_rad,
                 "Fusion: below this support radius eta_t (radians) the parent is kept")
      ->capture_default_str();
}

AdaptOptions ResolveAdapterFlags(const AdapterFlags& f, int threads) {
  AdaptOptions o = f.options;
  if (f.paper) {
    const AdapterTraining paper = PaperAdapterTraining();
    o.training.steps = paper.steps;
    o.training.window_frames = paper.window_frames;
    o.training.window_rows = paper.window_rows;
    o.training.patience = paper.patience;
  }
  if (f.steps >= 0) o.training.steps = f.steps;
  o.training.threads = std::max(1, threads);
  o.protocol = f.protocol == "causal"     ? AdaptProtocol::kPrefixCausal
               : f.protocol == "crossfit" ? AdaptProtocol::kCrossFit
                                          : AdaptProtocol::kAllFrame;
  o.decode = f.decode == "viterbi" ? AdaptDecode::kViterbi : AdaptDecode::kForwardBackward;
  o.release = f.release == "parent" ? AdaptRelease::kGeometricParent : AdaptRelease::kAdaptedMap;
  return o;
}

}  // namespace grcpose::app
