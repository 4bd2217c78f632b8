// Posterior adapter timings and peak memory (issue 10): AdamW steps of the paper configuration
// and of the shipped CPU default on synthetic banks of T frames x K = 64 rows, and posterior
// inference per frame. Arguments: frames, steps, window (0 = whole sequence), threads. Peak
// memory (VmHWM of the process) is a counter: run one case per process to read it, e.g.
//   bench_adapter --benchmark_filter='BM_Train/1000/'
#include <benchmark/benchmark.h>

#include <fstream>
#include <string>

#include "grcpose/nn/adapter.h"
#include "grcpose/nn/posterior_adapter.h"
#include "nn/nn_testing.h"

namespace grcpose {
namespace {

constexpr int kRows = 64;

double PeakResidentMb() {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;  // kB
  }
  return 0;
}

AdaptOptions OptionsFor(const benchmark::State& state) {
  AdaptOptions o;
  o.training.steps = static_cast<int>(state.range(1));
  o.training.window_frames = static_cast<int>(state.range(2));
  o.training.patience = 0;  // a fixed number of steps
  o.training.threads = static_cast<int>(state.range(3));
  return o;
}

void BM_Train(benchmark::State& state) {
  const CandidateBank bank = testing::SyntheticBank(1, static_cast<int>(state.range(0)), kRows);
  const AdaptOptions options = OptionsFor(state);
  const AdapterProblem problem =
      MakeAdapterProblem(testing::Pointers(bank), ForwardBackward(bank, options.filter), options);
  for (auto _ : state) {
    PosteriorAdapter adapter(options.training);
    const TrainReport r = adapter.Train(problem);
    benchmark::DoNotOptimize(r.best_loss);
  }
  state.counters["s_per_step"] =
      benchmark::Counter(static_cast<double>(state.iterations() * state.range(1)),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["peak_MB"] = PeakResidentMb();
}
// Paper configuration: 600 full-sequence steps on 100 frames (one iteration).
BENCHMARK(BM_Train)->Args({100, 600, 0, 2})->Iterations(1)->Unit(benchmark::kSecond);
// Full-sequence steps (s_per_step) and the windowed default, 100 and 1000 frames.
BENCHMARK(BM_Train)
    ->Args({100, 20, 0, 1})
    ->Args({100, 20, 0, 2})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);
BENCHMARK(BM_Train)->Args({100, 120, 32, 2})->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK(BM_Train)
    ->Args({1000, 3, 0, 2})
    ->Args({1000, 20, 32, 2})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

// Inference (network + transport recursion) per frame, eval mode. Arguments: frames, 1 = through
// oneDNN (the default) or 0 = torch's modules on the BLAS, -, threads.
void BM_Infer(benchmark::State& state) {
  const CandidateBank bank = testing::SyntheticBank(1, static_cast<int>(state.range(0)), kRows);
  AdaptOptions options = OptionsFor(state);
  options.training.onednn_inference = state.range(1) != 0;
  const AdapterProblem problem = MakeAdapterProblem(testing::Pointers(bank), {}, options);
  PosteriorAdapter adapter(options.training);
  for (auto _ : state) benchmark::DoNotOptimize(adapter.Infer(problem).log_q.size());
  state.counters["ms_per_frame"] =
      benchmark::Counter(static_cast<double>(state.iterations() * state.range(0)) / 1000.0,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Infer)
    ->Args({100, 1, 0, 1})
    ->Args({100, 1, 0, 2})
    ->Args({100, 0, 0, 2})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace grcpose
