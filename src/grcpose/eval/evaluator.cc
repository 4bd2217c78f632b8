#include "grcpose/eval/evaluator.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>

#include "grcpose/core/error.h"
#include "grcpose/core/parallel.h"
#include "grcpose/core/rng.h"
#include "grcpose/eval/pose_errors.h"
#include "grcpose/eval/scoring.h"
#include "grcpose/eval/symmetries.h"
#include "grcpose/io/image_io.h"
#include "grcpose/mesh/mesh.h"

namespace grcpose {
namespace fs = std::filesystem;
namespace {

constexpr int kNumTh = kNumBopThresholds;
constexpr double kInf = std::numeric_limits<double>::infinity();
// Motion gates of the paper's supplement: M@20/.2d, M@30/.3d, M@50/.5d (the headline).
constexpr std::array<MotionThreshold, 3> kMotionThresholds = {
    {{20.0, 0.2}, {30.0, 0.3}, {50.0, 0.5}}};
constexpr int kMotionHeadline = 2;

// Everything the metrics need about one object, in the BOP file's millimetres.
struct EvalObject {
  fs::path model_path;
  std::shared_ptr<const VsdModel> vsd_model;  // models_eval mesh (vertices in mm) for VSD
  std::vector<Vec3> points_mm;                // its vertices (float32 values as in the PLY)
  double diameter_mm = 0.0;                   // models_info diameter, not recomputed
  std::vector<SymmetryTransform> symmetries;
  bool symmetric = false;  // declared in models_info (ADD-S for ADD-0.1d)
  std::shared_ptr<const ModelPointIndex> point_index;  // over points_mm, shared by estimates
};

// Errors of one kept estimate against one valid GT instance. ADD/ADD-S only for the assigned
// (top-1) pairs; +inf elsewhere. add_mm/adds_mm carry BOP's sphere gate (for ADD-0.1d); the
// AUC uses the raw values (METRICS.md "ADD / ADD-S AUC").
struct PairErrors {
  double mssd_mm = 0, mspd_px = 0, add_mm = kInf, adds_mm = kInf, re_deg = 0, te_mm = 0;
  double add_raw_mm = kInf, adds_raw_mm = kInf;
  VsdErrors vsd{};
};

struct TargetTask {
  int obj_id = 0;
  int inst_count = 0;
  std::vector<int> valid_gt_ids;  // ascending gt_id (BOP iterates errors in gt_id order)
  std::vector<PoseMm> gt_poses;
  std::vector<size_t> kept;  // estimate indices, score order
  std::vector<PoseMm> est_poses;
  // Results (filled by the worker).
  std::vector<PairErrors> errors;  // kept.size() x valid_gt_ids.size()
  std::vector<int> assigned;       // estimate per valid GT (-1 = none)
};

struct ImageTask {
  int scene_id = 0, im_id = 0;
  Mat3 k = Mat3::Identity();
  double depth_scale = 1.0;
  fs::path depth_path;
  std::vector<TargetTask> targets;
};

void ProcessImage(ImageTask& task, const std::map<int, EvalObject>& objects, bool vsd,
                  double delta_mm, const std::array<double, kNumTh>& taus) {
  cv::Mat depth_mm;  // test depth, BOP's float32 mm
  std::optional<DistanceConverter> converter;
  PinholeCamera camera;
  if (vsd) {
    depth_mm = BopDepthMm(ReadDepthPngValues(task.depth_path), task.depth_scale);
    camera = PinholeCamera::FromK(task.k, depth_mm.cols, depth_mm.rows);
    converter.emplace(task.k, depth_mm.cols, depth_mm.rows);
  }
  for (TargetTask& target : task.targets) {
    const EvalObject& obj = objects.at(target.obj_id);
    const int ne = static_cast<int>(target.kept.size());
    const int ng = static_cast<int>(target.valid_gt_ids.size());
    target.errors.assign(static_cast<size_t>(ne) * ng, PairErrors{});
    std::vector<std::optional<RenderedDistance>> gt_dist(ng);
    std::vector<std::unique_ptr<EstimatePoseErrors>> per_est(ne);
    for (int e = 0; e < ne; ++e) {
      const PoseMm& est = target.est_poses[e];
      per_est[e] = std::make_unique<EstimatePoseErrors>(est, obj.points_mm, obj.diameter_mm,
                                                        obj.symmetries, obj.point_index.get());
      std::optional<RenderedDistance> est_dist;
      for (int g = 0; g < ng; ++g) {
        const PoseMm& gt = target.gt_poses[g];
        PairErrors& pe = target.errors[static_cast<size_t>(e) * ng + g];
        pe.mssd_mm = per_est[e]->Mssd(gt);
        pe.mspd_px = per_est[e]->Mspd(gt, task.k);
        pe.re_deg = RotationErrorDeg(est.rotation, gt.rotation);
        pe.te_mm = TranslationErrorMm(est.translation_mm, gt.translation_mm);
        if (vsd) {
          if (!SphereProjectionsOverlap(0.5 * obj.diameter_mm, est.translation_mm,
                                        gt.translation_mm)) {
            pe.vsd.fill(1.0);
          } else {
            if (!gt_dist[g]) gt_dist[g] = RenderDistance(*obj.vsd_model, gt, camera, *converter);
            if (!est_dist) est_dist = RenderDistance(*obj.vsd_model, est, camera, *converter);
            pe.vsd = VsdFromTestDepth(depth_mm, *converter, *gt_dist[g], *est_dist, obj.diameter_mm,
                                      delta_mm, taus);
          }
        }
      }
    }
    // Top-1 assignment for ADD/ADD-S, ADD-0.1d and RE/TE: greedy by score on MSSD.
    std::vector<double> mssd(target.errors.size());
    for (size_t i = 0; i < mssd.size(); ++i) mssd[i] = target.errors[i].mssd_mm;
    target.assigned = AssignTopEstimates(mssd, ne, ng);
    for (int g = 0; g < ng; ++g) {
      const int e = target.assigned[g];
      if (e < 0) continue;
      PairErrors& pe = target.errors[static_cast<size_t>(e) * ng + g];
      const PoseMm& gt = target.gt_poses[g];
      pe.add_raw_mm = per_est[e]->AddRaw(gt);
      pe.adds_raw_mm = per_est[e]->AddSRaw(gt);
      const bool overlap = BoundingSpheresOverlap(target.est_poses[e].translation_mm,
                                                  gt.translation_mm, obj.diameter_mm);
      pe.add_mm = overlap ? pe.add_raw_mm : kInf;
      pe.adds_mm = overlap ? pe.adds_raw_mm : kInf;
    }
  }
}

// Counts (and per-instance lists) of one group, merged in a fixed order.
struct Tally {
  int64_t gt = 0, estimates = 0, missing = 0;
  std::array<int64_t, kNumTh * kNumTh> vsd_tp{};
  std::array<int64_t, kNumTh> mssd_tp{}, mspd_tp{};
  int64_t add01d_ok = 0;
  std::vector<double> add_m, adds_m;  // per valid GT instance (+inf when none assigned)
  std::vector<double> re_deg, te_cm;  // per assigned estimate
  std::array<int64_t, 3> motion_pairs{}, motion_ok{};

