#include "grcpose/app/track_runner.h"

#include <fmt/core.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "grcpose/app/adapt_runner.h"
#include "grcpose/app/cli_common.h"
#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/core/parallel.h"
#include "grcpose/core/rng.h"
#include "grcpose/features/descriptor.h"
#include "grcpose/features/template_bank.h"
#include "grcpose/io/image_io.h"
#include "grcpose/io/ycbineoat.h"
#include "grcpose/mesh/onboarding.h"
#include "grcpose/track/depth_scale.h"

namespace grcpose::app {
namespace {

namespace fs = std::filesystem;

// results.csv -> results_<mode>.csv (the --all-modes outputs).
fs::path ModeOutputPath(const fs::path& out, const std::string& mode) {
  return out.parent_path() / (out.stem().string() + "_" + mode + out.extension().string());
}

// "{obj_id}" in a path becomes the six-digit object id (one mesh per object of a dataset).
fs::path WithObjectId(const fs::path& pattern, int obj_id) {
  std::string text = pattern.string();
  const std::string key = "{obj_id}";
  for (size_t at = text.find(key); at != std::string::npos; at = text.find(key, at)) {
    text.replace(at, key.size(), fmt::format("{:06d}", obj_id));
  }
  return text;
}

// One video of one object, with a loader per frame (files are read only when tracked).
struct TrackSource {
  int scene_id = 0, obj_id = 0;
  std::vector<int> im_ids;
  std::function<FrameInput(size_t k)> load;
  std::function<bool(size_t k)> has_mask;  // a mask file exists for frame k
  fs::path mesh_path;
  Sim3d model_from_mesh;   // x_model (metres) = s R x_mesh + t
  bool metric_cad = true;  // the mesh is the dataset's metric model
};

std::string Frame6(int v) { return fmt::format("{:06d}", v); }

// The mask of frame k as --masks-mode says: an empty Mat asks the tracker to predict it; with
// kEvery a missing file is an all-zero mask ("object not visible").
cv::Mat LoadMask(const std::optional<fs::path>& path, size_t k, MasksMode mode, cv::Size size) {
  if (mode == MasksMode::kFirst && k > 0) return {};
  if (!path || !fs::exists(*path)) {
    return mode == MasksMode::kEvery ? cv::Mat::zeros(size, CV_8U) : cv::Mat();
  }
  return ReadMaskImage(*path, size);
}

std::vector<int> ParseScenes(const std::vector<std::string>& scenes, const BopPaths& paths) {
  std::set<int> ids;
  for (const std::string& s : scenes) {
    if (s == "all") {
      for (const int id : paths.SceneIds()) ids.insert(id);
      continue;
    }
    try {
      size_t used = 0;
      const int id = std::stoi(s, &used);
      if (used != s.size() || id < 0) throw std::invalid_argument(s);
      ids.insert(id);
    } catch (const std::exception&) {
      throw InputError(paths.root, "--scene must be an integer id or 'all', got '" + s + "'");
    }
  }
  if (ids.empty()) throw InputError(paths.root / paths.split, "no scenes to track");
  return {ids.begin(), ids.end()};
}

std::vector<TrackSource> BopSources(const TrackJobOptions& options) {
  BopPaths paths{options.dataset, options.split};
  if (!fs::is_directory(paths.root / paths.split)) {
    throw InputError(paths.root / paths.split,
                     "not a BOP split folder (expected <dataset>/" + paths.split + "/<scene>/)");
  }
  std::vector<TestTarget> targets;
  if (fs::exists(paths.TestTargetsPath())) targets = ReadTestTargets(paths.TestTargetsPath());
  std::vector<TrackSource> sources;
  for (const int scene_id : ParseScenes(options.scenes, paths)) {
    const fs::path scene_dir = paths.SceneDir(scene_id);
    if (!fs::is_directory(scene_dir)) throw InputError(scene_dir, "scene folder not found");
    // A frame whose camera entry is invalid is kept in the sequence: reading it fails (and it
    // is skipped or fails the run, as --on-bad-frame says), not the whole scene.
    auto invalid_cameras = std::make_shared<std::map<int, std::string>>();
    auto cameras = std::make_shared<SceneCameras>(
        ReadSceneCamera(scene_dir / "scene_camera.json", invalid_cameras.get()));
    if (cameras->empty()) throw InputError(scene_dir / "scene_camera.json", "no valid frames");
    auto gt = std::make_shared<SceneGt>();
    if (fs::exists(scene_dir / "scene_gt.json"))
      *gt = ReadSceneGt(scene_dir / "scene_gt.json");
    else if (!options.masks_dir) {
      throw InputError(scene_dir / "scene_gt.json",
                       "missing: needed to find mask_visib instances (or give --masks)");
    }
    std::vector<int> obj_ids;
    if (options.obj_id) {
      obj_ids.push_back(*options.obj_id);
    } else {
      std::set<int> ids;
      for (const TestTarget& t : targets) {
        if (t.scene_id == scene_id) ids.insert(t.obj_id);
      }
      if (ids.empty()) {
        for (const auto& [im, instances] : *gt) {
          for (const BopGtInstance& g : instances) ids.insert(g.obj_id);
        }
      }
      obj_ids.assign(ids.begin(), ids.end());
    }
    if (obj_ids.empty()) throw InputError(scene_dir, "no object to track (give --obj-id)");
    std::set<int> all_im_ids;
    for (const auto& [im, cam] : *cameras) all_im_ids.insert(im);
    for (const auto& [im, why] : *invalid_cameras) all_im_ids.insert(im);
    const std::vector<int> im_ids(all_im_ids.begin(), all_im_ids.end());

    for (const int obj_id : obj_ids) {
      TrackSource src;
      src.scene_id = scene_id;
      src.obj_id = obj_id;
      src.im_ids = im_ids;
      if (options.mesh) {
        src.mesh_path = WithObjectId(*options.mesh, obj_id);
        src.metric_cad = false;
        src.model_from_mesh = options.mesh_to_model
                                  ? ReadSimilarityJson(WithObjectId(*options.mesh_to_model, obj_id))
                                  : Sim3d::Identity();
      } else {
        src.mesh_path = paths.ModelPath(obj_id);
        src.model_from_mesh.scale = 0.001;  // BOP models are in millimetres
        src.metric_cad = true;
      }
      const DepthKind depth = options.depth;
      const std::string depth_dir = !options.depth_dir.empty()
                                        ? options.depth_dir
                                        : (depth == DepthKind::kProxy ? "depth_proxy" : "depth");
      const auto masks_dir = options.masks_dir;
      const MasksMode masks_mode = options.masks_mode;
      auto mask_path = [=](size_t k) -> std::optional<fs::path> {
        const int im = im_ids[k];
        if (masks_dir) return *masks_dir / (Frame6(im) + "_" + Frame6(obj_id) + ".png");
        const auto it = gt->find(im);
        if (it == gt->end()) return std::nullopt;
        for (size_t g = 0; g < it->second.size(); ++g) {
          if (it->second[g].obj_id == obj_id) {
            return paths.MaskVisibPath(scene_id, im, static_cast<int>(g));
          }
        }
        return std::nullopt;
      };
      src.has_mask = [=](size_t k) {
        const auto p = mask_path(k);
        return p && fs::exists(*p);
      };
      src.load = [=](size_t k) {
        const int im = im_ids[k];
        if (const auto bad = invalid_cameras->find(im); bad != invalid_cameras->end()) {
          throw InputError(scene_dir / "scene_camera.json", bad->second);
        }
        const BopCamera& cam = cameras->at(im);
        FrameInput f;
        f.frame_index = im;
        f.bgr = ReadColorImage(paths.RgbPath(scene_id, im));
        const cv::Size size = f.bgr.size();
        f.camera = PinholeCamera::FromK(cam.K, size.width, size.height);
        if (const std::string e = f.camera.Validate(); !e.empty()) {
          throw InputError(scene_dir / "scene_camera.json",
                           "im_id " + std::to_string(im) + ": " + e);
        }
        f.cam_from_world = cam.cam_from_world.value_or(Sim3d::Identity());
        f.mask = LoadMask(mask_path(k), k, masks_mode, size);
        if (depth != DepthKind::kNone) {
          const fs::path p = paths.DepthPath(scene_id, im, depth_dir);
          if (!fs::exists(p))
            throw InputError(p, "depth image not found (see --depth / --depth-dir)");
          f.depth = ReadDepthImage(p, cam.depth_scale, size);
          f.depth_kind = depth;
        }
        return f;
      };
      sources.push_back(std::move(src));
    }
  }
  return sources;
}

std::vector<TrackSource> YcbSources(const TrackJobOptions& options) {
  auto seq = std::make_shared<YcbInEoatSequence>(OpenYcbInEoat(options.dataset));
  if (!options.mesh) throw InputError(options.dataset, "a YCBInEOAT sequence needs --mesh");
  TrackSource src;
  src.scene_id = 0;
  src.obj_id = options.obj_id.value_or(1);
  for (size_t i = 0; i < seq->frame_ids.size(); ++i) src.im_ids.push_back(static_cast<int>(i));
  src.mesh_path = *options.mesh;
  src.metric_cad = !options.mesh_to_model;
  src.model_from_mesh =
      options.mesh_to_model ? ReadSimilarityJson(*options.mesh_to_model) : Sim3d::Identity();
  const DepthKind depth = options.depth;
  const MasksMode masks_mode = options.masks_mode;
  src.has_mask = [seq](size_t k) { return fs::exists(seq->MaskPath(k)); };
  src.load = [seq, depth, masks_mode](size_t k) {
    FrameInput f;
    f.frame_index = static_cast<int>(k);
    f.bgr = ReadColorImage(seq->RgbPath(k));
    const cv::Size size = f.bgr.size();
    f.camera = PinholeCamera::FromK(seq->K, size.width, size.height);
    if (const std::string e = f.camera.Validate(); !e.empty()) {
      throw InputError(seq->root / "cam_K.txt", e);
    }
    f.mask = LoadMask(seq->MaskPath(k), k, masks_mode, size);
    if (depth != DepthKind::kNone && fs::exists(seq->DepthPath(k))) {
      f.depth = ReadDepthImage(seq->DepthPath(k), 1.0, size);
      f.depth_kind = depth;
    }
    return f;
  };
  return {src};
}

void DrawOverlay(cv::Mat& bgr, const PinholeCamera& camera, const Sim3d& cam_from_obj,
                 const Eigen::AlignedBox3d& box, double diameter, double confidence) {
  auto project = [&](const Vec3& p_obj) -> std::optional<cv::Point> {
    const auto uv = camera.Project(cam_from_obj * p_obj);
    if (!uv || !uv->allFinite() || std::abs(uv->x()) > 1e5 || std::abs(uv->y()) > 1e5)
      return std::nullopt;
    return cv::Point(static_cast<int>(std::lround(uv->x() - 0.5)),
                     static_cast<int>(std::lround(uv->y() - 0.5)));
  };
  const cv::Scalar box_colour = confidence > 0.3 ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 140, 255);
  Vec3 corners[8];
  for (int c = 0; c < 8; ++c) {
    corners[c] =
        Vec3((c & 1) ? box.max().x() : box.min().x(), (c & 2) ? box.max().y() : box.min().y(),
             (c & 4) ? box.max().z() : box.min().z());
  }
  for (int a = 0; a < 8; ++a) {
    for (int b = a + 1; b < 8; ++b) {
      const int diff = a ^ b;
      if (diff != 1 && diff != 2 && diff != 4) continue;
      const auto pa = project(corners[a]), pb = project(corners[b]);
      if (pa && pb) cv::line(bgr, *pa, *pb, box_colour, 1, cv::LINE_AA);
    }
  }
  const Vec3 centre = box.center();
  const auto o = project(centre);
  const cv::Scalar axis_colour[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 255, 0),
                                     cv::Scalar(255, 0, 0)};
  for (int k = 0; k < 3; ++k) {
    const auto e = project(centre + 0.5 * diameter * Vec3::Unit(k));
    if (o && e) cv::line(bgr, *o, *e, axis_colour[k], 2, cv::LINE_AA);
  }
  cv::putText(bgr, fmt::format("conf {:.2f}", confidence), cv::Point(8, 20),
              cv::FONT_HERSHEY_SIMPLEX, 0.5, box_colour, 1, cv::LINE_AA);
}

