#include <fmt/core.h>

#include <chrono>

#include "grcpose/app/adapt_runner.h"
#include "grcpose/app/commands.h"
#include "grcpose/app/track_runner.h"
#include "grcpose/core/error.h"

namespace grcpose::app {

namespace {

// The command-line words the callback turns into TrackJobOptions enums.
struct TrackChoices {
  std::string depth = "measured";
  std::string mode = "causal";
  int top_k = 0;
  std::string refine_output;
  std::string masks_mode = "auto";
  std::string on_bad_frame = "skip";
  CLI::Option* mode_option = nullptr;  // --mode given explicitly (else --adapt picks adapt)
  AdapterFlags adapter;
};

// Dataset, scene, object, mesh, depth, mask and feature inputs.
void AddInputOptions(CLI::App* cmd, TrackJobOptions& options, TrackChoices& choices) {
  cmd->add_option("--dataset", options.dataset, "BOP dataset folder or YCBInEOAT sequence folder")
      ->required();
  cmd->add_option("--scene", options.scenes, "Scene id (repeatable) or 'all'")
      ->default_val(std::vector<std::string>{"all"});
  cmd->add_option("--split", options.split, "BOP split folder")->default_val("test");
  cmd->add_option("--obj-id", options.obj_id,
                  "Object id (default: every target object of the scene)");
  cmd->add_option("--mesh", options.mesh,
                  "Mesh the tracker uses (default: the dataset model = metric CAD); {obj_id} in "
                  "the path becomes the 6-digit object id");
  cmd->add_option("--mesh-to-model", options.mesh_to_model,
                  "JSON similarity {scale, rotation[9], translation_m[3]}: x_model = s R x_mesh + "
                  "t ({obj_id} as in --mesh)");
  cmd->add_option("--depth", choices.depth, "Scene geometry: measured | proxy | none")
      ->check(CLI::IsMember({"measured", "proxy", "none"}))
      ->default_val("measured");
  cmd->add_option("--depth-dir", options.depth_dir,
                  "Depth folder name (default depth, or depth_proxy)");
  cmd->add_option("--masks", options.masks_dir, "Mask folder with {im_id:06d}_{obj_id:06d}.png");
  cmd->add_option("--features-dir", options.features_dir,
                  "Per-frame .npy descriptor maps {im_id:06d}.npy");
  cmd->add_option("--template-features", options.template_features_dir,
                  ".npy descriptor maps of the template views {view:06d}.npy");
}

// Output mode and files (and the RGB-only scale prior).
void AddOutputOptions(CLI::App* cmd, TrackJobOptions& options, TrackChoices& choices) {
  choices.mode_option =
      cmd->add_option("--mode", choices.mode,
                      "Output: causal | smooth (forward-backward) | viterbi | adapt (posterior "
                      "adapter, fused and refined; the default with --adapt) | adapt_raw")
          ->check(CLI::IsMember({"causal", "smooth", "viterbi", "adapt", "adapt_raw"}))
          ->default_val("causal");
  cmd->add_flag("--adapt", options.adapt,
                "Sequence-specific self-supervised adaptation (paper §3.4) after tracking; writes "
                "<out>_adapt.csv too (needs a libtorch build)");
  AddAdapterFlags(*cmd, choices.adapter);
  cmd->add_option("--bank-out", options.bank_out,
                  "Write every track's stored candidate bank to this file (for grcpose adapt)");
  cmd->add_flag("--all-modes", options.all_modes,
                "Also write <out>_causal.csv, <out>_smooth.csv and <out>_viterbi.csv from one run "
                "(with --adapt also <out>_adapt_raw.csv)");
  cmd->add_flag("--framewise", options.framewise,
                "Per-frame estimates only (no temporal inference)");
  cmd->add_option("--object-diameter", options.object_diameter_m,
                  "RGB-only scale prior: object diameter in metres (default: the mesh's own size)");
  cmd->add_option("--out", options.out, "Results CSV (BOP format)")->required();
  cmd->add_option("--poses-dir", options.poses_dir,
                  "Write one 4x4 cam_from_model text file per frame");
  cmd->add_option("--overlay", options.overlay_dir, "Write overlay PNGs (3D box and axes)");
  cmd->add_option("--diagnostics", options.diagnostics_json, "Per-frame diagnostics JSON");
}

// Pool, memory, filter, threads and seed.
void AddTrackerOptions(CLI::App* cmd, TrackJobOptions& options, TrackChoices& choices) {
  cmd->add_option("--top-k", choices.top_k,
                  "Candidates kept per frame (default 64 generated mesh, 128 metric CAD)");
  cmd->add_option("--render-faces", options.tracker.frame.max_render_faces,
                  "Faces of the simplified mesh that mode refinement fits and masks are predicted "
                  "with")
      ->capture_default_str();
  cmd->add_option("--emission-faces", options.tracker.frame.max_emission_faces,
                  "Faces of the simplified mesh that emission renders (64 px crops)")
      ->capture_default_str();
  cmd->add_option("--emission-colour-weight", options.tracker.frame.emission.w_chroma,
                  "Weight of the chromaticity residual in the emission (meshes with colour)")
      ->capture_default_str();
  cmd->add_flag(
      "--no-memory", [&options](int64_t) { options.tracker.use_memory = false; },
      "Ablation: no posterior-gated surface memory");
  cmd->add_flag(
      "--no-centroid-motion",
      [&options](int64_t) { options.tracker.centroid_motion_fallback = false; },
      "Ablation: a frame whose motion edge is invalid moves H_prop not at all (instead of by the "
      "mask centroid's motion)");
  cmd->add_option("--coast-frames", options.tracker.coast_frames,
                  "Frames that do not see the object (and the one where it reappears) without a "
                  "motion edge move it by its last world velocity, for at most this many frames "
                  "(0 = it stays where it was last seen)")
      ->capture_default_str();
  cmd->add_flag(
      "--no-occlusion-hint",
      [&options](int64_t) { options.tracker.occlusion_hint.enabled = false; },
      "Ablation: without measured depth, a mask that shrinks inside the predicted silhouette is "
      "not read as partly occluded");
  cmd->add_option("--search-after-search", options.tracker.mask.search_after_search,
                  "First mask only: right after a frame whose mask came from the whole-image "
                  "search, an unsupported predicted mask is searched for again at once")
      ->capture_default_str();
  cmd->add_option("--near-search-radius", options.tracker.mask.near_search_radius,
                  "First mask only: an unsupported predicted mask is replaced by an "
                  "object-coloured blob within this many silhouette sizes of the last mask "
                  "(0 = no near search)")
      ->capture_default_str();
  cmd->add_option("--mask-prior-reach", options.tracker.mask.prior_reach_rel,
                  "First mask only: the previous mask guides the next one only within this many "
                  "silhouette sizes of the predicted silhouette (0 = all of it)")
      ->capture_default_str();
  cmd->add_option("--mask-min-support-depth", options.tracker.mask.min_support_measured_depth,
                  "First mask only: a predicted mask is reliable when at least this fraction of "
                  "the predicted silhouette agrees with measured depth (and colour)")
      ->capture_default_str();
  cmd->add_option("--mask-colour-match", options.tracker.mask.rendered_colour_match,
                  "First mask only, without measured depth: a pixel of the predicted silhouette "
                  "whose chromaticity is this close (L1) to the mesh's rendered colour is kept "
                  "in the mask (0 = off; needs a mesh with colour)")
      ->capture_default_str();
  cmd->add_option("--motion-unmasked-region", options.tracker.motion.unmasked_region_without_depth,
                  "First mask only, without depth: a frame without a mask tracks its motion on "
                  "the unmasked images inside the search region")
      ->capture_default_str();
  cmd->add_option("--trust-searched-masks", options.tracker.trust_searched_masks,
                  "First mask only: the refinements trust a mask found by the search as they "
                  "trust a reliable predicted one")
      ->capture_default_str();
  cmd->add_option("--hint-predicted-masks", options.tracker.occlusion_hint.on_predicted_masks,
                  "Read a mask the tracker predicted itself for occlusion too")
      ->capture_default_str();
  cmd->add_flag(
      "--no-hint-placement",
      [&options](int64_t) { options.tracker.occlusion_hint.move_track = false; },
      "Ablation: where the object reappears partly hidden, the propagated hypotheses are not "
      "moved to the placement of the predicted silhouette that holds the mask");
  cmd->add_option("--propagated", options.tracker.num_propagated,
                  "Previous high-posterior candidates moved into the next pool (H_prop; 0 = none)")
      ->capture_default_str();
  cmd->add_option("--sigma-r", options.tracker.filter.default_sigma_r,
                  "Rotation noise sigma_R of the transition kernel, radians")
      ->capture_default_str();
  cmd->add_option("--leak", options.tracker.filter.leak_nats,
                  "Leak state of the transition kernel, nats (inf = the paper's pure softmax)")
      ->capture_default_str();
  cmd->add_option("--jump", options.tracker.filter.jump_probability,
                  "Jump probability of the transition kernel (0 = the paper's kernel)")
      ->capture_default_str();
  cmd->add_option("--jump-lifted-factor", options.tracker.filter.lifted_edge_jump_factor,
                  "Jump probability factor after a motion edge lifted from the previous "
                  "estimate (RGB only; capped at 0.5)")
      ->capture_default_str();
  cmd->add_option("--unknown-motion-sigma", options.tracker.filter.unknown_motion_sigma_r,
                  "Rotation noise (radians) of the kernel across a frame whose motion could not "
                  "be estimated, with no motion assumed (0 = the paper's closed gate: such a "
                  "frame uses its emission only)")
      ->capture_default_str();
  cmd->add_option("--tau", options.tracker.filter.default_tau, "Emission temperature tau")
      ->capture_default_str();
  PoolScheduleOptions& pool = options.tracker.pool;
  cmd->add_option(
         "--full-pool-every", pool.full_pool_every,
         "A cost that follows difficulty: while the track is easy a frame runs the reduced "
         "pool (H_prop only, refined), the full pool at least every N frames (1 = every "
         "frame)")
      ->capture_default_str();
  cmd->add_option("--pool-min-mode-mass", pool.min_mode_mass,
                  "Reduced pool only when the last posterior has at least this mass on the MAP's "
                  "mode")
      ->capture_default_str();
  cmd->add_option("--pool-min-confidence", pool.min_confidence,
                  "Reduced pool only when the last MAP row's emission confidence is at least this "
                  "(and the reduced frame's best row's too, else it is run again in full)")
      ->capture_default_str();
  cmd->add_option("--threads", options.threads,
                  "Worker threads: whole tracks in parallel, the rest over each frame's candidates")
      ->default_val(1);
  cmd->add_option("--seed", options.seed, "Seed of every random choice")->default_val(0);
}

// The dense refinement stages.
void AddRefineOptions(CLI::App* cmd, TrackJobOptions& options, TrackChoices& choices) {
  cmd->add_option("--refine-iters", options.tracker.refine.refine.iterations,
                  "Dense refinement iterations per refined pose (0 disables every refinement "
                  "stage; paper settings 0/10/20/40/100)")
      ->capture_default_str();
  choices.refine_output = RefineOutputName(options.tracker.refine.output);
  cmd->add_option(
         "--refine-output", choices.refine_output,
         "Released causal pose: refined (the refined MAP) | fused (paper eq. A6: the MAP's "
         "translation and scale, rotation moved towards the refined one inside the "
         "trust region)")
      ->check(CLI::IsMember({"refined", "fused"}))
      ->capture_default_str();
  cmd->add_flag(
      "--no-refine-map", [&options](int64_t) { options.tracker.refine.map = false; },
      "Do not refine the causal MAP of each frame");
  cmd->add_flag(
      "--no-refine-feedback", [&options](int64_t) { options.tracker.refine.feed_back = false; },
      "The refined MAP is released but does not replace the MAP row in the next frame's "
      "H_prop and in the stored bank");
  cmd->add_option("--refine-candidates", options.tracker.refine.candidates,
                  "Candidates of highest emission refined before the filter (0 = none)")
      ->capture_default_str();
  cmd->add_option("--refine-modes", options.tracker.frame.refine_modes,
                  "Leading distinct poses of each frame refined densely and scored again before "
                  "the filter, against a given mask (0 = none)")
      ->capture_default_str();
  cmd->add_option("--refine-modes-predicted", options.tracker.frame.refine_modes_predicted,
                  "The same against a mask the tracker predicted and found reliable")
      ->capture_default_str();
  cmd->add_option("--refine-modes-rgb", options.tracker.frame.refine_modes_without_depth,
                  "Refine the leading modes also without depth (RGB only: silhouette and colour)")
      ->capture_default_str();
  cmd->add_option("--mode-views", options.tracker.frame.mode_refine_views,
                  "Mode refinement reads contour and surface points from sparse views of the "
                  "mesh, rendered once each, instead of rendering in its loop (true/false)")
      ->capture_default_str();
  cmd->add_option("--mode-views-count", options.tracker.frame.mode_views.num_views,
                  "Directions of those sparse views (Fibonacci sphere)")
      ->capture_default_str();
  cmd->add_option("--refine-prior-mode", options.tracker.frame.refine_prior_mode,
                  "Refine H_prop's leading pose (the track's MAP moved by dG) as one more mode "
                  "(true/false)")
      ->capture_default_str();
  cmd->add_option(
         "--refine-propagated", options.tracker.refine.propagated,
         "Leading H_prop candidates refined against the new frame before the pool (0 = none)")
      ->capture_default_str();
  cmd->add_flag(
      "--no-refine-offline", [&options](int64_t) { options.refine_offline = false; },
      "Smoothed / Viterbi outputs as decoded (default: frames whose pose differs from the "
      "causal one are read again and the pose refined)");
  cmd->add_option("--refine-min-visible-ratio", options.tracker.refine.min_visible_ratio,
                  "The mask enters a row's refinement only when mask pixels / its rendered "
                  "silhouette is at least this (occlusion; 0 = always)")
      ->capture_default_str();
  cmd->add_flag("--refine-proxy", options.tracker.refine.with_proxy_depth,
                "Also refine with --depth proxy (silhouette and colour only; off by default: it "
                "lowered ADD-S there)");
  cmd->add_flag(
      "--no-refine-color", [&options](int64_t) { options.tracker.refine.use_color = false; },
      "Refinement without the colour term");
}

// Missing masks, the model cache, the mask output and bad frames.
void AddMaskAndBadFrameOptions(CLI::App* cmd, TrackJobOptions& options, TrackChoices& choices) {
  cmd->add_option("--masks-mode", choices.masks_mode,
                  "auto: frames without a mask file get a mask predicted by the tracker | first: "
                  "use the first frame's mask only (as FoundationPose) | every: a missing mask "
                  "means 'object not visible'")
      ->check(CLI::IsMember({"auto", "first", "every"}))
      ->default_val("auto");
  cmd->add_option("--model-cache", options.model_cache_dir,
                  "Folder of object-model caches: the onboarded mesh and its template bank are "
                  "loaded from it on later runs (checked against the mesh bytes and options)");
  cmd->add_option("--masks-out", options.masks_out,
                  "Write the masks the tracker used (given or predicted), 0/255 PNG per frame");
  cmd->add_option("--on-bad-frame", choices.on_bad_frame,
                  "A frame whose image, depth, mask or camera cannot be read: skip (warn, no row "
                  "for it, tracked as a frame without observation) | fail (exit 2)")
      ->check(CLI::IsMember({"skip", "fail"}))
      ->default_val("skip");
  cmd->add_option("--max-bad-fraction", options.max_bad_fraction,
                  "A track with more than this fraction of bad frames fails (exit 2)")
      ->capture_default_str();
}

// The job the command line describes: the parsed options with the choices resolved.
TrackJobOptions ResolveChoices(const TrackJobOptions& options, const TrackChoices& choices) {
  TrackJobOptions job = options;
  job.depth = choices.depth == "measured" ? DepthKind::kMeasured
              : choices.depth == "proxy"  ? DepthKind::kProxy
                                          : DepthKind::kNone;
  job.mode = choices.mode == "causal"    ? OutputMode::kCausal
             : choices.mode == "smooth"  ? OutputMode::kSmooth
             : choices.mode == "viterbi" ? OutputMode::kViterbi
             : choices.mode == "adapt"   ? OutputMode::kAdapt
                                         : OutputMode::kAdaptRaw;
  if (job.adapt && choices.mode_option->count() == 0) job.mode = OutputMode::kAdapt;
  job.adapt_options = ResolveAdapterFlags(choices.adapter, job.threads);
  // Paper: K = 64 with a generated mesh, 128 with metric CAD.
  job.tracker.frame.top_k = choices.top_k > 0 ? choices.top_k : (job.mesh ? 64 : 128);
  job.masks_mode = choices.masks_mode == "first"   ? MasksMode::kFirst
                   : choices.masks_mode == "every" ? MasksMode::kEvery
                                                   : MasksMode::kAuto;
  job.on_bad_frame = choices.on_bad_frame == "fail" ? BadFramePolicy::kFail : BadFramePolicy::kSkip;
  job.tracker.refine.output =
      choices.refine_output == "fused" ? RefineOutput::kFused : RefineOutput::kRefined;
  return job;
}

// The bad frames and the speed of a finished job (`wall_s`: the job's wall time, loading and
// writing included; TrackJobSummary::seconds sums the tracks' own times, which run in parallel).
void PrintSummary(const TrackJobSummary& s, const TrackJobOptions& job, double wall_s) {
  if (!s.bad_frames.empty()) {
    fmt::print(stderr, "grcpose: warning: skipped {} bad frame(s) of {} (no result rows for them):",
               s.bad_frames.size(), s.frames);
    for (const BadFrame& b : s.bad_frames) {
      fmt::print(stderr, " {}/{}/{}", b.scene_id, b.obj_id, b.im_id);
    }
    fmt::print(stderr, " (scene/object/im_id)\n");
  }
  fmt::print(
      "tracked {} track(s), {} frames in {:.1f} s wall ({:.1f} frames/s; {:.1f} s of tracking "
      "summed over the tracks); results: {}\n",
      s.tracks, s.frames, wall_s, wall_s > 0 ? s.frames / wall_s : 0.0, s.seconds,
      job.out.string());
}

}  // namespace

void AddTrackCommand(CLI::App& app) {
  auto options = std::make_shared<TrackJobOptions>();
  auto choices = std::make_shared<TrackChoices>();
  CLI::App* cmd = app.add_subcommand("track", "Track objects through a BOP or YCBInEOAT sequence");
  AddInputOptions(cmd, *options, *choices);
  AddOutputOptions(cmd, *options, *choices);
  AddTrackerOptions(cmd, *options, *choices);
  AddRefineOptions(cmd, *options, *choices);
  AddMaskAndBadFrameOptions(cmd, *options, *choices);
  cmd->callback([options, choices] {
    const TrackJobOptions job = ResolveChoices(*options, *choices);
    const auto start = std::chrono::steady_clock::now();
    const TrackJobSummary summary = RunTrackJob(job);
    PrintSummary(summary, job,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  });
}

}  // namespace grcpose::app