  void MergeCounts(const Tally& o) {
    gt += o.gt;
    estimates += o.estimates;
    missing += o.missing;
    for (size_t i = 0; i < vsd_tp.size(); ++i) vsd_tp[i] += o.vsd_tp[i];
    for (int i = 0; i < kNumTh; ++i) {
      mssd_tp[i] += o.mssd_tp[i];
      mspd_tp[i] += o.mspd_tp[i];
    }
    add01d_ok += o.add01d_ok;
    for (int i = 0; i < 3; ++i) {
      motion_pairs[i] += o.motion_pairs[i];
      motion_ok[i] += o.motion_ok[i];
    }
  }
  void Merge(const Tally& o) {
    MergeCounts(o);
    add_m.insert(add_m.end(), o.add_m.begin(), o.add_m.end());
    adds_m.insert(adds_m.end(), o.adds_m.begin(), o.adds_m.end());
    re_deg.insert(re_deg.end(), o.re_deg.begin(), o.re_deg.end());
    te_cm.insert(te_cm.end(), o.te_cm.begin(), o.te_cm.end());
  }
};

struct ArParts {
  std::vector<double> recall_vsd, recall_mssd, recall_mspd;
  std::optional<double> ar_vsd;
  double ar_mssd = 0, ar_mspd = 0, ar = 0;
};

// eval_bop19_pose.py: recall per threshold setting, mean per error type, mean of the types.
ArParts ComputeAr(const Tally& t, bool vsd) {
  ArParts p;
  for (int i = 0; i < kNumTh; ++i) {
    p.recall_mssd.push_back(Recall(t.mssd_tp[i], t.gt));
    p.recall_mspd.push_back(Recall(t.mspd_tp[i], t.gt));
  }
  p.ar_mssd = NumpyMean(p.recall_mssd);
  p.ar_mspd = NumpyMean(p.recall_mspd);
  if (vsd) {
    for (int i = 0; i < kNumTh * kNumTh; ++i) p.recall_vsd.push_back(Recall(t.vsd_tp[i], t.gt));
    p.ar_vsd = NumpyMean(p.recall_vsd);
    const std::array<double, 3> parts = {*p.ar_vsd, p.ar_mssd, p.ar_mspd};
    p.ar = NumpyMean(parts);
  } else {
    const std::array<double, 2> parts = {p.ar_mssd, p.ar_mspd};
    p.ar = NumpyMean(parts);
  }
  return p;
}

EvalScores Finalize(const Tally& t, bool vsd) {
  EvalScores s;
  s.gt_instances = t.gt;
  s.estimates = t.estimates;
  s.missing = t.missing;
  ArParts ar = ComputeAr(t, vsd);
  s.recall_vsd = std::move(ar.recall_vsd);
  s.recall_mssd = std::move(ar.recall_mssd);
  s.recall_mspd = std::move(ar.recall_mspd);
  s.ar_vsd = ar.ar_vsd;
  s.ar_mssd = ar.ar_mssd;
  s.ar_mspd = ar.ar_mspd;
  s.ar = ar.ar;
  if (t.gt > 0) {
    s.add_auc = AucX100(t.add_m);
    s.adds_auc = AucX100(t.adds_m);
    s.add_01d = Recall(t.add01d_ok, t.gt);
  }
  if (!t.re_deg.empty()) {
    s.mean_re_deg = NumpyMean(t.re_deg);
    s.mean_te_cm = NumpyMean(t.te_cm);
  }
  for (int i = 0; i < 3; ++i) {
    MotionScore m;
    m.p_px = kMotionThresholds[i].p_px;
    m.q = kMotionThresholds[i].q;
    m.pairs = t.motion_pairs[i];
    m.correct = t.motion_ok[i];
    if (m.pairs > 0) m.value = static_cast<double>(m.correct) / static_cast<double>(m.pairs);
    s.motion.push_back(m);
  }
  return s;
}

std::optional<ConfidenceInterval> IntervalOf(std::vector<double> values) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return std::isnan(v); }),
               values.end());
  if (values.empty()) return std::nullopt;
  std::sort(values.begin(), values.end());
  ConfidenceInterval ci;
  ci.lo = PercentileOfSorted(values, 2.5);
  ci.hi = PercentileOfSorted(values, 97.5);
  ci.samples = static_cast<int>(values.size());
  return ci;
}