nlohmann::json DiagnosticsJson(const StepResult& s) {
  const FrameDiagnostics& d = s.diagnostics;
  return {{"im_id", s.frame_index},
          {"visible", s.visible},
          {"confidence", s.confidence},
          {"candidates",
           {{"retrieval", d.num_retrieval},
            {"pnp", d.num_pnp},
            {"sim3", d.num_sim3},
            {"propagated", d.num_propagated},
            {"after_nms", d.num_after_nms},
            {"modes_refined", d.modes_refined},
            {"modes_accepted", d.modes_accepted},
            {"solver_proj", d.num_proj_solved},
            {"solver_sim", d.num_sim_solved},
            {"descriptor_matches", d.descriptor_matches},
            {"pnp_inliers", d.pnp_inliers},
            {"sim3_inliers", d.sim3_inliers}}},
          {"retained_k", d.retained_k},
          {"best_residual_rel", d.best_residual_rel},
          {"selected_residual_rel", d.selected_residual_rel},
          {"inlier_at_0.1d", d.inlier_at_01d},
          {"duplicate_assignment_rate", d.duplicate_assignment_rate},
          {"residual_3d_rel", d.residual_3d_rel},
          {"effective_support", s.effective_support},
          {"posterior_mass", s.posterior_mass},
          {"mode_mass", s.mode_mass},
          {"map_emission_confidence", s.map_emission_confidence},
          {"reset", s.reset},
          {"pool", PoolKindName(s.pool)},
          {"pool_fallback", s.pool_fallback},
          {"mask",
           {{"source", MaskSourceName(s.mask_source)},
            {"reliable", s.mask_reliable},
            {"support", s.mask_support},
            {"occlusion_hint", s.occlusion_hint},
            {"hint_shift_px", {s.hint_shift_px.x, s.hint_shift_px.y}}}},
          {"motion",
           {{"method", MotionMethodName(s.motion.method)},
            {"quality", s.motion.edge.quality},
            {"inliers", s.motion.num_inliers},
            {"lifted_from_estimate", s.motion.edge.lifted_from_estimate},
            {"coasting", s.coasting},
            {"message", s.motion.message},
            {"rotation_log",
             {So3Log(s.motion.edge.rotation).x(), So3Log(s.motion.edge.rotation).y(),
              So3Log(s.motion.edge.rotation).z()}},
            {"translation_m",
             {s.motion.edge.translation.x(), s.motion.edge.translation.y(),
              s.motion.edge.translation.z()}}}},
          {"refine",
           {{"ran", s.refine.ran},
            {"loss_before", s.refine.loss_before},
            {"loss_after", s.refine.loss_after},
            {"iterations", s.refine.iterations},
            {"renders", s.refine.renders},
            {"accepted", s.refine.accepted},
            {"message", s.refine.message},
            {"support_radius_rad", s.refine.support_radius_rad},
            {"fusion_confidence", s.refine.fusion_confidence},
            {"fusion_weight", s.refine.fusion_weight},
            {"rotation_change_rad", s.refine.rotation_change_rad},
            {"translation_change_m", s.refine.translation_change_m},
            {"scale_change", s.refine.scale_change},
            {"candidates_refined", s.refine.candidates_refined},
            {"candidates_accepted", s.refine.candidates_accepted},
            {"propagated_refined", s.refine.propagated_refined},
            {"propagated_accepted", s.refine.propagated_accepted}}},
          {"ms",
           {{"descriptors", s.ms_descriptors},
            {"motion", s.ms_motion},
            {"refine", d.ms_refine},
            {"dense_refine", s.ms_refine},
            {"observation", d.ms_observation},
            {"retrieval", d.ms_retrieval},
            {"frame_setup", d.ms_frame_setup},
            {"geometric", d.ms_geometric},
            {"pool", d.ms_pool},
            {"parents", d.ms_parents},
            {"refine_modes", d.ms_refine_modes},
            {"dedup", d.ms_dedup},
            {"evidence", d.ms_evidence},
            {"matching", d.ms_matching},
            {"solving", d.ms_solving},
            {"emission", d.ms_emission},
            {"filter", s.ms_filter},
            {"memory", s.ms_memory},
            {"mask", s.ms_mask},
            {"total", 1000.0 * s.seconds}}}};
}

