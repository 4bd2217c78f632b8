#include "grcpose/synth/dataset.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/core/parallel.h"
#include "grcpose/io/bop.h"
#include "grcpose/io/image_io.h"
#include "grcpose/mesh/onboarding.h"
#include "grcpose/render/rasterizer.h"
#include "grcpose/synth/generated_mesh.h"
#include "grcpose/synth/procedural.h"
#include "grcpose/synth/sensor.h"

namespace grcpose {
namespace fs = std::filesystem;
namespace {

constexpr double kPi = std::numbers::pi;

struct SynthObject {
  int obj_id = 0;
  ProceduralObject object;
  double bounding_radius_m = 0.0;  // max |x| over vertices (object frame)
};

std::string Id6(int id) { return fmt::format("{:06d}", id); }

// Rng key of a frame of a scene, disjoint from the per-scene keys (scene index).
uint64_t FrameKey(int scene, int frame) {
  return (static_cast<uint64_t>(scene + 1) << 32) | static_cast<uint32_t>(frame);
}

void MakeDirectories(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw InputError(dir, "cannot create output directory" + (ec ? ": " + ec.message() : ""));
  }
}

PinholeCamera MakeCamera(const SynthOptions& o) {
  PinholeCamera camera;
  camera.fx = camera.fy = o.focal * o.width;
  camera.cx = 0.5 * o.width;
  camera.cy = 0.5 * o.height;
  camera.width = o.width;
  camera.height = o.height;
  return camera;
}

std::vector<SynthObject> MakeObjects(const SynthOptions& options) {
  std::vector<SynthObject> objects;
  const auto& kinds = ProceduralObjectKinds();
  const int n = static_cast<int>(kinds.size() + options.meshes.size());
  objects.resize(n);
  // Objects are independent: build them in parallel (each from its own generator).
  std::vector<std::exception_ptr> errors(n);
  const auto build = [&](int i) {
    try {
      SynthObject& o = objects[i];
      o.obj_id = i + 1;
      if (i < static_cast<int>(kinds.size())) {
        Rng rng(options.seed, i, "synth/object");
        o.object = MakeProceduralObject(kinds[i], rng);
      } else {
        Rng rng(options.seed, i, "synth/external_object");
        o.object = LoadExternalObject(options.meshes[i - kinds.size()], rng);
      }
      for (const auto& v : o.object.mesh.vertices) {
        o.bounding_radius_m = std::max(o.bounding_radius_m, static_cast<double>(v.norm()));
      }
    } catch (...) {
      errors[i] = std::current_exception();
    }
  };
  const int threads = std::max(
      1, std::min(options.num_threads > 0 ? options.num_threads
                                          : static_cast<int>(std::thread::hardware_concurrency()),
                  n));
  ParallelFor(n, threads, build);
  for (const auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  return objects;
}

// models/ and models_eval/ (millimetres) with models_info.json; generated/ meshes.
std::vector<SynthObjectSummary> WriteObjects(const std::vector<SynthObject>& objects,
                                             const SynthOptions& options, const BopPaths& paths) {
  MakeDirectories(paths.root / "models");
  MakeDirectories(paths.root / "models_eval");
  MakeDirectories(paths.root / "generated");
  ModelsInfo info;
  std::vector<SynthObjectSummary> summaries;
  for (size_t i = 0; i < objects.size(); ++i) {
    const SynthObject& o = objects[i];
    Mesh mesh_mm = o.object.mesh;
    Sim3d mm_from_m;
    mm_from_m.scale = 1000.0;
    TransformMesh(mesh_mm, mm_from_m);
    SaveMeshPly(mesh_mm, paths.ModelPath(o.obj_id, "models"));
    SaveMeshPly(mesh_mm, paths.ModelPath(o.obj_id, "models_eval"));
    // Diameter and box from exactly the vertices written (the PLY writer round-trips floats).
    ModelInfo mi;
    mi.diameter_m = MeshDiameter(mesh_mm) / 1000.0;
    const Eigen::AlignedBox3d box = MeshBoundingBox(mesh_mm);
    mi.min_m = box.min() / 1000.0;
    mi.size_m = box.sizes() / 1000.0;
    if (o.object.continuous_symmetry_z) mi.symmetries_continuous.push_back(ContinuousSymmetry{});
    info[o.obj_id] = mi;

    Rng rng(options.seed, i, "synth/generated");
    const GeneratedMesh generated = MakeGeneratedMesh(o.object.mesh, o.object.diameter_m, rng);
    SaveMeshPly(generated.mesh, paths.root / "generated" / ("obj_" + Id6(o.obj_id) + ".ply"));
    WriteSimilarityJson(generated.model_from_gen,
                        paths.root / "generated" / ("obj_" + Id6(o.obj_id) + "_to_model.json"));

    SynthObjectSummary s;
    s.obj_id = o.obj_id;
    s.name = o.object.name;
    s.diameter_m = mi.diameter_m;
    s.faces = static_cast<int>(o.object.mesh.faces.size());
    s.symmetric = o.object.continuous_symmetry_z;
    summaries.push_back(s);
  }
  WriteModelsInfo(info, paths.ModelsInfoPath("models"));
  WriteModelsInfo(info, paths.ModelsInfoPath("models_eval"));
  return summaries;
}

// The occluding hand of one scene and how it is placed in front of the target.
class HandPlacer {
 public:
  HandPlacer(const HandOccluder& hand, const SynthObject& target, const PinholeCamera& camera)
      : hand_(hand), target_(target), camera_(camera) {
    const int f = std::max(1, camera.width / 160);
    low_ = camera.Scaled(1.0 / f, 1.0 / f, camera.width / f, camera.height / f);
  }

  // Hand pose for frame t of the plan: clear of the target, partially occluding it (target
  // fraction drive * max_occlusion, found by bisection on a low-resolution render) or hiding it.
  Sim3d Place(const ScenePlan& plan, int t, double max_occlusion) const {
    const Sim3d& cam_from_obj = plan.cam_from_obj[t];
    const Vec3 c_o = cam_from_obj.translation;
    const double z_o = c_o.z();
    const double rb = target_.bounding_radius_m;
    // The hand's depth: in front of the target with a margin (tilt, thickness), and close enough
    // to the camera that the palm's angular width covers the target's (1.1x) when centred on it.
    const double z_far = z_o - rb - 0.06;
    const double z_cover = hand_.palm_width_m * (z_o - rb) / (2.2 * rb);
    const double z_max = std::max(0.05, std::min(z_far, z_cover));
    const double z_min = std::min(z_max, std::max(0.1, 0.55 * z_max));
    double z_h = z_min + plan.hand_depth[t] * (z_max - z_min);
    const double angle = plan.hand_angle[t];
    const Vec2 tilt = plan.hand_tilt[t];
    const double e_full = hand_.fingertip_y_m;  // palm centred on the target's centre ray

    if (plan.fully_occluded[t]) {
      // Move the hand closer until no target pixel is visible at full resolution.
      Sim3d pose;
      for (int attempt = 0; attempt < 8; ++attempt) {
        pose = Pose(c_o, z_h, angle, tilt, e_full);
        const RenderBuffers b =
            Render({{&target_.object.mesh, cam_from_obj, 1}, {&hand_.mesh, pose, 2}}, camera_,
                   kRenderMask);
        if (cv::countNonZero(b.mask == 1) == 0) break;
        z_h *= 0.8;
      }
      return pose;
    }
    const double r_h = rb * z_h / z_o;  // target's bounding radius at the hand's depth
    double hi = 1.15 * r_h + 0.004;     // fingertips beyond the silhouette: no overlap
    const double drive = plan.occlusion_drive[t];
    if (drive <= 0.0) return Pose(c_o, z_h, angle, tilt, hi + (-drive) * (r_h + 0.08));

    const cv::Mat obj_mask = RenderMesh(target_.object.mesh, cam_from_obj, low_, kRenderMask).mask;
    const int all = cv::countNonZero(obj_mask);
    if (all == 0) return Pose(c_o, z_h, angle, tilt, hi);
    const double goal = std::min(drive, 1.0) * max_occlusion;
    double lo = e_full;
    // Invariant: occlusion(hi) <= goal; occlusion decreases (roughly) with e.
    for (int it = 0; it < 8; ++it) {
      const double mid = 0.5 * (lo + hi);
      const cv::Mat hand_mask =
          RenderMesh(hand_.mesh, Pose(c_o, z_h, angle, tilt, mid), low_, kRenderMask).mask;
      cv::Mat both;
      cv::bitwise_and(obj_mask, hand_mask, both);
      const double occluded = static_cast<double>(cv::countNonZero(both)) / all;
      if (occluded > goal) {
        lo = mid;
      } else {
        hi = mid;
      }
    }
    return Pose(c_o, z_h, angle, tilt, hi);
  }

 private:
  // cam_from_hand: palm facing the camera at depth z_h, fingers pointing from image direction
  // `angle` towards the target's centre ray, fingertips at signed distance e (metres in the
  // hand's plane) beyond that ray; tilts about the hand's x and y axes.
  Sim3d Pose(const Vec3& c_o, double z_h, double angle, const Vec2& tilt, double e) const {
    const Vec3 u(std::cos(angle), std::sin(angle), 0.0);
    Mat3 r;
    r.col(0) = Vec3(-u.y(), u.x(), 0.0);
    r.col(1) = u;
    r.col(2) = Vec3(0.0, 0.0, -1.0);
    Sim3d pose;
    pose.rotation = r * So3Exp(Vec3(tilt.x(), 0, 0)) * So3Exp(Vec3(0, tilt.y(), 0));
    pose.translation = c_o * (z_h / c_o.z()) + (e - hand_.fingertip_y_m) * u;
    return pose;
  }

  const HandOccluder& hand_;
  const SynthObject& target_;
  PinholeCamera camera_, low_;
};

std::array<int, 4> BoundingBox(const cv::Mat& mask) {
  std::vector<cv::Point> points;
  cv::findNonZero(mask, points);
  if (points.empty()) return {-1, -1, -1, -1};
  const cv::Rect r = cv::boundingRect(points);
  return {r.x, r.y, r.width, r.height};
}

SynthSceneSummary WriteScene(const SynthOptions& options, const SynthPresetParams& params,
                             int scene, const SynthObject& target, const BopPaths& paths,
                             const std::function<void()>& frame_done) {
  const uint64_t seed = options.seed;
  const int frames = options.frames_per_scene;
  const PinholeCamera camera = MakeCamera(options);

  Rng plan_rng(seed, scene, "synth/plan");
  const ScenePlan plan = MakeScenePlan(params, frames, camera, target.object.diameter_m, plan_rng);
  Rng room_rng(seed, scene, "synth/room");
  const Mesh room = MakeBackgroundRoom(room_rng);
  Rng hand_rng(seed, scene, "synth/hand");
  const HandOccluder hand =
      MakeHandOccluder(hand_rng, std::clamp(target.bounding_radius_m / 0.075, 0.9, 1.5));
  Rng look_rng(seed, scene, "synth/look");
  RenderOptions render_options;
  render_options.light_dir_in_cam =
      Vec3(look_rng.Uniform(-0.5, 0.5), look_rng.Uniform(-0.6, 0.2), -1.0).normalized();
  render_options.ambient = look_rng.Uniform(0.35, 0.55);
  const ColorNoiseModel color_model = ColorNoiseModel::Random(look_rng);
  const ProxyDepthModel proxy_model = ProxyDepthModel::Random(look_rng);
  const double gain_period = look_rng.Uniform(40.0, 120.0);
  const double gain_phase = look_rng.Uniform(0.0, 2.0 * kPi);
  const DepthSensorModel sensor_model;
  const HandPlacer placer(hand, target, camera);

  const fs::path dir = paths.SceneDir(scene);
  for (const char* sub : {"rgb", "depth", "depth_proxy", "mask", "mask_visib"}) {
    MakeDirectories(dir / sub);
  }

  SceneCameras cameras;
  SceneGt gt;
  SceneGtInfo gt_info;
  SynthSceneSummary summary;
  summary.scene_id = scene;
  summary.obj_id = target.obj_id;
  summary.object_name = target.object.name;
  summary.frames = frames;
  double visib_sum = 0.0;
  for (int t = 0; t < frames; ++t) {
    const Sim3d& cam_from_obj = plan.cam_from_obj[t];
    const Sim3d cam_from_world = plan.world_from_cam[t].Inverse();
    const Sim3d cam_from_hand = placer.Place(plan, t, params.max_occlusion);

    const RenderBuffers scene_render =
        Render({{&target.object.mesh, cam_from_obj, 1},
                {&hand.mesh, cam_from_hand, 2},
                {&room, cam_from_world, 3}},
               camera, kRenderDepth | kRenderMask | kRenderColor, render_options);
    const cv::Mat silhouette =
        RenderMesh(target.object.mesh, cam_from_obj, camera, kRenderMask).mask != 0;
    const cv::Mat visible = scene_render.mask == 1;

    Rng depth_rng(seed, FrameKey(scene, t), "synth/depth");
    const cv::Mat depth = SimulateSensorDepth(scene_render.depth, sensor_model, depth_rng);
    Rng proxy_rng(seed, FrameKey(scene, t), "synth/depth_proxy");
    const cv::Mat proxy = SimulateProxyDepth(scene_render.depth, proxy_model, t, proxy_rng);
    Rng rgb_rng(seed, FrameKey(scene, t), "synth/rgb");
    cv::Mat rgb;
    cv::GaussianBlur(scene_render.color, rgb, cv::Size(3, 3), 0.5);
    rgb = ApplyColorNoise(rgb, color_model,
                          0.03 * std::sin(2.0 * kPi * t / gain_period + gain_phase), rgb_rng);

    WriteColorImage(rgb, paths.RgbPath(scene, t));
    WriteDepthImage(depth, 1.0, paths.DepthPath(scene, t, "depth"));
    WriteDepthImage(proxy, 1.0, paths.DepthPath(scene, t, "depth_proxy"));
    WriteMaskImage(silhouette, paths.MaskPath(scene, t, 0));
    WriteMaskImage(PerturbMaskBoundary(visible, plan.mask_noise[t]),
                   paths.MaskVisibPath(scene, t, 0));

    BopCamera cam;
    cam.K = camera.K();
    cam.depth_scale = 1.0;
    cam.cam_from_world = cam_from_world;
    cameras[t] = cam;
    gt[t] = {BopGtInstance{target.obj_id, cam_from_obj}};
    BopGtInfo info;
    info.bbox_obj = BoundingBox(silhouette);
    info.bbox_visib = BoundingBox(visible);
    info.px_count_all = cv::countNonZero(silhouette);
    info.px_count_visib = cv::countNonZero(visible);
    cv::Mat valid;
    cv::bitwise_and(silhouette, depth > 0, valid);
    info.px_count_valid = cv::countNonZero(valid);
    info.visib_fract =
        info.px_count_all > 0 ? static_cast<double>(info.px_count_visib) / info.px_count_all : 0.0;
    gt_info[t] = {info};

    visib_sum += info.visib_fract;
    summary.min_visib_fract = std::min(summary.min_visib_fract, info.visib_fract);
    if (info.px_count_visib == 0) ++summary.hidden_frames;
    summary.max_rotation_deg = std::max(summary.max_rotation_deg, RotationSpeedDeg(plan, t));
    if (frame_done) frame_done();
  }
  summary.mean_visib_fract = frames > 0 ? visib_sum / frames : 0.0;
  WriteSceneCamera(cameras, dir / "scene_camera.json");
  WriteSceneGt(gt, dir / "scene_gt.json");
  WriteSceneGtInfo(gt_info, dir / "scene_gt_info.json");
  return summary;
}

void WriteReadme(const SynthOptions& options, const std::vector<SynthObjectSummary>& objects,
                 const fs::path& out) {
  std::string text = fmt::format(
      "Synthetic tracking dataset written by `grcpose synth` (BOP format).\n"
      "seed {}, preset {}, {} scenes x {} frames, {}x{} pixels.\n\n",
      options.seed, SynthPresetName(options.preset), options.num_scenes, options.frames_per_scene,
      options.width, options.height);
  text +=
      "Layout\n"
      "  models/obj_XXXXXX.ply        object models in MILLIMETRES with vertex colours (BOP)\n"
      "  models_eval/obj_XXXXXX.ply   the same geometry (used by the metrics)\n"
      "  models*/models_info.json     diameter, min/size (mm), symmetries\n"
      "  generated/obj_XXXXXX.ply     imitation of an image-to-3D mesh: the model under a random\n"
      "                               similarity (scale 0.3-3, rotation, offset) with ~1% vertex\n"
      "                               noise, Laplacian smoothing and vertex-clustering\n"
      "                               decimation. Its coordinates are in the generated chart\n"
      "                               (METRES-like units, NOT millimetres).\n"
      "  generated/obj_XXXXXX_to_model.json\n"
      "                               exact similarity x_model = s R x_gen + t, metres in the\n"
      "                               model frame: {\"scale\", \"rotation\" (9, row-major),\n"
      "                               \"translation_m\" (3)}. Multiply x_model by 1000 to\n"
      "                               compare with models/.\n"
      "  test/SSSSSS/                 one continuous video per scene of one target object:\n"
      "    rgb/IIIIII.png             colour (rendered, slight noise)\n"
      "    depth/IIIIII.png           sensor depth, uint16 mm (depth_scale 1.0): noise growing\n"
      "                               with z^2, holes at depth edges and random dropouts\n"
      "    depth_proxy/IIIIII.png     reconstruction-like depth, uint16 mm: per-scene global\n"
      "                               scale error (5-10%), smooth distortion, noise, no holes\n"
      "    mask/IIIIII_000000.png     full silhouette of the target\n"
      "    mask_visib/IIIIII_000000.png  visible part (some frames have 1-2 px boundary noise)\n"
      "    scene_gt.json              cam_R_m2c / cam_t_m2c (mm) of the target\n"
      "    scene_camera.json          cam_K, depth_scale, cam_R_w2c / cam_t_w2c (mm; the\n"
      "                               world frame is the fixed room)\n"
      "    scene_gt_info.json         bboxes, pixel counts, visib_fract (from the exact\n"
      "                               occlusion-aware render; px_count_valid = silhouette\n"
      "                               pixels with sensor depth, as the BOP toolkit)\n"
      "  test_targets_bop19.json      every frame of every scene (inst_count 1), including\n"
      "                               frames where the target is fully hidden\n"
      "  camera.json                  intrinsics shared by all scenes\n"
      "Scene ids and image ids start at 0.\n\nObjects\n";
  for (const auto& o : objects) {
    text += fmt::format("  obj_{:06d}  {:<12} diameter {:.1f} mm, {} faces{}\n", o.obj_id, o.name,
                        o.diameter_m * 1000.0, o.faces,
                        o.symmetric ? ", continuous symmetry about z" : "");
  }
  WriteFileAtomically(out / "README.txt", text);
}

void WriteCameraJson(const SynthOptions& options, const fs::path& out) {
  const PinholeCamera c = MakeCamera(options);
  nlohmann::json j;
  j["cx"] = c.cx;
  j["cy"] = c.cy;
  j["depth_scale"] = 1.0;
  j["fx"] = c.fx;
  j["fy"] = c.fy;
  j["height"] = c.height;
  j["width"] = c.width;
  WriteFileAtomically(out / "camera.json", j.dump(2) + "\n");
}

}  // namespace

std::string SynthOptions::Validate() const {
  if (num_scenes < 1 || num_scenes > 100000) return "synth: --scenes must be in [1, 100000]";
  if (frames_per_scene < 1 || frames_per_scene > 1000000) {
    return "synth: --frames must be in [1, 1000000]";
  }
  if (width < 32 || height < 32 || width > 8192 || height > 8192) {
    return "synth: --width and --height must be in [32, 8192]";
  }
  if (num_threads < 0) return "synth: --threads must be >= 0";
  if (!(focal > 0.2 && focal < 5.0)) return "synth: focal must be in (0.2, 5) image widths";
  for (const auto& m : meshes) {
    if (m.empty()) return "synth: --mesh path is empty";
  }
  return {};
}

SynthReport WriteSyntheticDataset(const SynthOptions& options, const fs::path& out,
                                  const SynthProgress& progress) {
  if (const std::string error = options.Validate(); !error.empty()) throw OptionsError(error);
  if (out.empty()) throw OptionsError("synth: output directory is empty");
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec)) {
    throw InputError(out, "output path exists and is not a directory");
  }
  MakeDirectories(out);
  BopPaths paths;
  paths.root = out;
  paths.split = "test";

  const std::vector<SynthObject> objects = MakeObjects(options);
  SynthReport report;
  report.objects = WriteObjects(objects, options, paths);
  WriteReadme(options, report.objects, out);
  WriteCameraJson(options, out);

  const SynthPresetParams params = PresetParams(options.preset);
  const int scenes = options.num_scenes;
  const int total = scenes * options.frames_per_scene;
  std::vector<TestTarget> targets;
  for (int s = 0; s < scenes; ++s) {
    for (int t = 0; t < options.frames_per_scene; ++t) {
      targets.push_back({s, t, objects[s % objects.size()].obj_id, 1});
    }
  }
  WriteTestTargets(targets, paths.TestTargetsPath());

  report.scenes.resize(scenes);
  std::mutex mutex;
  int done = 0;
  const auto frame_done = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    ++done;
    if (progress) progress(done, total);
  };
  // Scenes are independent; after a failure no further scene starts and the first error is
  // rethrown.
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = std::clamp(options.num_threads > 0 ? options.num_threads : hw, 1, scenes);
  ParallelFor(scenes, threads, [&](int s) {
    report.scenes[s] =
        WriteScene(options, params, s, objects[s % objects.size()], paths, frame_done);
  });
  return report;
}

}  // namespace grcpose