std::string ResultsName(const EvalOptions& options) {
  return options.results_path.empty() ? std::string("<estimates>") : options.results_path.string();
}

// Targets of the split: the targets file, or (no file at the default location) every object
// instance of every GT image.
std::vector<TestTarget> LoadTargets(const BopPaths& paths, const EvalOptions& options,
                                    EvalSettings& settings) {
  if (!options.targets_path.empty()) {
    settings.targets_path = options.targets_path;
    settings.targets_source = "file";
    return ReadTestTargets(options.targets_path);
  }
  const fs::path default_path = paths.TestTargetsPath();
  settings.targets_path = default_path;
  if (fs::exists(default_path)) {
    settings.targets_source = "file";
    return ReadTestTargets(default_path);
  }
  settings.targets_source = "derived from scene_gt (no targets file)";
  std::vector<TestTarget> targets;
  for (const int scene_id : paths.SceneIds()) {
    const SceneGt gt = ReadSceneGt(paths.SceneDir(scene_id) / "scene_gt.json");
    for (const auto& [im_id, instances] : gt) {
      std::map<int, int> counts;
      for (const BopGtInstance& inst : instances) ++counts[inst.obj_id];
      for (const auto& [obj_id, count] : counts) {
        targets.push_back(TestTarget{scene_id, im_id, obj_id, count});
      }
    }
  }
  return targets;
}