// What --poses-dir and --overlay need of one frame; written only after every track succeeded.
struct FrameOutput {
  size_t k = 0;
  PinholeCamera camera;
  Sim3d cam_from_obj;  // in the onboarded object chart (for the overlay)
  double confidence = 0;
  Sim3d cam_from_model;
};

struct TrackOutput {
  std::vector<PoseEstimate> rows;
  std::vector<FrameOutput> frame_outputs;
  Eigen::AlignedBox3d bbox;
  double diameter_m = 0;
  std::map<OutputMode, std::vector<PoseEstimate>> mode_rows;  // with all_modes only
  nlohmann::json diagnostics = nlohmann::json::array();
  std::vector<BadFrame> bad_frames;
  double seconds = 0;
  int frames = 0;
  nlohmann::json adaptation;          // --adapt: AdaptedOutputs::diagnostics
  std::optional<StoredTrack> stored;  // --bank-out
};

// --adapt: the adapted modes of one track from its stored bank; returns the adaptation's
// seconds per frame.
double AddAdaptedModes(const StoredTrack& stored, const TrackJobOptions& options,
                       const TrackerOptions& tracker, const std::function<void()>& on_step,
                       std::map<OutputMode, std::vector<std::pair<Sim3d, double>>>& mode_poses,
                       std::map<OutputMode, std::vector<char>>& mode_has_pose, TrackOutput& out) {
  // The parent's filter as this lane derived it (leak, jump), so that the untrained adapter
  // decodes exactly the parent's posterior; the lane's fusion minimum.
  AdaptOptions adapt = options.adapt_options;
  adapt.filter = tracker.filter;
  adapt.min_support_radius_rad =
      std::max(adapt.min_support_radius_rad, tracker.refine.min_support_radius_rad);
  AdaptedOutputs adapted = AdaptTrack(stored, adapt, on_step);
  mode_poses[OutputMode::kAdapt] = std::move(adapted.released);
  mode_poses[OutputMode::kAdaptRaw] = std::move(adapted.raw);
  mode_has_pose[OutputMode::kAdapt] = adapted.has_pose;
  mode_has_pose[OutputMode::kAdaptRaw] = std::move(adapted.has_pose);
  out.adaptation = std::move(adapted.diagnostics);
  return adapted.seconds / std::max<size_t>(1, stored.bank.size());
}

