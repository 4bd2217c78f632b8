#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "grcpose/io/bop.h"
#include "grcpose/nn/adapter.h"
#include "grcpose/track/tracker.h"

namespace grcpose::app {

// kAdapt: the posterior adapter's output after the bounded fusion (eq. A10) and the dense
// refinement; kAdaptRaw: the adapter's MAP row with its Lie update (no fusion, no refinement).
enum class OutputMode { kCausal, kSmooth, kViterbi, kAdapt, kAdaptRaw };

// Which frames use a given mask (--masks-mode); the others get masks the tracker predicts.
enum class MasksMode {
  kAuto,   // a frame with a mask file uses it; a frame without one gets a predicted mask
  kFirst,  // only the first frame's mask is used (as FoundationPose's register / track_one)
  kEvery,  // every frame must have a mask; a frame without one counts as "object not visible"
};

// What a frame whose inputs cannot be read does to the run (--on-bad-frame).
enum class BadFramePolicy {
  kSkip,  // warn, treat it as a frame without observation, write no row for it
  kFail,  // the run fails (exit 2), as any bad input
};

// A frame that was skipped (damaged or missing image, depth or mask; invalid camera).
struct BadFrame {
  int scene_id = 0, obj_id = 0, im_id = 0;
  std::string reason;  // "path: what is wrong"
};

// Everything `grcpose track` needs; filled by the CLI (and by the demo).
struct TrackJobOptions {
  std::filesystem::path dataset;  // BOP folder or YCBInEOAT sequence folder
  std::string split = "test";
  std::vector<std::string> scenes;  // ids, or "all"
  std::optional<int> obj_id;
  std::optional<std::filesystem::path> mesh;           // default: the dataset model (metric CAD)
  std::optional<std::filesystem::path> mesh_to_model;  // JSON similarity, x_model = s R x_mesh + t
  DepthKind depth = DepthKind::kMeasured;
  std::string depth_dir;  // default: "depth" (measured) / "depth_proxy" (proxy)
  std::optional<std::filesystem::path> masks_dir;              // {im:06d}_{obj:06d}.png
  std::optional<std::filesystem::path> features_dir;           // per-frame .npy descriptor maps
  std::optional<std::filesystem::path> template_features_dir;  // .npy maps of the template views
  OutputMode mode = OutputMode::kCausal;
  bool framewise = false;
  // Also write <out stem>_causal.csv, _smooth.csv and _viterbi.csv from the same run (one
  // causal pass; smoothing and Viterbi decode the stored candidate bank).
  bool all_modes = false;
  std::optional<double> object_diameter_m;  // RGB-only scale prior
  std::filesystem::path out;                // results CSV
  std::optional<std::filesystem::path> poses_dir, overlay_dir, diagnostics_json;
  MasksMode masks_mode = MasksMode::kAuto;
  // The masks the tracker used (given or predicted), {scene}_{obj}_{im}.png, 0/255.
  std::optional<std::filesystem::path> masks_out;
  // Object-model caches (ObjectModelOptions::cache_path), one file per mesh in this folder: a
  // second run loads the onboarded object and template bank instead of building them.
  std::optional<std::filesystem::path> model_cache_dir;
  int threads = 1;
  uint64_t seed = 0;
  TrackerOptions tracker;
  // Smoothed and Viterbi outputs: after Finish(), each visible frame whose pose is not the causal
  // (already refined) one is read again and its pose refined against it (tracker.refine options;
  // the mask the tracker used is kept per frame for this). Off, or refinement off: as decoded.
  bool refine_offline = true;
  // --adapt: the posterior adapter (nn/) runs on each track's stored bank after Finish()
  // (adaptations run one at a time, each on `threads` torch threads); needs a torch build.
  bool adapt = false;
  AdaptOptions adapt_options;
  // --bank-out: every track's stored bank in one file (nn/bank_io.h), for grcpose adapt.
  std::optional<std::filesystem::path> bank_out;
  BadFramePolicy on_bad_frame = BadFramePolicy::kSkip;
  // A track with more than this fraction of bad frames fails (InputError, exit 2).
  double max_bad_fraction = 0.25;
  bool progress = true;
};

struct TrackJobSummary {
  int tracks = 0, frames = 0;
  double seconds = 0;  // tracking time summed over frames
  std::vector<PoseEstimate> rows;
  std::vector<BadFrame> bad_frames;  // skipped frames, in (track, frame) order
};

// Runs every requested (scene, object) track, then writes the outputs, each file atomically:
// a track that fails (InputError for bad input) leaves no results, poses or overlays behind.
TrackJobSummary RunTrackJob(const TrackJobOptions& options);

}  // namespace grcpose::app