EvalObject LoadObject(const BopPaths& paths, const EvalOptions& options, int obj_id,
                      const ModelInfo& info, bool need_faces) {
  EvalObject obj;
  obj.model_path = paths.ModelPath(obj_id, options.models_dir);
  if (!fs::exists(obj.model_path)) {
    throw InputError(obj.model_path,
                     "model of object " + std::to_string(obj_id) + " (a target) not found");
  }
  Mesh mesh = LoadMesh(obj.model_path);
  if (need_faces && mesh.faces.empty()) {
    throw InputError(obj.model_path, "the model has no faces; VSD renders surfaces");
  }
  obj.points_mm.reserve(mesh.vertices.size());
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = Eigen::Vector3d::Constant(-kInf);
  for (const Eigen::Vector3f& v : mesh.vertices) {
    const Vec3 p = v.cast<double>();
    obj.points_mm.push_back(p);
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  obj.point_index = std::make_shared<const ModelPointIndex>(obj.points_mm);
  obj.diameter_mm = BopMillimetres(info.diameter_m);
  obj.symmetries = SymmetryTransformations(info, options.max_sym_disc_step);
  obj.symmetric = info.IsSymmetric();
  // BOP models and models_info are in millimetres; a model in metres would make every error
  // 1000x off. Compare the vertex extent with the diameter (any extent is at most d).
  const double extent = (hi - lo).norm();
  if (!(extent <= 5.0 * obj.diameter_mm && extent >= 0.05 * obj.diameter_mm)) {
    std::ostringstream msg;
    msg << "vertex bounding-box diagonal " << extent << " does not match the models_info "
        << "diameter " << obj.diameter_mm << " mm of object " << obj_id
        << " (BOP models are in millimetres)";
    throw InputError(obj.model_path, msg.str());
  }
  if (need_faces) obj.vsd_model = std::make_shared<const VsdModel>(std::move(mesh));
  return obj;
}

int ImageWidthOf(const BopPaths& paths, int scene_id, int im_id, double depth_scale) {
  const fs::path rgb = paths.RgbPath(scene_id, im_id);
  if (fs::exists(rgb)) return ReadColorImage(rgb).cols;
  const fs::path depth = paths.DepthPath(scene_id, im_id);
  if (fs::exists(depth)) return ReadDepthImage(depth, depth_scale).cols;
  throw InputError(rgb,
                   "cannot determine the image width (no rgb or depth image); pass "
                   "--im-width");
}

using TargetsByImage = std::map<int, std::map<int, std::map<int, int>>>;  // scene, im, obj

// Every estimate's object and every target's object must be in models_info. Returns the
// target objects.
std::set<int> CheckObjects(const std::vector<PoseEstimate>& estimates,
                           const TargetsByImage& targets_org, const ModelsInfo& models_info,
                           const fs::path& models_info_path, const EvalOptions& options) {
  for (const PoseEstimate& est : estimates) {
    if (!models_info.count(est.obj_id)) {
      throw InputError(ResultsName(options), "estimate for object " + std::to_string(est.obj_id) +
                                                 " (scene " + std::to_string(est.scene_id) +
                                                 ", image " + std::to_string(est.im_id) +
                                                 ") which is not in " + models_info_path.string());
    }
  }
  std::set<int> target_obj_ids;
  for (const auto& [scene_id, ims] : targets_org) {
    for (const auto& [im_id, objs] : ims) {
      for (const auto& [obj_id, count] : objs) {
        target_obj_ids.insert(obj_id);
        if (!models_info.count(obj_id)) {
          throw InputError(models_info_path, "object " + std::to_string(obj_id) +
                                                 " (a target of scene " + std::to_string(scene_id) +
                                                 ") is missing");
        }
      }
    }
  }

  return target_obj_ids;
}

// Image tasks with their targets, valid GT and kept estimates (by (scene, image, object) in
// file order).
std::vector<ImageTask> BuildImageTasks(const BopPaths& paths, const TargetsByImage& targets_org,
                                       const std::vector<PoseEstimate>& estimates) {
  std::map<std::tuple<int, int, int>, std::vector<size_t>> ests_org;
  for (size_t i = 0; i < estimates.size(); ++i) {
    const PoseEstimate& e = estimates[i];
    ests_org[{e.scene_id, e.im_id, e.obj_id}].push_back(i);
  }

  std::vector<ImageTask> tasks;
  for (const auto& [scene_id, ims] : targets_org) {
    const fs::path scene_dir = paths.SceneDir(scene_id);
    const fs::path gt_path = scene_dir / "scene_gt.json";
    const fs::path camera_path = scene_dir / "scene_camera.json";
    const fs::path info_path = scene_dir / "scene_gt_info.json";
    const SceneGt scene_gt = ReadSceneGt(gt_path);
    const SceneCameras cameras = ReadSceneCamera(camera_path);
    const SceneGtInfo gt_info = ReadSceneGtInfo(info_path);
    for (const auto& [im_id, objs] : ims) {
      const auto gt_it = scene_gt.find(im_id);
      if (gt_it == scene_gt.end()) {
        throw InputError(gt_path, "image " + std::to_string(im_id) + " (a target) is missing");
      }
      const auto cam_it = cameras.find(im_id);
      if (cam_it == cameras.end()) {
        throw InputError(camera_path, "image " + std::to_string(im_id) + " (a target) is missing");
      }
      const auto info_it = gt_info.find(im_id);
      if (info_it == gt_info.end() || info_it->second.size() != gt_it->second.size()) {
        throw InputError(info_path, "image " + std::to_string(im_id) +
                                        " is missing or has a different number of instances "
                                        "than scene_gt.json");
      }
      const std::vector<BopGtInstance>& im_gt = gt_it->second;
      const std::vector<bool> valid =
          ValidGtMask(im_gt, info_it->second, {objs.begin(), objs.end()});
      ImageTask task;
      task.scene_id = scene_id;
      task.im_id = im_id;
      task.k = cam_it->second.K;
      task.depth_scale = cam_it->second.depth_scale;
      task.depth_path = paths.DepthPath(scene_id, im_id);
      for (const auto& [obj_id, inst_count] : objs) {
        TargetTask target;
        target.obj_id = obj_id;
        target.inst_count = inst_count;
        for (size_t g = 0; g < im_gt.size(); ++g) {
          if (im_gt[g].obj_id == obj_id && valid[g]) {
            target.valid_gt_ids.push_back(static_cast<int>(g));
            target.gt_poses.push_back(ToPoseMm(im_gt[g].cam_from_obj));
          }
        }
        const auto est_it = ests_org.find({scene_id, im_id, obj_id});
        if (est_it != ests_org.end()) {
          std::vector<double> scores;
          for (const size_t i : est_it->second) scores.push_back(estimates[i].score);
          for (const size_t pos : SelectTopEstimates(scores, inst_count)) {
            const size_t i = est_it->second[pos];
            target.kept.push_back(i);
            target.est_poses.push_back(ToPoseMm(estimates[i].cam_from_obj));
          }
        }
        task.targets.push_back(std::move(target));
      }
      tasks.push_back(std::move(task));
    }
  }
  return tasks;
}

// VSD needs the scene depth of every target image: without any it is skipped (a notice),
// with only some it is an error.
bool VsdEvaluable(const EvalOptions& options, const std::vector<ImageTask>& tasks,
                  EvalReport& report) {
  bool vsd = options.vsd;
  if (!options.vsd) {
    report.notices.push_back("VSD disabled by option; AR = mean(AR_MSSD, AR_MSPD)");
  } else {
    size_t with_depth = 0;
    const ImageTask* first_missing = nullptr;
    for (const ImageTask& task : tasks) {
      if (fs::exists(task.depth_path)) {
        ++with_depth;
      } else if (first_missing == nullptr) {
        first_missing = &task;
      }
    }
    if (with_depth == 0) {
      vsd = false;
      report.notices.push_back("no depth images (" + tasks.front().depth_path.string() +
                               " and the others are absent): VSD skipped, AR (MSSD+MSPD) = "
                               "mean(AR_MSSD, AR_MSPD)");
    } else if (first_missing != nullptr) {
      throw InputError(first_missing->depth_path,
                       "depth image missing (other images of the split have depth; VSD needs "
                       "all, or pass --no-vsd)");
    }
  }
  return vsd;
}

// Errors, in parallel over images; each image writes only its own task. The first failed
// image (in task order) is rethrown once all are done.
void ComputeErrors(std::vector<ImageTask>& tasks, const std::map<int, EvalObject>& objects,
                   bool vsd, const EvalOptions& options) {
  const std::array<double, kNumTh> taus = BopFractionThresholds();
  int threads =
      options.threads > 0 ? options.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, std::max<int>(1, static_cast<int>(tasks.size())));
  std::vector<std::exception_ptr> failures(tasks.size());
  size_t done = 0;
  std::mutex progress_mutex;
  ParallelFor(static_cast<int>(tasks.size()), threads, [&](int i) {
    try {
      ProcessImage(tasks[i], objects, vsd, options.vsd_delta_mm, taus);
    } catch (...) {
      failures[i] = std::current_exception();
    }
    if (options.progress) {
      const std::lock_guard<std::mutex> lock(progress_mutex);
      options.progress(++done, tasks.size());
    }
  });
  for (const std::exception_ptr& failure : failures) {
    if (failure) std::rethrow_exception(failure);
  }
}

