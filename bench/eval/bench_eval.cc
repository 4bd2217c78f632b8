// Benchmark of `grcpose eval` (issue 3): 1,000 estimates on 640 x 480 images with VSD.
//
// The dataset is a synthetic BOP split (5 scenes x 20 frames, objects 1-5 including the
// continuously symmetric object 4) whose scenes are copied 10 times under new scene ids:
// 1,000 target images, one estimate each (the GT perturbed by up to 5 deg and 10 mm). It is
// written once under <temp>/grcpose-bench-eval and reused.
//
//   build/bench/eval/bench_eval --benchmark_filter=Evaluate
//
// BM_Evaluate/threads:N/vsd:V reports the wall time of one Evaluate call (errors, VSD renders
// when V = 1, matching, scores, 1000 bootstrap resamples); BM_MssdMspd, BM_AddS and
// BM_VsdOneEstimate time the per-estimate pieces.

#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "grcpose/core/rng.h"
#include "grcpose/eval/evaluator.h"
#include "grcpose/eval/pose_errors.h"
#include "grcpose/eval/symmetries.h"
#include "grcpose/io/bop.h"
#include "grcpose/io/image_io.h"
#include "grcpose/mesh/mesh.h"
#include "grcpose/synth/dataset.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;

constexpr int kBaseScenes = 5, kFrames = 20, kCopies = 10;

Vec3 UnitVector(Rng& rng) {
  Vec3 v(rng.Normal(), rng.Normal(), rng.Normal());
  while (v.norm() < 1e-9) v = Vec3(rng.Normal(), rng.Normal(), rng.Normal());
  return v.normalized();
}

// <temp>/grcpose-bench-eval/data: the 1,000-image split (built once).
fs::path BenchDataset() {
  const fs::path dir = fs::temp_directory_path() / "grcpose-bench-eval";
  const fs::path data = dir / "data";
  const fs::path done = dir / "complete-v1";
  if (fs::exists(done)) return data;
  fs::remove_all(dir);
  const fs::path base = dir / "base";
  SynthOptions options;
  options.seed = 2024;
  options.num_scenes = kBaseScenes;
  options.frames_per_scene = kFrames;
  options.width = 640;
  options.height = 480;
  options.num_threads = 1;
  WriteSyntheticDataset(options, base);
  fs::create_directories(data / "test");
  fs::copy(base / "models_eval", data / "models_eval", fs::copy_options::recursive);
  BopPaths base_paths, paths;
  base_paths.root = base;
  paths.root = data;
  std::vector<TestTarget> targets;
  const std::vector<TestTarget> base_targets = ReadTestTargets(base_paths.TestTargetsPath());
  for (int copy = 0; copy < kCopies; ++copy) {
    for (int s = 0; s < kBaseScenes; ++s) {
      const int scene = copy * kBaseScenes + s;
      const fs::path to = paths.SceneDir(scene);
      fs::create_directories(to);
      for (const char* name : {"rgb", "depth"}) {
        fs::copy(base_paths.SceneDir(s) / name, to / name, fs::copy_options::recursive);
      }
      for (const char* name : {"scene_gt.json", "scene_camera.json", "scene_gt_info.json"}) {
        fs::copy_file(base_paths.SceneDir(s) / name, to / name);
      }
    }
    for (TestTarget t : base_targets) {
      t.scene_id += copy * kBaseScenes;
      targets.push_back(t);
    }
  }
  WriteTestTargets(targets, paths.TestTargetsPath());
  std::ofstream(done.string()) << "ok\n";
  return data;
}

// One estimate per target image: the GT moved by up to 5 deg and 10 mm.
const std::vector<PoseEstimate>& BenchEstimates() {
  static const std::vector<PoseEstimate> estimates = [] {
    const fs::path data = BenchDataset();
    BopPaths paths;
    paths.root = data;
    std::vector<PoseEstimate> out;
    for (const int scene_id : paths.SceneIds()) {
      for (const auto& [im_id, gts] : ReadSceneGt(paths.SceneGtPath(scene_id))) {
        Rng rng(7, static_cast<uint64_t>(scene_id * 100000 + im_id), "bench-eval");
        PoseEstimate e;
        e.scene_id = scene_id;
        e.im_id = im_id;
        e.obj_id = gts.at(0).obj_id;
        e.score = rng.Uniform();
        e.time_s = 0.02;
        e.cam_from_obj = gts.at(0).cam_from_obj;
        e.cam_from_obj.rotation =
            e.cam_from_obj.rotation *
            Eigen::AngleAxisd(rng.Uniform(0, 5) * std::numbers::pi / 180, UnitVector(rng))
                .toRotationMatrix();
        e.cam_from_obj.translation += rng.Uniform(0, 0.010) * UnitVector(rng);
        out.push_back(e);
      }
    }
    return out;
  }();
  return estimates;
}