// Frame k of a track, or nullopt when its inputs cannot be read or are invalid and the policy
// is to skip (the frame is then recorded in `bad_frames` and reported through `on_bad_frame`).
std::optional<FrameInput> ReadFrame(const TrackJobOptions& options, const TrackSource& src,
                                    size_t k, std::vector<BadFrame>& bad_frames,
                                    const std::function<void(const BadFrame&)>& on_bad_frame) {
  std::string reason;
  try {
    FrameInput frame = src.load(k);
    const std::string why = ValidateFrame(frame);
    if (why.empty()) return frame;
    throw InputError(fmt::format("scene {} im_id {}", src.scene_id, src.im_ids[k]), why);
  } catch (const InputError& e) {
    if (options.on_bad_frame == BadFramePolicy::kFail) throw;
    reason = e.what();
  } catch (const std::bad_alloc&) {
    if (options.on_bad_frame == BadFramePolicy::kFail) throw;
    reason = fmt::format("im_id {}: out of memory while reading the frame", src.im_ids[k]);
  }
  bad_frames.push_back({src.scene_id, src.obj_id, src.im_ids[k], reason});
  on_bad_frame(bad_frames.back());
  // Too many bad frames: the input is broken, not a frame of it.
  const size_t limit = static_cast<size_t>(options.max_bad_fraction * src.im_ids.size());
  if (bad_frames.size() > limit) {
    throw InputError(options.dataset,
                     fmt::format("scene {} object {}: more than {:.0f}% of the {} frames are bad "
                                 "(--max-bad-fraction {}); last: {}",
                                 src.scene_id, src.obj_id, 100 * options.max_bad_fraction,
                                 src.im_ids.size(), options.max_bad_fraction, reason));
  }
  return std::nullopt;
}

// {scene}_{obj}_{im}<ext>: the per-frame output files (poses, overlays, masks).
std::string FrameFileName(const TrackSource& src, size_t k, const std::string& ext) {
  return Frame6(src.scene_id) + "_" + Frame6(src.obj_id) + "_" + Frame6(src.im_ids[k]) + ext;
}

// One line per track that does not have a mask on every frame: what the tracker will do.
void WarnAboutMissingMasks(const TrackJobOptions& options, const TrackSource& src) {
  size_t with_mask = 0;
  for (size_t k = 0; k < src.im_ids.size(); ++k) with_mask += src.has_mask(k) ? 1 : 0;
  const size_t n = src.im_ids.size();
  const std::string track = fmt::format("scene {} object {}", src.scene_id, src.obj_id);
  if (options.masks_mode == MasksMode::kFirst) {
    fmt::print(stderr,
               "grcpose: warning: {}: --masks-mode first: the first frame's mask only ({}); the "
               "other {} frames get masks predicted by the tracker\n",
               track, src.has_mask(0) ? "present" : "MISSING", n - 1);
  } else if (with_mask < n && options.masks_mode == MasksMode::kAuto) {
    fmt::print(
        stderr,
        "grcpose: warning: {}: {} of {} frames have a mask; the other {} get masks predicted "
        "by the tracker (--masks-mode)\n",
        track, with_mask, n, n - with_mask);
  } else if (with_mask < n) {
    fmt::print(stderr,
               "grcpose: warning: {}: {} of {} frames have a mask; --masks-mode every: the others "
               "count as 'object not visible'\n",
               track, with_mask, n);
  }
}

// Proxy depth (a reconstruction of unknown global scale) with a known metric mesh scale (metric
// CAD, or --mesh-to-model): per frame, the depth-units-per-metre ratio that makes a pose metric
// (ProxyDepthScale, issue 14 item 4); 1 everywhere otherwise. A causal output uses the frames up
// to its own, an offline one the whole sequence.
std::vector<double> DepthUnitsPerMetre(const TrackJobOptions& options, const TrackSource& src,
                                       const ObjectModel& model,
                                       const std::vector<std::pair<Sim3d, double>>& poses,
                                       const std::vector<char>& has_pose, bool causal) {
  std::vector<double> ratios(poses.size(), 1.0);
  if (options.depth != DepthKind::kProxy || (!src.metric_cad && !options.mesh_to_model))
    return ratios;
  auto depth_units_pose = [&](size_t k) {
    return poses[k].first * model.model_from_obj().Inverse();
  };
  ProxyDepthScale scale;
  if (!causal) {
    for (size_t k = 0; k < poses.size(); ++k)
      if (has_pose[k]) scale.Observe(depth_units_pose(k), poses[k].second);
  }
  for (size_t k = 0; k < poses.size(); ++k) {
    if (!has_pose[k]) continue;
    if (causal) scale.Observe(depth_units_pose(k), poses[k].second);
    ratios[k] = scale.FrameRatio(depth_units_pose(k));
  }
  return ratios;
}

// Proxy depth cannot give a generated mesh a metric scale: without --mesh-to-model the poses keep
// the scale of the depth reconstruction.
void WarnAboutProxyScale(const TrackJobOptions& options, const TrackSource& src) {
  if (options.depth != DepthKind::kProxy || src.metric_cad || options.mesh_to_model) return;
  fmt::print(stderr,
             "grcpose: warning: scene {} object {}: proxy depth and a generated mesh without "
             "--mesh-to-model: translations are in the units of the depth reconstruction, not "
             "metres (give the mesh's metric scale to get metric poses)\n",
             src.scene_id, src.obj_id);
}

// The object model of a track (onboarding, template bank, extractor; from the cache when one
// is given).
std::shared_ptr<const ObjectModel> LoadObjectModel(const TrackJobOptions& options,
                                                   const TrackSource& src) {
  ObjectModelOptions model_options;
  model_options.kind = src.metric_cad ? MeshKind::kMetricCad : MeshKind::kGenerated;
  model_options.model_from_mesh = src.model_from_mesh;
  if (options.depth == DepthKind::kNone)
    model_options.object_diameter_m = options.object_diameter_m;
  model_options.features_dir = options.features_dir;
  model_options.template_features_dir = options.template_features_dir;
  if (options.features_dir && !options.template_features_dir) {
    throw InputError(*options.features_dir,
                     "--features-dir needs --template-features for the template views");
  }
  model_options.descriptor_threads = options.tracker.frame.num_threads;
  model_options.seed = options.seed;
  if (options.model_cache_dir) {
    // Named by the mesh and a hash of its absolute path; the key inside checks bytes and options.
    const fs::path mesh = fs::absolute(src.mesh_path);
    model_options.cache_path =
        *options.model_cache_dir /
        fmt::format("{}-{:016x}.grcpose-model", mesh.stem().string(), HashPurpose(mesh.string()));
  }
  return ObjectModel::FromMesh(src.mesh_path, model_options);
}

