#pragma once

// The boundary between grcpose and its libtorch module (docs/ARCHITECTURE.md, nn/).
//
// posterior_adapter_torch.cc, the only file that includes torch, is built as a separate shared
// module (libgrcpose_torch.so) that PosteriorAdapter loads with dlopen on first use. So no
// grcpose program, library user or Python import links libtorch or pays its start-up (about 0.6 s
// of symbol binding and operator registration) unless it adapts, and a grcpose without the
// module still builds, links and runs: only --adapt fails, with an OptionsError naming the file.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "grcpose/nn/posterior_adapter.h"

namespace grcpose {

// What the module implements: PosteriorAdapter's operations on one parameter set.
class AdapterBackend {
 public:
  virtual ~AdapterBackend() = default;
  virtual TrainReport Train(const AdapterProblem& problem, int steps,
                            const AdaptProgress& progress) = 0;
  virtual AdapterOutputs Infer(const AdapterProblem& problem) const = 0;
  virtual double Loss(const AdapterProblem& problem) const = 0;
  virtual int64_t NumParameters() const = 0;
  virtual void Save(const std::filesystem::path& path) const = 0;
  virtual void Load(const std::filesystem::path& path) = 0;
};

// Raised whenever AdapterBackend, AdapterProblem, AdapterOutputs, TrainReport or AdapterTraining
// change: a module from another build is refused, not misread.
inline constexpr int kAdapterBackendAbi = 2;

// The module's two entry points (extern "C", looked up by these names).
inline constexpr const char* kAdapterBackendAbiSymbol = "grcpose_adapter_backend_abi";
inline constexpr const char* kAdapterBackendCreateSymbol = "grcpose_adapter_backend_create";
using AdapterBackendAbiFn = int (*)();
// A fresh parameter set for a valid `training` (the caller validates it); the caller owns it.
using AdapterBackendCreateFn = AdapterBackend* (*)(const AdapterTraining* training);

// The module file that PosteriorAdapter loads, or the reason none can be used (empty when it
// loaded). Searched in order: $GRCPOSE_TORCH_MODULE (only it, when set), <program dir>/../<libdir>/
// grcpose/, the install prefix's <libdir>/grcpose/, the build tree.
struct AdapterModuleStatus {
  std::filesystem::path path;
  std::string error;
  std::vector<std::string> tried;  // "<file>: <why it could not be used>", in search order
};
const AdapterModuleStatus& AdapterModule();
// Loads one given file (tests): the error, or empty when it is a usable module.
std::string TryAdapterModule(const std::filesystem::path& path);

}  // namespace grcpose
