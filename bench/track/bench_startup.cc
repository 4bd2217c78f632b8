// Start-up cost of a track (issue 13 item 4): ObjectModel::FromMesh on the shared YCB mustard
// bottle (onboarding and the 162-view template bank), built from scratch and loaded from its cache.
// Counters give onboarding and template-bank time separately (ms). GRCPOSE_BENCH_MESH=<file>
// measures another mesh instead, as a generated mesh (MeshKind::kGenerated).
//
//   build/bench/track/bench_startup --benchmark_counters_tabular=true

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "grcpose/mesh/mesh.h"
#include "grcpose/mesh/onboarding.h"
#include "grcpose/track/object_model.h"

namespace grcpose {
namespace {

const char* OtherMesh() { return std::getenv("GRCPOSE_BENCH_MESH"); }

const std::filesystem::path& MeshPath() {
  static const std::filesystem::path path =
      OtherMesh() != nullptr ? std::filesystem::path(OtherMesh())
                             : std::filesystem::path(GRCPOSE_SHARED_DATA_DIR) /
                                   "meshes/ycb_mustard_bottle/mustard_bottle.obj";
  return path;
}

MeshKind Kind() { return OtherMesh() != nullptr ? MeshKind::kGenerated : MeshKind::kMetricCad; }

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Onboarding alone and the whole model (onboarding + template bank + extractor), per thread count.
void BM_ObjectModelBuild(benchmark::State& state) {
  const Mesh mesh = LoadMesh(MeshPath());
  ObjectModelOptions options;
  options.kind = Kind();
  options.descriptor_threads = static_cast<int>(state.range(0));
  double ms_onboarding = 0, ms_total = 0;
  int n = 0;
  for (auto _ : state) {
    auto t0 = std::chrono::steady_clock::now();
    const OnboardedObject object = OnboardMesh(mesh, OnboardingOptions{}, MeshPath());
    benchmark::DoNotOptimize(object.diameter_m);
    ms_onboarding += MsSince(t0);
    t0 = std::chrono::steady_clock::now();
    const auto model = ObjectModel::FromMesh(mesh, options, MeshPath());
    benchmark::DoNotOptimize(model.get());
    ms_total += MsSince(t0);
    ++n;
  }
  state.counters["onboarding_ms"] = ms_onboarding / n;
  state.counters["model_ms"] = ms_total / n;
  state.counters["bank_ms"] = (ms_total - ms_onboarding) / n;
}
BENCHMARK(BM_ObjectModelBuild)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_ObjectModelFromCache(benchmark::State& state) {
  ObjectModelOptions options;
  options.kind = Kind();
  options.cache_path = std::filesystem::temp_directory_path() /
                       ("grcpose-bench-startup-" + std::to_string(::getpid()) + ".grcpose-model");
  ObjectModel::FromMesh(MeshPath(), options);  // writes the cache
  for (auto _ : state) {
    const auto model = ObjectModel::FromMesh(MeshPath(), options);
    benchmark::DoNotOptimize(model.get());
  }
  std::filesystem::remove(*options.cache_path);
}
BENCHMARK(BM_ObjectModelFromCache)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace
}  // namespace grcpose