// The counts and per-instance lists of one target; its normalised MSSD and MSPD per pair.
Tally TallyTarget(const TargetTask& target, const EvalObject& obj, bool vsd, double mspd_factor,
                  std::vector<double>& mssd, std::vector<double>& mspd) {
  const std::array<double, kNumTh> fraction_th = BopFractionThresholds();
  const std::array<double, kNumTh> mspd_th = BopMspdThresholdsPx();
  const int ne = static_cast<int>(target.kept.size());
  const int ng = static_cast<int>(target.valid_gt_ids.size());
  const size_t pairs = target.errors.size();
  Tally t;
  t.gt = ng;
  t.estimates = ne;
  // eval_calc_scores normalisation: e / diameter, (640 / width) * e.
  mssd.assign(pairs, 0.0);
  mspd.assign(pairs, 0.0);
  std::vector<double> vsd_tau(pairs);
  for (size_t i = 0; i < pairs; ++i) {
    mssd[i] = target.errors[i].mssd_mm / obj.diameter_mm;
    mspd[i] = mspd_factor * target.errors[i].mspd_px;
  }
  for (int k = 0; k < kNumTh; ++k) {
    t.mssd_tp[k] = CountMatches(mssd, ne, ng, fraction_th[k]);
    t.mspd_tp[k] = CountMatches(mspd, ne, ng, mspd_th[k]);
  }
  if (vsd) {
    for (int tau = 0; tau < kNumTh; ++tau) {
      for (size_t i = 0; i < pairs; ++i) vsd_tau[i] = target.errors[i].vsd[tau];
      for (int k = 0; k < kNumTh; ++k) {
        t.vsd_tp[tau * kNumTh + k] = CountMatches(vsd_tau, ne, ng, fraction_th[k]);
      }
    }
  }
  for (int g = 0; g < ng; ++g) {
    const int e = target.assigned[g];
    if (e < 0) {
      ++t.missing;
      t.add_m.push_back(kInf);
      t.adds_m.push_back(kInf);
      continue;
    }
    const PairErrors& pe = target.errors[static_cast<size_t>(e) * ng + g];
    t.add_m.push_back(pe.add_raw_mm / 1000.0);  // the AUC is not gated
    t.adds_m.push_back(pe.adds_raw_mm / 1000.0);
    const double add_for_object = obj.symmetric ? pe.adds_mm : pe.add_mm;
    if (add_for_object / obj.diameter_mm < 0.1) ++t.add01d_ok;
    t.re_deg.push_back(pe.re_deg);
    t.te_cm.push_back(pe.te_mm / 10.0);
  }
  return t;
}

