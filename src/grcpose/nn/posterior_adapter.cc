// PosteriorAdapter on the libtorch module (adapter_backend.h): the module is found, checked and
// loaded on first use, so that nothing else in grcpose links or loads torch.
#include "grcpose/nn/posterior_adapter.h"

#include <dlfcn.h>

#include <cstdlib>
#include <string>
#include <system_error>
#include <vector>

#include "grcpose/core/error.h"
#include "grcpose/nn/adapter_backend.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;

constexpr const char* kModuleFile = "libgrcpose_torch.so";

struct OpenedModule {
  AdapterBackendCreateFn create = nullptr;
  std::string error;  // empty: create is usable
};

OpenedModule OpenModule(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return {nullptr, "no such file"};
  // libgomp reads OMP_WAIT_POLICY once, when torch loads it. Passive: torch's idle OpenMP threads
  // sleep instead of spinning against OpenBLAS's (bench_adapter BM_Infer on 2 threads 2.2 -> 1.1
  // ms a frame, a 2-thread training step 0.83 -> 0.51 s). A value the user set is kept.
  if (void* gomp = dlopen("libgomp.so.1", RTLD_LAZY | RTLD_NOLOAD); gomp != nullptr) {
    dlclose(gomp);
  } else {
    setenv("OMP_WAIT_POLICY", "PASSIVE", /*overwrite=*/0);
  }
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* why = dlerror();
    return {nullptr, why != nullptr ? why : "dlopen failed"};
  }
  const auto abi = reinterpret_cast<AdapterBackendAbiFn>(dlsym(handle, kAdapterBackendAbiSymbol));
  const auto create =
      reinterpret_cast<AdapterBackendCreateFn>(dlsym(handle, kAdapterBackendCreateSymbol));
  if (abi == nullptr || create == nullptr) {
    dlclose(handle);
    return {nullptr, "not a grcpose torch module (no entry points)"};
  }
  if (const int found = abi(); found != kAdapterBackendAbi) {
    dlclose(handle);
    return {nullptr, "the module is from another grcpose build (interface " +
                         std::to_string(found) + ", this one needs " +
                         std::to_string(kAdapterBackendAbi) + ")"};
  }
  return {create, {}};  // kept loaded for the life of the process
}

// Where the module may be, in search order (adapter_backend.h).
std::vector<fs::path> ModuleCandidates() {
  if (const char* chosen = std::getenv("GRCPOSE_TORCH_MODULE"); chosen != nullptr && *chosen) {
    return {fs::path(chosen)};
  }
  std::vector<fs::path> out;
  const fs::path relative = fs::path("..") / GRCPOSE_INSTALL_LIBDIR / "grcpose" / kModuleFile;
  std::error_code ec;
  // The program, and the shared object grcpose is linked into (the Python module).
  const fs::path program = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) out.push_back((program.parent_path() / relative).lexically_normal());
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&ModuleCandidates), &info) != 0 && info.dli_fname != nullptr &&
      fs::path(info.dli_fname).is_absolute() && fs::path(info.dli_fname) != program) {
    out.push_back((fs::path(info.dli_fname).parent_path() / relative).lexically_normal());
  }
  out.push_back(fs::path(GRCPOSE_TORCH_MODULE_INSTALL_DIR) / kModuleFile);
#ifdef GRCPOSE_TORCH_MODULE_BUILD_DIR
  out.push_back(fs::path(GRCPOSE_TORCH_MODULE_BUILD_DIR) / kModuleFile);
#endif
  return out;
}

struct ModuleState {
  AdapterModuleStatus status;
  AdapterBackendCreateFn create = nullptr;
};

ModuleState FindModule() {
  ModuleState state;
  for (const fs::path& path : ModuleCandidates()) {
    const OpenedModule opened = OpenModule(path);
    if (opened.error.empty()) {
      state.status.path = path;
      state.create = opened.create;
      return state;
    }
    state.status.tried.push_back(path.string() + ": " + opened.error);
  }
  std::string tried;
  for (const std::string& line : state.status.tried) tried += "\n  " + line;
  state.status.error =
      "the posterior adapter needs grcpose's libtorch module " + std::string(kModuleFile) +
      ", which grcpose builds and installs when configured with GRCPOSE_WITH_TORCH=ON (Debian "
      "package libtorch-dev; scripts/install_deps.sh installs it). Tried:" +
      tried;
  return state;
}

const ModuleState& Module() {
  static const ModuleState state = FindModule();
  return state;
}

}  // namespace

const AdapterModuleStatus& AdapterModule() { return Module().status; }

std::string TryAdapterModule(const fs::path& path) { return OpenModule(path).error; }

bool AdapterAvailable() { return AdapterModule().error.empty(); }

void RequireAdapter(const std::string& who) {
  if (!AdapterAvailable()) throw OptionsError(who + ": " + AdapterModule().error);
}

struct PosteriorAdapter::Impl {
  std::unique_ptr<AdapterBackend> backend;
};

PosteriorAdapter::PosteriorAdapter(const AdapterTraining& training) : impl_(new Impl) {
  if (const std::string e = training.Validate(); !e.empty()) {
    throw OptionsError("AdapterTraining: " + e);
  }
  const ModuleState& module = Module();
  if (module.create == nullptr) throw OptionsError(module.status.error);
  impl_->backend.reset(module.create(&training));
}

PosteriorAdapter::~PosteriorAdapter() = default;

TrainReport PosteriorAdapter::Train(const AdapterProblem& problem, int steps,
                                    const AdaptProgress& progress) {
  return impl_->backend->Train(problem, steps, progress);
}
AdapterOutputs PosteriorAdapter::Infer(const AdapterProblem& problem) const {
  return impl_->backend->Infer(problem);
}
double PosteriorAdapter::Loss(const AdapterProblem& problem) const {
  return impl_->backend->Loss(problem);
}
int64_t PosteriorAdapter::NumParameters() const { return impl_->backend->NumParameters(); }
void PosteriorAdapter::Save(const fs::path& path) const { impl_->backend->Save(path); }
void PosteriorAdapter::Load(const fs::path& path) { impl_->backend->Load(path); }

}  // namespace grcpose