// The mask the tracker refined a frame against (its bounding-box crop), for the offline
// refinement.
struct KeptMask {
  cv::Rect box;
  cv::Mat crop;
  bool usable = false;
};

using PoseAndScore = std::pair<Sim3d, double>;

// Per frame of a track: what the causal (or framewise) pass produced.
struct TrackedFrames {
  explicit TrackedFrames(size_t n, bool keep_masks)
      : seconds(n, 0.0),
        poses(n),
        has_pose(n, 0),
        cameras(n),
        skipped(n, 0),
        visible(n, 0),
        kept_masks(keep_masks ? n : 0) {}
  std::vector<double> seconds;
  std::vector<PoseAndScore> poses;
  std::vector<char> has_pose;
  std::vector<PinholeCamera> cameras;
  std::vector<char> skipped;
  std::vector<char> visible;
  std::vector<KeptMask> kept_masks;  // with the offline refinement only
};

// --framewise: frame k estimated on its own.
void EstimateFramewise(const TrackSource& src, size_t k, const FrameInput& frame,
                       const DescriptorExtractor& extractor, const FrameEstimator& framewise,
                       const std::optional<fs::path>& masks_staging, TrackedFrames& frames,
                       TrackOutput& out) {
  const auto t0 = std::chrono::steady_clock::now();
  const DenseDescriptors d = extractor.Extract(frame.bgr, frame.mask, frame.frame_index);
  const FrameEstimate e = framewise.Estimate(frame, d);
  frames.seconds[k] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (e.best >= 0) {
    frames.poses[k] = {e.candidates[e.best].cam_from_obj, e.confidence};
    frames.has_pose[k] = 1;
  }
  StepResult s;
  s.frame_index = frame.frame_index;
  s.visible = e.visible;
  s.confidence = e.confidence;
  s.diagnostics = e.diagnostics;
  s.seconds = frames.seconds[k];
  out.diagnostics.push_back(DiagnosticsJson(s));
  if (masks_staging) {
    const cv::Mat used =
        frame.mask.empty() ? cv::Mat::zeros(frame.bgr.size(), CV_8U) : cv::Mat(frame.mask > 0);
    WriteMaskImage(used, *masks_staging / FrameFileName(src, k, ".png"));
  }
}

// Frame k through the tracker's causal step.
void StepCausal(const TrackSource& src, size_t k, const FrameInput& frame, Tracker& tracker,
                bool refine_offline, const std::optional<fs::path>& masks_staging,
                TrackedFrames& frames, TrackOutput& out) {
  const StepResult s = tracker.Step(frame);
  frames.seconds[k] = s.seconds;
  frames.visible[k] = s.visible;
  if (refine_offline && s.refine_mask_usable && !s.mask.empty()) {
    frames.kept_masks[k].box = cv::boundingRect(s.mask);
    frames.kept_masks[k].crop = s.mask(frames.kept_masks[k].box).clone();
    frames.kept_masks[k].usable = true;
  }
  if (s.has_pose) {
    frames.poses[k] = {s.cam_from_obj, s.confidence};
    frames.has_pose[k] = 1;
  }
  out.diagnostics.push_back(DiagnosticsJson(s));
  if (masks_staging) WriteMaskImage(s.mask, *masks_staging / FrameFileName(src, k, ".png"));
}

// The smoothed and Viterbi poses of every frame (beside the causal ones) and the offline
// decoding's seconds per frame.
struct OfflineDecoding {
  SequenceResult seq;  // Tracker::Finish()
  std::map<OutputMode, std::vector<PoseAndScore>> mode_poses;
  std::map<OutputMode, std::vector<char>> mode_has_pose;
  double seconds_per_frame = 0;
  double adapt_seconds_per_frame = 0;  // --adapt, added to the adapted modes only
};

OfflineDecoding DecodeOffline(const TrackSource& src, const Tracker& tracker,
                              const TrackedFrames& frames) {
  OfflineDecoding out;
  out.mode_poses[OutputMode::kCausal] = frames.poses;
  out.mode_has_pose[OutputMode::kCausal] = frames.has_pose;
  const auto t0 = std::chrono::steady_clock::now();
  out.seq = tracker.Finish();
  const SequenceResult& seq = out.seq;
  out.seconds_per_frame =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
      std::max<size_t>(1, src.im_ids.size());
  for (const OutputMode mode : {OutputMode::kSmooth, OutputMode::kViterbi}) {
    auto& p = out.mode_poses[mode];
    auto& h = out.mode_has_pose[mode];
    p.resize(src.im_ids.size());
    h.assign(src.im_ids.size(), 0);
    for (size_t k = 0; k < src.im_ids.size(); ++k) {
      if (!seq.has_pose[k] || frames.skipped[k]) continue;
      p[k] = mode == OutputMode::kSmooth
                 ? std::make_pair(seq.smoothed[k], seq.smoothed_confidence[k])
                 : std::make_pair(seq.viterbi[k], seq.viterbi_confidence[k]);
      h[k] = 1;
    }
  }
  return out;
}

// --adapt / --bank-out: the track's stored bank, adapted (the adapt and adapt_raw modes) and kept
// for the bank file.
void AdaptOffline(const TrackJobOptions& options, const TrackSource& src, const ObjectModel& model,
                  const TrackerOptions& tracker_options, const std::function<void()>& on_step,
                  const TrackedFrames& frames, OfflineDecoding& decoded, TrackOutput& out) {
  StoredTrack stored = StoreTrack(decoded.seq, src.scene_id, src.obj_id, src.im_ids, frames.skipped,
                                  model.model_from_obj());
  if (options.adapt) {
    decoded.adapt_seconds_per_frame = AddAdaptedModes(
        stored, options, tracker_options, on_step, decoded.mode_poses, decoded.mode_has_pose, out);
  }
  if (options.bank_out) out.stored = std::move(stored);
}