// Motion key: the top estimate against the track's instance (the lowest valid gt_id).
MotionKey MotionKeyOf(const TargetTask& target, const std::vector<double>& mssd,
                      const std::vector<double>& mspd) {
  const int ne = static_cast<int>(target.kept.size());
  const int ng = static_cast<int>(target.valid_gt_ids.size());
  MotionKey key;
  if (ne > 0 && ng > 0) {
    key.has_estimate = true;
    key.mssd_norm = mssd[0];
    key.mspd_norm = mspd[0];
    key.est = target.est_poses[0];
    key.gt = target.gt_poses[0];
  }
  return key;
}

// Tallies overall, per object and per scene; reduction in (scene, image, object) order, then
// the Motion pairs of each (scene, object) track.
struct Tallies {
  Tally overall;
  std::map<int, Tally> per_object, per_scene;
};

Tallies Reduce(const std::vector<ImageTask>& tasks, const std::map<int, EvalObject>& objects,
               bool vsd, double mspd_factor) {
  Tallies out;
  Tally& overall = out.overall;
  std::map<int, Tally>& per_object = out.per_object;
  std::map<int, Tally>& per_scene = out.per_scene;
  std::map<std::pair<int, int>, std::vector<MotionKey>> tracks;  // (scene, obj) -> keys by im
  for (const ImageTask& task : tasks) {
    for (const TargetTask& target : task.targets) {
      std::vector<double> mssd, mspd;
      const Tally t = TallyTarget(target, objects.at(target.obj_id), vsd, mspd_factor, mssd, mspd);
      overall.Merge(t);
      per_object[target.obj_id].Merge(t);
      per_scene[task.scene_id].Merge(t);
      tracks[{task.scene_id, target.obj_id}].push_back(MotionKeyOf(target, mssd, mspd));
    }
  }
  for (const auto& [track, keys] : tracks) {
    const auto [scene_id, obj_id] = track;
    if (keys.size() < 2) continue;
    Tally m;
    for (int i = 0; i < 3; ++i) {
      m.motion_pairs[i] = static_cast<int64_t>(keys.size()) - 1;
      m.motion_ok[i] = CountMotionPairs(keys, kMotionThresholds[i], objects.at(obj_id).diameter_mm);
    }
    overall.MergeCounts(m);
    per_object[obj_id].MergeCounts(m);
    per_scene[scene_id].MergeCounts(m);
  }
  return out;
}

