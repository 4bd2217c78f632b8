#include <fmt/core.h>

#include "grcpose/app/adapt_runner.h"
#include "grcpose/app/commands.h"
#include "grcpose/nn/adapter_backend.h"

namespace grcpose::app {

std::string AdapterModuleLine() {
  const AdapterModuleStatus& module = AdapterModule();
  if (module.error.empty()) return "posterior adapter: " + module.path.string();
  std::string line =
      "posterior adapter: unavailable (libgrcpose_torch.so, built with GRCPOSE_WITH_TORCH=ON); "
      "tried:";
  for (const std::string& tried : module.tried) line += "\n  " + tried;
  return line;
}

void AddAdaptCommand(CLI::App& app) {
  auto options = std::make_shared<AdaptJobOptions>();
  auto flags = std::make_shared<AdapterFlags>();
  auto threads = std::make_shared<int>(1);
  CLI::App* cmd = app.add_subcommand(
      "adapt", "Posterior adapter on stored candidate banks (grcpose track --bank-out)");
  cmd->add_option("--bank", options->bank, "Candidate bank file")->required();
  cmd->add_option("--out", options->out,
                  "Results CSV of the fused output; <out>_raw.csv (adapter MAP with its update) "
                  "and <out>_parent.csv (the geometric parent, unrefined) beside it")
      ->required();
  cmd->add_option("--diagnostics", options->diagnostics_json,
                  "JSON: per track the loss curve, timings and per-frame o_t, tau_t, sigma_R,t");
  cmd->add_option("--threads", *threads, "Torch threads")->default_val(1);
  AddAdapterFlags(*cmd, *flags);
  cmd->callback([=] {
    AdaptJobOptions job = *options;
    job.adapt = ResolveAdapterFlags(*flags, *threads);
    const int n = RunAdaptJob(job);
    fmt::print("adapted {} track(s); results: {}\n", n, job.out.string());
  });
}

}  // namespace grcpose::app