bool SamePose(const Sim3d& a, const Sim3d& b) {
  return a.rotation == b.rotation && a.translation == b.translation && a.scale == b.scale;
}

// Refinement of the offline outputs against their frames, read again (the tracker keeps no
// images); a pose equal to the causal one was refined in Step() already.
void RefineOffline(const TrackJobOptions& options, const TrackSource& src, const Tracker& tracker,
                   const TrackedFrames& frames, OfflineDecoding& decoded) {
  const auto t1 = std::chrono::steady_clock::now();
  for (size_t k = 0; k < src.im_ids.size(); ++k) {
    if (frames.skipped[k] || !frames.visible[k]) continue;
    std::optional<FrameInput> frame;
    std::optional<std::pair<Sim3d, Sim3d>> done;  // (decoded, refined) of this frame
    for (const OutputMode mode : {OutputMode::kSmooth, OutputMode::kViterbi, OutputMode::kAdapt}) {
      if (!decoded.mode_poses.count(mode) ||
          (!options.all_modes && mode != options.mode && mode != OutputMode::kAdapt))
        continue;
      auto& pose = decoded.mode_poses[mode][k];
      if (!decoded.mode_has_pose[mode][k] ||
          (frames.has_pose[k] && SamePose(pose.first, frames.poses[k].first)))
        continue;
      if (done && SamePose(pose.first, done->first)) {
        pose.first = done->second;
        continue;
      }
      const KeptMask& kept = frames.kept_masks[k];
      if (!frame) {
        try {
          frame = src.load(k);
        } catch (const InputError&) {
          break;  // read once already; if it fails now the decoded pose stays
        }
        frame->mask = cv::Mat::zeros(frame->bgr.size(), CV_8U);
        if (kept.usable) kept.crop.copyTo(frame->mask(kept.box));
      }
      const RefineResult r = tracker.RefineAgainst(*frame, kept.usable, pose.first);
      const Sim3d before = pose.first;
      if (r.accepted && r.cam_from_obj.AllFinite()) pose.first = r.cam_from_obj;
      done = std::make_pair(before, pose.first);
    }
  }
  decoded.seconds_per_frame +=
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count() /
      std::max<size_t>(1, src.im_ids.size());
}

// The BOP row of frame k (the pose in the dataset model's frame), or nullopt when not finite.
// `depth_units_per_metre` divides the translation (proxy depth, DepthUnitsPerMetre; else 1).
std::optional<PoseEstimate> ResultRow(const ObjectModel& model, const TrackSource& src, size_t k,
                                      const PoseAndScore& pose, double time_s,
                                      double depth_units_per_metre) {
  Sim3d cam_from_model = model.CamFromModel(pose.first);
  cam_from_model.translation /= depth_units_per_metre;
  if (!cam_from_model.AllFinite()) return std::nullopt;
  PoseEstimate row;
  row.scene_id = src.scene_id;
  row.im_id = src.im_ids[k];
  row.obj_id = src.obj_id;
  row.score = std::clamp(pose.second, 0.0, 1.0);
  row.cam_from_obj = Sim3d{cam_from_model.rotation, cam_from_model.translation, 1.0};
  row.time_s = time_s;
  return row;
}

// The rows of the output mode (and, with all_modes, of every mode) and the per-frame outputs.
void CollectRows(const TrackJobOptions& options, const TrackSource& src, const ObjectModel& model,
                 const TrackedFrames& frames, const OfflineDecoding& decoded, TrackOutput& out) {
  const std::vector<PoseAndScore>& poses =
      decoded.mode_poses.empty() ? frames.poses : decoded.mode_poses.at(options.mode);
  const std::vector<char>& has_pose =
      decoded.mode_has_pose.empty() ? frames.has_pose : decoded.mode_has_pose.at(options.mode);
  // Seconds of frame k in one output: the causal step, plus its share of the offline decoding.
  auto seconds_of = [&](size_t k, OutputMode mode) {
    const bool adapted = mode == OutputMode::kAdapt || mode == OutputMode::kAdaptRaw;
    return frames.seconds[k] + (mode == OutputMode::kCausal ? 0.0 : decoded.seconds_per_frame) +
           (adapted ? decoded.adapt_seconds_per_frame : 0.0);
  };
  // Proxy depth: the depth's units per metre of each frame, per mode (1 otherwise).
  std::map<OutputMode, std::vector<double>> depth_units_per_metre;
  if (decoded.mode_poses.empty()) {
    depth_units_per_metre[options.mode] = DepthUnitsPerMetre(options, src, model, poses, has_pose,
                                                             options.mode == OutputMode::kCausal);
  }
  for (const auto& [mode, mp] : decoded.mode_poses) {
    depth_units_per_metre[mode] = DepthUnitsPerMetre(
        options, src, model, mp, decoded.mode_has_pose.at(mode), mode == OutputMode::kCausal);
  }
  if (options.all_modes || options.adapt) {
    for (const auto& [mode, mp] : decoded.mode_poses) {
      if (!options.all_modes && mode != OutputMode::kAdapt) continue;
      for (size_t k = 0; k < src.im_ids.size(); ++k) {
        if (!decoded.mode_has_pose.at(mode)[k]) continue;
        if (auto row = ResultRow(model, src, k, mp[k], seconds_of(k, mode),
                                 depth_units_per_metre.at(mode)[k])) {
          out.mode_rows[mode].push_back(*row);
        }
      }
    }
  }
  for (size_t k = 0; k < src.im_ids.size(); ++k) {
    out.seconds += seconds_of(k, options.mode);
    ++out.frames;
    if (!has_pose[k]) continue;
    const std::optional<PoseEstimate> row =
        ResultRow(model, src, k, poses[k], seconds_of(k, options.mode),
                  depth_units_per_metre.at(options.mode)[k]);
    if (!row) continue;
    out.rows.push_back(*row);
    out.frame_outputs.push_back(
        {k, frames.cameras[k], poses[k].first, poses[k].second, row->cam_from_obj});
  }
}