// Percentile bootstrap over scenes (resampled with replacement).
void Bootstrap(const std::map<int, Tally>& per_scene, bool vsd, const EvalOptions& options,
               EvalReport& report) {
  if (options.bootstrap_samples > 0 && !per_scene.empty()) {
    std::vector<const Tally*> scenes;
    for (const auto& [scene_id, t] : per_scene) scenes.push_back(&t);
    std::vector<double> ar_samples, motion_samples;
    for (int b = 0; b < options.bootstrap_samples; ++b) {
      Rng rng(options.seed, static_cast<uint64_t>(b), "eval-bootstrap");
      Tally sum;
      for (size_t i = 0; i < scenes.size(); ++i)
        sum.MergeCounts(*scenes[rng.UniformInt(scenes.size())]);
      ar_samples.push_back(ComputeAr(sum, vsd).ar);
      motion_samples.push_back(sum.motion_pairs[kMotionHeadline] > 0
                                   ? static_cast<double>(sum.motion_ok[kMotionHeadline]) /
                                         static_cast<double>(sum.motion_pairs[kMotionHeadline])
                                   : std::numeric_limits<double>::quiet_NaN());
    }
    report.ar_ci95 = IntervalOf(ar_samples);
    report.motion50_ci95 = IntervalOf(motion_samples);
  }
}

// BOP's average time per image: every CSV row counts; -1 if any time is unknown.
double AverageTimePerImage(const std::vector<PoseEstimate>& estimates) {
  std::map<std::pair<int, int>, double> times;
  std::vector<double> time_values;
  bool times_available = !estimates.empty();
  for (const PoseEstimate& e : estimates) {
    if (e.time_s < 0) {
      times_available = false;
      break;
    }
    if (times.emplace(std::make_pair(e.scene_id, e.im_id), e.time_s).second) {
      time_values.push_back(e.time_s);
    }
  }
  return times_available ? NumpyMean(time_values) : -1.0;
}

}  // namespace

