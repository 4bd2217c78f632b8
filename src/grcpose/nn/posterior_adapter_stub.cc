// Replaces posterior_adapter.cc in a build without libtorch (GRCPOSE_WITH_TORCH=OFF or torch
// not found): the adapter cannot be constructed, and --adapt fails with a clear message.
#include "grcpose/core/error.h"
#include "grcpose/nn/posterior_adapter.h"

namespace grcpose {
namespace {
[[noreturn]] void Unavailable() {
  throw OptionsError(
      "--adapt needs grcpose built with libtorch (GRCPOSE_WITH_TORCH=ON, "
      "Debian package libtorch-dev)");
}
}  // namespace

struct PosteriorAdapter::Impl {};

bool AdapterAvailable() { return false; }
PosteriorAdapter::PosteriorAdapter(const AdapterTraining&) { Unavailable(); }
PosteriorAdapter::~PosteriorAdapter() = default;
TrainReport PosteriorAdapter::Train(const AdapterProblem&, int, const AdaptProgress&) {
  Unavailable();
}
AdapterOutputs PosteriorAdapter::Infer(const AdapterProblem&) const { Unavailable(); }
double PosteriorAdapter::Loss(const AdapterProblem&) const { Unavailable(); }
int64_t PosteriorAdapter::NumParameters() const { Unavailable(); }
void PosteriorAdapter::Save(const std::filesystem::path&) const { Unavailable(); }
void PosteriorAdapter::Load(const std::filesystem::path&) { Unavailable(); }

}  // namespace grcpose
