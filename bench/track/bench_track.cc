// Per-frame GRC-Pose and causal tracking throughput on 640x480 RGB-D frames at K = 64 (issues 4
// and 5). Counters give the per-stage breakdown in milliseconds per frame.
//
//   build/bench/track/bench_track --benchmark_counters_tabular=true

#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <vector>

#include "grcpose/features/descriptor.h"
#include "grcpose/features/template_bank.h"
#include "grcpose/track/frame_estimator.h"
#include "grcpose/track/multi_tracker.h"
#include "grcpose/track/tracker.h"
#include "track/track_testing.h"

namespace grcpose {
namespace {

Sim3d PoseAt(int t) {
  Sim3d p;
  p.rotation = So3Exp(Vec3(0.3 + 0.04 * t, -0.5 + 0.03 * t, 0.2 - 0.02 * t));
  p.translation = Vec3(0.02 * std::sin(0.2 * t), -0.01, 0.6 + 0.003 * t);
  return p;
}

struct Scene {
  Scene() {
    Rng rng(3);
    mesh = testing::MakeTexturedBox(rng, Vec3(0.09, 0.14, 0.06), 48);
    object = testing::OnboardTestObject(mesh);
    bank = TemplateBank::Build(object, extractor);
    const PinholeCamera camera = testing::TestCamera(640, 480);
    for (int t = 0; t < 30; ++t) {
      frames.push_back(testing::RenderTestFrame(mesh, PoseAt(t), camera, t, DepthKind::kMeasured));
    }
  }
  Mesh mesh;
  OnboardedObject object;
  BuiltinDescriptorExtractor extractor;
  TemplateBank bank;
  std::vector<FrameInput> frames;
};

const Scene& GetScene() {
  static const Scene scene;
  return scene;
}

void BM_FrameEstimateK64(benchmark::State& state) {
  const Scene& scene = GetScene();
  FrameEstimatorOptions options;
  options.top_k = 64;
  options.num_threads = static_cast<int>(state.range(0));
  const FrameEstimator estimator(options, scene.object, scene.bank);
  FrameDiagnostics sum;
  double ms_descriptors = 0;
  int n = 0;
  for (auto _ : state) {
    const FrameInput& frame = scene.frames[n % scene.frames.size()];
    const auto t0 = std::chrono::steady_clock::now();
    const DenseDescriptors descriptors =
        scene.extractor.Extract(frame.bgr, frame.mask, frame.frame_index);
    ms_descriptors +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const FrameEstimate estimate = estimator.Estimate(frame, descriptors);
    benchmark::DoNotOptimize(estimate.best);
    const FrameDiagnostics& d = estimate.diagnostics;
    sum.ms_observation += d.ms_observation;
    sum.ms_retrieval += d.ms_retrieval;
    sum.ms_frame_setup += d.ms_frame_setup;
    sum.ms_geometric += d.ms_geometric;
    sum.ms_pool += d.ms_pool;
    sum.ms_parents += d.ms_parents;
    sum.ms_dedup += d.ms_dedup;
    sum.ms_evidence += d.ms_evidence;
    sum.ms_matching += d.ms_matching;
    sum.ms_solving += d.ms_solving;
    sum.ms_emission += d.ms_emission;
    sum.ms_refine += d.ms_refine;
    sum.ms_refine_modes += d.ms_refine_modes;
    ++n;
  }
  state.counters["descr_ms"] = ms_descriptors / n;
  state.counters["obs_ms"] = sum.ms_observation / n;
  state.counters["retr_ms"] = sum.ms_retrieval / n;
  state.counters["setup_ms"] = sum.ms_frame_setup / n;
  state.counters["geom_ms"] = sum.ms_geometric / n;
  state.counters["pool_ms"] = sum.ms_pool / n;
  state.counters["parents_ms"] = sum.ms_parents / n;
  state.counters["dedup_ms"] = sum.ms_dedup / n;
  state.counters["evid_ms"] = sum.ms_evidence / n;
  // Matching, solving and emission are summed over workers (CPU time, not wall time).
  state.counters["match_ms"] = sum.ms_matching / n;
  state.counters["solve_ms"] = sum.ms_solving / n;
  state.counters["emit_ms"] = sum.ms_emission / n;
  state.counters["refine_ms"] = sum.ms_refine / n;
  state.counters["refine_modes_ms"] = sum.ms_refine_modes / n;
}
BENCHMARK(BM_FrameEstimateK64)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_CausalTrackingK64(benchmark::State& state) {
  const Scene& scene = GetScene();
  TrackerOptions options;
  options.frame.top_k = 64;
  options.frame.num_threads = static_cast<int>(state.range(0));
  BuiltinDescriptorOptions descriptor_options;
  descriptor_options.num_threads = options.frame.num_threads;
  const BuiltinDescriptorExtractor extractor(descriptor_options);
  int frames = 0;
  double ms_motion = 0, ms_filter = 0, ms_memory = 0, ms_descriptors = 0, ms_frame = 0;
  for (auto _ : state) {
    Tracker tracker(options, scene.object, scene.bank, extractor);
    for (const FrameInput& frame : scene.frames) {
      const StepResult s = tracker.Step(frame);
      benchmark::DoNotOptimize(s.confidence);
      ms_motion += s.ms_motion;
      ms_filter += s.ms_filter;
      ms_memory += s.ms_memory;
      ms_descriptors += s.ms_descriptors;
      ms_frame += s.ms_frame;
      ++frames;
    }
  }
  state.counters["frames_per_s"] = benchmark::Counter(frames, benchmark::Counter::kIsRate);
  state.counters["motion_ms"] = ms_motion / frames;
  state.counters["filter_ms"] = ms_filter / frames;
  state.counters["memory_ms"] = ms_memory / frames;
  state.counters["descr_ms"] = ms_descriptors / frames;
  state.counters["estimate_ms"] = ms_frame / frames;  // FrameEstimator::Estimate, wall time
}
BENCHMARK(BM_CausalTrackingK64)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

// N objects of one video: MultiTracker (one shared ObjectModel, the objects stepped in parallel
// on 2 threads) against N separate trackers run one after the other on 1 thread each. Counter:
// object_frames_per_s. The objects are N copies of the box (same mask), so the work per object
// is the same in both.
std::shared_ptr<const ObjectModel> SharedBoxModel() {
  static const std::shared_ptr<const ObjectModel> model =
      ObjectModel::FromMesh(GetScene().mesh, ObjectModelOptions{});
  return model;
}

void BM_MultiTracker(benchmark::State& state) {
  const Scene& scene = GetScene();
  const int n = static_cast<int>(state.range(0));
  const bool together = state.range(1) != 0;
  TrackerOptions base;
  base.frame.top_k = 64;
  const auto model = SharedBoxModel();
  int object_frames = 0;
  for (auto _ : state) {
    if (together) {
      MultiTracker multi(std::vector<std::shared_ptr<const ObjectModel>>(n, model),
                         DepthKind::kMeasured, base, 2);
      for (const FrameInput& frame : scene.frames) {
        benchmark::DoNotOptimize(multi.Step(frame, std::vector<cv::Mat>(n, frame.mask)));
        object_frames += n;
      }
    } else {
      for (int i = 0; i < n; ++i) {
        Tracker tracker(model, DeriveTrackerOptions(*model, DepthKind::kMeasured, base));
        for (const FrameInput& frame : scene.frames) {
          benchmark::DoNotOptimize(tracker.Step(frame).confidence);
          ++object_frames;
        }
      }
    }
  }
  state.counters["object_frames_per_s"] =
      benchmark::Counter(object_frames, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_MultiTracker)
    ->ArgsProduct({{1, 2, 4}, {0, 1}})
    ->ArgNames({"objects", "multi"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
}  // namespace grcpose