void BM_Evaluate(benchmark::State& state) {
  const fs::path data = BenchDataset();
  const std::vector<PoseEstimate>& estimates = BenchEstimates();
  EvalOptions options;
  options.threads = static_cast<int>(state.range(0));
  options.vsd = state.range(1) != 0;
  EvalReport report;
  for (auto _ : state) {
    report = Evaluate(data, estimates, options);
  }
  if (report.vsd_evaluated != options.vsd || report.num_estimates_evaluated != 1000) {
    state.SkipWithError("the benchmark dataset is not 1,000 estimates");
  }
  state.counters["estimates"] = static_cast<double>(report.num_estimates_evaluated);
  state.counters["AR"] = report.overall.ar;
  state.counters["AR_VSD"] = report.overall.ar_vsd.value_or(-1.0);
  state.counters["M50"] = report.overall.motion[2].value.value_or(-1.0);
}
BENCHMARK(BM_Evaluate)
    ->ArgNames({"threads", "vsd"})
    ->Args({1, 1})
    ->Args({2, 1})
    ->Args({1, 0})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

// Per-estimate pieces on object `obj_id` of the benchmark dataset.
struct PieceFixture {
  Mesh mesh;
  std::vector<Vec3> pts;
  std::vector<SymmetryTransform> syms;
  double diameter_mm = 0;
  Mat3 k;
  PoseMm gt, est;
  explicit PieceFixture(int obj_id) {
    const fs::path data = BenchDataset();
    BopPaths paths;
    paths.root = data;
    mesh = LoadMesh(paths.ModelPath(obj_id, "models_eval"));
    for (const auto& v : mesh.vertices) pts.push_back(v.cast<double>());
    const ModelInfo info = ReadModelsInfo(paths.ModelsInfoPath("models_eval")).at(obj_id);
    syms = SymmetryTransformations(info);
    diameter_mm = info.diameter_m * 1000;
    k << 576, 0, 320, 0, 576, 240, 0, 0, 1;
    gt.translation_mm = Vec3(10, -5, 500);
    est.rotation = Eigen::AngleAxisd(0.05, Vec3(1, 2, 3).normalized()).toRotationMatrix();
    est.translation_mm = Vec3(14, -2, 507);
  }
};

void BM_MssdMspd(benchmark::State& state) {
  const PieceFixture f(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    const EstimatePoseErrors errors(f.est, f.pts, f.diameter_mm, f.syms);
    benchmark::DoNotOptimize(errors.Mssd(f.gt));
    benchmark::DoNotOptimize(errors.Mspd(f.gt, f.k));
  }
  state.counters["vertices"] = static_cast<double>(f.pts.size());
  state.counters["symmetries"] = static_cast<double>(f.syms.size());
}
BENCHMARK(BM_MssdMspd)->ArgName("obj")->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond);

void BM_AddS(benchmark::State& state) {
  const PieceFixture f(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    const EstimatePoseErrors errors(f.est, f.pts, f.diameter_mm, f.syms);
    benchmark::DoNotOptimize(errors.AddS(f.gt));
  }
}
BENCHMARK(BM_AddS)->ArgName("obj")->Arg(1)->Unit(benchmark::kMillisecond);

void BM_VsdOneEstimate(benchmark::State& state) {
  const PieceFixture f(static_cast<int>(state.range(0)));
  const PinholeCamera camera = PinholeCamera::FromK(f.k, 640, 480);
  const DistanceConverter conv(f.k, 640, 480);
  const VsdModel model(f.mesh);
  const RenderedDistance gt = RenderDistance(model, f.gt, camera, conv);
  cv::Mat test(480, 640, CV_64F, cv::Scalar(0.0));
  gt.dist.copyTo(test(gt.box));
  for (auto _ : state) {
    const RenderedDistance est = RenderDistance(model, f.est, camera, conv);
    benchmark::DoNotOptimize(
        VsdFromDistances(test, gt, est, f.diameter_mm, kVsdDeltaMm, BopFractionThresholds()));
  }
}
BENCHMARK(BM_VsdOneEstimate)->ArgName("obj")->Arg(1)->Unit(benchmark::kMillisecond);

// Reading and converting one test depth image (PNG decode included), as VSD does per image.
void BM_ReadTestDepth(benchmark::State& state) {
  BopPaths paths;
  paths.root = BenchDataset();
  const fs::path depth = paths.DepthPath(0, 0);
  for (auto _ : state) {
    benchmark::DoNotOptimize(BopDepthMm(ReadDepthPngValues(depth), 1.0));
  }
}
BENCHMARK(BM_ReadTestDepth)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace grcpose