// One (scene, object) track: the model and tracker, the causal (or framewise) pass over the
// frames, the offline decodings and their refinement, the result rows.
TrackOutput RunOneTrack(const TrackJobOptions& options, const TrackSource& src,
                        const std::function<void()>& on_frame,
                        const std::function<void(const BadFrame&)>& on_bad_frame,
                        const std::optional<fs::path>& masks_staging,
                        const std::function<int()>& frame_threads) {
  const std::shared_ptr<const ObjectModel> model = LoadObjectModel(options, src);
  const TrackerOptions tracker_options =
      DeriveTrackerOptions(*model, options.depth, options.tracker);
  Tracker tracker(model, tracker_options);
  // --framewise estimates every frame with its own estimator (built only then: it simplifies
  // the meshes it renders).
  std::optional<FrameEstimator> framewise;
  if (options.framewise) framewise.emplace(tracker_options.frame, model->object(), model->bank());

  TrackOutput out;
  const bool run_offline =
      !options.framewise && (options.all_modes || options.adapt || options.bank_out ||
                             options.mode != OutputMode::kCausal);
  const bool refine_offline =
      options.refine_offline && !options.framewise &&
      (options.all_modes || options.mode != OutputMode::kCausal || options.adapt) &&
      tracker_options.refine.map && tracker_options.refine.Enabled();
  TrackedFrames frames(src.im_ids.size(), refine_offline);
  for (size_t k = 0; k < src.im_ids.size(); ++k) {
    tracker.SetNumThreads(frame_threads());
    if (framewise) framewise->SetNumThreads(frame_threads());
    std::optional<FrameInput> read = ReadFrame(options, src, k, out.bad_frames, on_bad_frame);
    if (!read) {
      frames.skipped[k] = 1;
      if (!options.framewise) tracker.SkipFrame(src.im_ids[k]);
      out.diagnostics.push_back(
          {{"im_id", src.im_ids[k]}, {"skipped", true}, {"reason", out.bad_frames.back().reason}});
    } else {
      frames.cameras[k] = read->camera;
      if (options.framewise) {
        EstimateFramewise(src, k, *read, model->extractor(), *framewise, masks_staging, frames,
                          out);
      } else {
        StepCausal(src, k, *read, tracker, refine_offline, masks_staging, frames, out);
      }
    }
    on_frame();
  }
  // Offline decodings over the stored bank; with all_modes every mode's rows are kept.
  OfflineDecoding decoded;
  if (run_offline) {
    tracker.SetNumThreads(frame_threads());
    decoded = DecodeOffline(src, tracker, frames);
    if (options.adapt || options.bank_out)
      AdaptOffline(options, src, *model, tracker_options, on_frame, frames, decoded, out);
    if (refine_offline) RefineOffline(options, src, tracker, frames, decoded);
  }
  CollectRows(options, src, *model, frames, decoded, out);
  out.bbox = model->object().bbox;
  out.diameter_m = model->object().diameter_m;
  return out;
}

// --adapt, --mode adapt / adapt_raw and --bank-out need the temporal tracker (and torch).
void CheckAdaptOptions(const TrackJobOptions& options) {
  if (options.adapt || options.mode == OutputMode::kAdapt ||
      options.mode == OutputMode::kAdaptRaw) {
    if (!options.adapt) throw OptionsError("--mode adapt / adapt_raw needs --adapt");
    if (options.framewise)
      throw OptionsError("--adapt needs the temporal tracker (not --framewise)");
    RequireAdapter("--adapt");
    if (const std::string e = options.adapt_options.Validate(); !e.empty()) {
      throw OptionsError("--adapt: " + e);
    }
  }
  if (options.bank_out && options.framewise)
    throw OptionsError("--bank-out needs the temporal tracker");
}

// Rejects bad job options and output paths before any work.
void CheckJobOptions(const TrackJobOptions& options) {
  if (const std::string e = options.tracker.Validate(); !e.empty()) throw OptionsError(e);
  if (options.threads < 1) throw OptionsError("--threads must be >= 1");
  CheckAdaptOptions(options);
  if (!(options.max_bad_fraction >= 0 && options.max_bad_fraction <= 1)) {
    throw OptionsError("--max-bad-fraction must be in [0, 1]");
  }
  if (options.object_diameter_m && !(*options.object_diameter_m > 0)) {
    throw OptionsError("--object-diameter must be a positive number of metres");
  }
  if (!fs::exists(options.dataset)) throw InputError(options.dataset, "dataset folder not found");
  const fs::path out_dir = options.out.parent_path();
  if (!out_dir.empty() && !fs::is_directory(out_dir)) {
    throw InputError(options.out, "output folder does not exist");
  }
  for (const auto& dir :
       {options.poses_dir, options.overlay_dir, options.masks_out, options.model_cache_dir}) {
    if (dir && fs::exists(*dir) && !fs::is_directory(*dir)) {
      throw InputError(*dir, "exists and is not a folder");
    }
  }
}

// One time per image (BOP convention) and (scene, image, object) order, for each output.
std::vector<PoseEstimate> FinishRows(std::vector<PoseEstimate> rows) {
  std::map<std::pair<int, int>, double> time_of_image;
  for (const PoseEstimate& r : rows) time_of_image[{r.scene_id, r.im_id}] += r.time_s;
  for (PoseEstimate& r : rows) r.time_s = time_of_image[{r.scene_id, r.im_id}];
  std::stable_sort(rows.begin(), rows.end(), [](const PoseEstimate& a, const PoseEstimate& b) {
    return std::tie(a.scene_id, a.im_id, a.obj_id) < std::tie(b.scene_id, b.im_id, b.obj_id);
  });
  return rows;
}

// --poses-dir and --overlay files, once every track succeeded (each written atomically).
void WriteFrameFiles(const TrackJobOptions& options, const std::vector<TrackSource>& sources,
                     const std::vector<TrackOutput>& outputs) {
  for (const auto& dir : {options.poses_dir, options.overlay_dir}) {
    if (dir) fs::create_directories(*dir);
  }
  for (size_t i = 0; i < sources.size(); ++i) {
    const TrackSource& src = sources[i];
    for (const FrameOutput& f : outputs[i].frame_outputs) {
      const std::string stem = FrameFileName(src, f.k, "");
      if (options.poses_dir) {
        WriteMatrix4Txt(f.cam_from_model.ToMatrix(), *options.poses_dir / (stem + ".txt"));
      }
      if (options.overlay_dir) {
        cv::Mat bgr = src.load(f.k).bgr;
        DrawOverlay(bgr, f.camera, f.cam_from_obj, outputs[i].bbox, outputs[i].diameter_m,
                    f.confidence);
        WriteColorImage(bgr, *options.overlay_dir / (stem + ".png"));
      }
    }
  }
}

