// Accuracy beside speed for the FGH-Solver building blocks, on the same synthetic problems as
// tests/solvers (camera 640x480, f = 600, object 0.2 m at 0.5-0.8 m).

#include <benchmark/benchmark.h>

#include <vector>

#include "grcpose/solvers/pnp.h"
#include "grcpose/solvers/sim3_ransac.h"
#include "grcpose/solvers/umeyama.h"
#include "solvers/pnp_fixture.h"

namespace grcpose {
namespace {

using testing::MakePnpProblem;
using testing::RandomCamFromObj;
using testing::TestCamera;

constexpr int kProblems = 16;

double RotDeg(const Sim3d& a, const Sim3d& b) {
  return GeodesicDistanceSo3(a.rotation, b.rotation) * 180.0 / M_PI;
}

// args: inliers, outliers, minimal solver (0 = AP3P, 1 = SQPnP on 5); 1 px noise; paper options.
void BM_SolvePnpRansac(benchmark::State& state) {
  const PinholeCamera camera = TestCamera();
  std::vector<Sim3d> truth;
  std::vector<testing::PnpProblem> problems;
  Rng rng(1, 0, "bench_pnp");
  for (int k = 0; k < kProblems; ++k) {
    truth.push_back(RandomCamFromObj(rng, 1.0));
    problems.push_back(MakePnpProblem(truth.back(), camera, static_cast<int>(state.range(0)),
                                      static_cast<int>(state.range(1)), 1.0, rng));
  }
  PnpRansacOptions options;
  options.minimal_solver =
      state.range(2) == 0 ? PnpMinimalSolver::kAp3p : PnpMinimalSolver::kSqpnp5;
  double rot = 0, trans = 0, found = 0, iterations = 0, calls = 0;
  int k = 0;
  for (auto _ : state) {
    Rng solver_rng(2, k, "pnp");
    const PnpReport r = SolvePnpRansac(problems[k].points_in_obj, problems[k].pixels, camera, 1.0,
                                       options, solver_rng);
    benchmark::DoNotOptimize(r.num_inliers);
    rot += RotDeg(r.cam_from_obj, truth[k]);
    trans += TranslationDistance(r.cam_from_obj, truth[k]);
    found += r.success ? 1 : 0;
    iterations += r.iterations;
    calls += 1;
    k = (k + 1) % kProblems;
  }
  state.counters["rot_err_deg"] = rot / calls;
  state.counters["trans_err_mm"] = 1e3 * trans / calls;
  state.counters["success_rate"] = found / calls;
  state.counters["samples"] = iterations / calls;
}
BENCHMARK(BM_SolvePnpRansac)
    ->ArgsProduct({{100}, {0, 100}, {0, 1}})
    ->Args({50, 150, 0})
    ->Args({50, 150, 1})
    ->Unit(benchmark::kMillisecond);

// args: matches; 20% gross outliers, 0.5 px noise, 10 deg / 2 cm start.
void BM_RefinePnpHuber(benchmark::State& state) {
  const PinholeCamera camera = TestCamera();
  std::vector<Sim3d> truth, starts;
  std::vector<testing::PnpProblem> problems;
  Rng rng(1, 0, "bench_huber");
  const int n = static_cast<int>(state.range(0));
  for (int k = 0; k < kProblems; ++k) {
    truth.push_back(RandomCamFromObj(rng, 1.0));
    problems.push_back(MakePnpProblem(truth.back(), camera, n - n / 5, n / 5, 0.5, rng));
    Sim3d start = truth.back();
    start.rotation = testing::RotationOfAngle(rng, 10 * M_PI / 180) * start.rotation;
    start.translation += 0.02 * testing::RandomUnitVector(rng);
    starts.push_back(start);
  }
  double rot = 0, trans = 0, iterations = 0, calls = 0;
  int k = 0;
  for (auto _ : state) {
    const HuberPnpReport r = RefinePnpHuber(problems[k].points_in_obj, problems[k].pixels, {},
                                            camera, starts[k], HuberPnpOptions{});
    benchmark::DoNotOptimize(r.final_cost);
    rot += RotDeg(r.cam_from_obj, truth[k]);
    trans += TranslationDistance(r.cam_from_obj, truth[k]);
    iterations += r.iterations;
    calls += 1;
    k = (k + 1) % kProblems;
  }
  state.counters["rot_err_deg"] = rot / calls;
  state.counters["trans_err_mm"] = 1e3 * trans / calls;
  state.counters["lm_iterations"] = iterations / calls;
}
BENCHMARK(BM_RefinePnpHuber)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);

// args: inliers, outliers; 3 mm noise; paper options (192 iterations, 2 cm).
void BM_EstimateSim3Ransac(benchmark::State& state) {
  std::vector<Sim3d> truth;
  std::vector<std::vector<Vec3>> src(kProblems), tgt(kProblems);
  Rng rng(1, 0, "bench_sim3");
  const int inliers = static_cast<int>(state.range(0)), outliers = static_cast<int>(state.range(1));
  for (int k = 0; k < kProblems; ++k) {
    truth.push_back(testing::RandomSim3(rng, 1.0, 0.5, 2.0));
    for (int i = 0; i < inliers + outliers; ++i) {
      const Vec3 x(rng.Uniform(-0.1, 0.1), rng.Uniform(-0.1, 0.1), rng.Uniform(-0.1, 0.1));
      src[k].push_back(x);
      tgt[k].push_back(
          i < inliers
              ? Vec3(truth[k] * x + 0.003 * Vec3(rng.Normal(), rng.Normal(), rng.Normal()))
              : Vec3(truth[k].translation +
                     0.3 * Vec3(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1))));
    }
  }
  double rot = 0, trans = 0, found = 0, iterations = 0, calls = 0;
  int k = 0;
  for (auto _ : state) {
    Rng solver_rng(2, k, "sim3");
    const Sim3RansacReport r =
        EstimateSim3Ransac(src[k], tgt[k], {}, Sim3RansacOptions{}, solver_rng);
    benchmark::DoNotOptimize(r.num_inliers);
    rot += RotDeg(r.tgt_from_src, truth[k]);
    trans += TranslationDistance(r.tgt_from_src, truth[k]);
    found += r.success ? 1 : 0;
    iterations += r.iterations;
    calls += 1;
    k = (k + 1) % kProblems;
  }
  state.counters["rot_err_deg"] = rot / calls;
  state.counters["trans_err_mm"] = 1e3 * trans / calls;
  state.counters["success_rate"] = found / calls;
  state.counters["samples"] = iterations / calls;
}
BENCHMARK(BM_EstimateSim3Ransac)->Args({100, 100})->Args({500, 500})->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace grcpose