std::string EvalOptions::Validate() const {
  if (split.empty()) return "split must not be empty";
  if (models_dir.empty()) return "models_dir must not be empty";
  if (im_width < 0) return "im_width must be >= 0 (0 = from the first image)";
  if (threads < 0) return "threads must be >= 0 (0 = all cores)";
  if (bootstrap_samples < 0) return "bootstrap_samples must be >= 0";
  if (!(vsd_delta_mm > 0) || !std::isfinite(vsd_delta_mm)) return "vsd_delta_mm must be > 0";
  if (!(max_sym_disc_step > 0) || !(max_sym_disc_step <= 1)) {
    return "max_sym_disc_step must be in (0, 1]";
  }
  return {};
}

EvalReport Evaluate(const fs::path& dataset_root, const std::vector<PoseEstimate>& estimates,
                    const EvalOptions& options) {
  if (const std::string why = options.Validate(); !why.empty()) throw OptionsError(why);
  EvalReport report;
  EvalSettings& settings = report.settings;
  settings.dataset = dataset_root;
  settings.split = options.split;
  settings.models_dir = options.models_dir;
  settings.vsd_requested = options.vsd;
  settings.vsd_delta_mm = options.vsd_delta_mm;
  settings.max_sym_disc_step = options.max_sym_disc_step;
  settings.bootstrap_samples = options.bootstrap_samples;
  settings.seed = options.seed;

  BopPaths paths;
  paths.root = dataset_root;
  paths.split = options.split;
  if (!fs::is_directory(dataset_root)) throw InputError(dataset_root, "dataset folder not found");
  if (!fs::is_directory(dataset_root / options.split)) {
    throw InputError(dataset_root / options.split, "split folder not found");
  }

  // Targets organised as eval_calc_errors does (a repeated (scene, image, object) replaces the
  // earlier entry).
  const std::vector<TestTarget> target_rows = LoadTargets(paths, options, settings);
  TargetsByImage targets_org;
  for (const TestTarget& t : target_rows) {
    targets_org[t.scene_id][t.im_id][t.obj_id] = t.inst_count;
  }
  if (targets_org.empty()) throw InputError(settings.targets_path, "no targets");

  const fs::path models_info_path = paths.ModelsInfoPath(options.models_dir);
  const ModelsInfo models_info = ReadModelsInfo(models_info_path);
  const std::set<int> target_obj_ids =
      CheckObjects(estimates, targets_org, models_info, models_info_path, options);

  std::vector<ImageTask> tasks = BuildImageTasks(paths, targets_org, estimates);
  report.num_targets = static_cast<int64_t>(target_rows.size());
  report.num_target_images = static_cast<int64_t>(tasks.size());
  report.num_estimates_input = static_cast<int64_t>(estimates.size());

  const bool vsd = VsdEvaluable(options, tasks, report);
  report.vsd_evaluated = vsd;

  // Objects of the targets.
  std::map<int, EvalObject> objects;
  for (const int obj_id : target_obj_ids) {
    objects.emplace(obj_id, LoadObject(paths, options, obj_id, models_info.at(obj_id), vsd));
  }

  // Image width for MSPD normalisation (BOP: the dataset's image size).
  if (options.im_width > 0) {
    settings.im_width = options.im_width;
  } else {
    settings.im_width =
        ImageWidthOf(paths, tasks.front().scene_id, tasks.front().im_id, tasks.front().depth_scale);
    settings.im_width_from_image = true;
  }
  const double mspd_factor = 640.0 / static_cast<double>(settings.im_width);

  ComputeErrors(tasks, objects, vsd, options);

  const Tallies tallies = Reduce(tasks, objects, vsd, mspd_factor);
  const Tally& overall = tallies.overall;
  const std::map<int, Tally>& per_object = tallies.per_object;
  const std::map<int, Tally>& per_scene = tallies.per_scene;
  report.overall = Finalize(overall, vsd);
  for (const auto& [obj_id, t] : per_object) report.per_object[obj_id] = Finalize(t, vsd);
  for (const auto& [scene_id, t] : per_scene) report.per_scene[scene_id] = Finalize(t, vsd);
  report.num_estimates_evaluated = overall.estimates;
  report.num_estimates_ignored = report.num_estimates_input - overall.estimates;

  Bootstrap(per_scene, vsd, options, report);

  report.average_time_per_image_s = AverageTimePerImage(estimates);
  return report;
}

}  // namespace grcpose