// The results CSVs (--out, and per mode with all_modes), the diagnostics JSON, the summary.
TrackJobSummary WriteResults(const TrackJobOptions& options,
                             const std::vector<TrackSource>& sources,
                             std::vector<TrackOutput>& outputs) {
  TrackJobSummary summary;
  nlohmann::json diagnostics = nlohmann::json::array();
  std::vector<PoseEstimate> rows;
  for (size_t i = 0; i < sources.size(); ++i) {
    summary.tracks += 1;
    summary.frames += outputs[i].frames;
    summary.seconds += outputs[i].seconds;
    rows.insert(rows.end(), outputs[i].rows.begin(), outputs[i].rows.end());
    summary.bad_frames.insert(summary.bad_frames.end(), outputs[i].bad_frames.begin(),
                              outputs[i].bad_frames.end());
    diagnostics.push_back({{"scene_id", sources[i].scene_id},
                           {"obj_id", sources[i].obj_id},
                           {"frames", outputs[i].diagnostics}});
    if (options.adapt) diagnostics.back()["adaptation"] = std::move(outputs[i].adaptation);
  }
  summary.rows = FinishRows(std::move(rows));
  if ((options.all_modes || options.adapt) && !options.framewise) {
    for (const auto& [mode, name] :
         {std::pair{OutputMode::kCausal, "causal"}, std::pair{OutputMode::kSmooth, "smooth"},
          std::pair{OutputMode::kViterbi, "viterbi"}, std::pair{OutputMode::kAdapt, "adapt"},
          std::pair{OutputMode::kAdaptRaw, "adapt_raw"}}) {
      const bool adapted = mode == OutputMode::kAdapt || mode == OutputMode::kAdaptRaw;
      if ((adapted && !options.adapt) || (!options.all_modes && mode != OutputMode::kAdapt)) {
        continue;
      }
      std::vector<PoseEstimate> mode_rows;
      for (TrackOutput& o : outputs) {
        mode_rows.insert(mode_rows.end(), o.mode_rows[mode].begin(), o.mode_rows[mode].end());
      }
      WriteResultsCsv(FinishRows(std::move(mode_rows)), ModeOutputPath(options.out, name));
    }
  }
  WriteResultsCsv(summary.rows, options.out);
  if (options.bank_out) {
    std::vector<StoredTrack> stored;
    for (TrackOutput& o : outputs) stored.push_back(std::move(*o.stored));
    WriteBankFile(stored, *options.bank_out);
  }
  if (options.diagnostics_json) WriteFileAtomically(*options.diagnostics_json, diagnostics.dump(1));
  return summary;
}

}  // namespace

TrackJobSummary RunTrackJob(const TrackJobOptions& options) {
  CheckJobOptions(options);
  const std::vector<TrackSource> sources =
      IsYcbInEoatFolder(options.dataset) ? YcbSources(options) : BopSources(options);
  // Check every mesh before any tracking so that bad input fails fast.
  for (const TrackSource& s : sources) {
    if (!fs::exists(s.mesh_path)) throw InputError(s.mesh_path, "mesh not found");
  }

  size_t total_frames = 0;
  for (const TrackSource& s : sources) {
    total_frames += s.im_ids.size();
    if (options.adapt) total_frames += PlannedAdaptSteps(options.adapt_options, s.im_ids.size());
  }
  ProgressBar progress(options.adapt ? "track+adapt" : "track", total_frames);
  std::mutex progress_mutex;
  std::atomic<size_t> done{0};
  auto on_frame = [&] {
    const size_t d = ++done;
    if (!options.progress) return;
    std::lock_guard<std::mutex> lock(progress_mutex);
    progress.Update(d);
  };
  auto on_bad_frame = [&](const BadFrame& bad) {
    std::lock_guard<std::mutex> lock(progress_mutex);
    fmt::print(stderr, "grcpose: warning: skipping frame {} of scene {} object {}: {}\n", bad.im_id,
               bad.scene_id, bad.obj_id, bad.reason);
  };

  for (const TrackSource& s : sources) {
    WarnAboutMissingMasks(options, s);
    WarnAboutProxyScale(options, s);
  }
  // --masks-out: written while tracking into a staging folder, moved into place on success.
  std::optional<fs::path> masks_staging;
  if (options.masks_out) {
    masks_staging = fs::path(options.masks_out->string() + ".partial-" + std::to_string(getpid()));
    fs::remove_all(*masks_staging);
    fs::create_directories(*masks_staging);
  }
  if (options.model_cache_dir) fs::create_directories(*options.model_cache_dir);

  // Threads go to whole tracks first; what is left works inside each frame (over candidates).
  // Once fewer tracks are left than threads, the running tracks share the idle threads (the
  // results do not depend on a frame's thread count).
  const int track_threads =
      std::max(1, std::min<int>(options.threads, static_cast<int>(sources.size())));
  TrackJobOptions job = options;
  job.tracker.frame.num_threads = std::max(1, options.threads / track_threads);
  std::atomic<int> unfinished{static_cast<int>(sources.size())};
  const std::function<int()> frame_threads = [&] {
    return std::max(1, options.threads / std::max(1, unfinished.load()));
  };
  job.adapt_options.training.threads = options.threads;  // adaptations run one at a time

  std::vector<TrackOutput> outputs(sources.size());
  // Every track runs; the first failed one (in source order) is reported.
  std::vector<std::exception_ptr> errors(sources.size());
  ParallelFor(static_cast<int>(sources.size()), track_threads, [&](int i) {
    try {
      outputs[i] =
          RunOneTrack(job, sources[i], on_frame, on_bad_frame, masks_staging, frame_threads);
    } catch (...) {
      errors[i] = std::current_exception();
    }
    --unfinished;
  });
  for (const auto& e : errors) {
    if (!e) continue;
    if (masks_staging) fs::remove_all(*masks_staging);
    std::rethrow_exception(e);
  }
  if (masks_staging) {
    fs::create_directories(*options.masks_out);
    for (const auto& entry : fs::directory_iterator(*masks_staging)) {
      fs::rename(entry.path(), *options.masks_out / entry.path().filename());
    }
    fs::remove_all(*masks_staging);
  }
  WriteFrameFiles(options, sources, outputs);
  if (options.progress) progress.Finish();

  return WriteResults(options, sources, outputs);
}

}  // namespace grcpose::app
