#include "grcpose/track/depth_scale.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "grcpose/core/error.h"

namespace grcpose {

std::string ProxyDepthScaleOptions::Validate() const {
  if (!(min_confidence >= 0 && min_confidence <= 1))
    return "depth scale min_confidence must be in [0, 1]";
  if (!(max_frame_deviation >= 0 && max_frame_deviation < 1))
    return "depth scale max_frame_deviation must be in [0, 1)";
  if (!(max_ratio > 1) || !std::isfinite(max_ratio)) return "depth scale max_ratio must be > 1";
  return {};
}

ProxyDepthScale::ProxyDepthScale(ProxyDepthScaleOptions options) : options_(options) {
  if (const std::string e = options_.Validate(); !e.empty()) throw OptionsError(e);
}

void ProxyDepthScale::Observe(const Sim3d& cam_from_model_depth_units, double confidence) {
  const double ratio = cam_from_model_depth_units.scale;
  if (!std::isfinite(ratio) || !std::isfinite(confidence) ||
      !cam_from_model_depth_units.AllFinite())
    return;
  if (ratio < 1.0 / options_.max_ratio || ratio > options_.max_ratio) return;
  if (confidence < options_.min_confidence || confidence <= 0) return;
  ratios_.push_back(ratio);
  weights_.push_back(std::min(confidence, 1.0));
}

std::optional<double> ProxyDepthScale::SequenceRatio() const {
  if (ratios_.empty()) return std::nullopt;
  std::vector<size_t> order(ratios_.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return ratios_[a] < ratios_[b] || (ratios_[a] == ratios_[b] && a < b);
  });
  const double total = std::accumulate(weights_.begin(), weights_.end(), 0.0);
  double below = 0;
  for (size_t i : order) {
    below += weights_[i];
    if (below >= 0.5 * total) return ratios_[i];
  }
  return ratios_[order.back()];
}

double ProxyDepthScale::FrameRatio(const Sim3d& cam_from_model_depth_units) const {
  const double own = cam_from_model_depth_units.scale;
  const std::optional<double> k = SequenceRatio();
  const bool own_ok = std::isfinite(own) && own > 0;
  if (!k) return own_ok ? own : 1.0;
  if (!own_ok) return *k;
  return std::clamp(own, *k * (1.0 - options_.max_frame_deviation),
                    *k * (1.0 + options_.max_frame_deviation));
}

Sim3d ProxyDepthScale::ToMetric(const Sim3d& cam_from_model_depth_units) const {
  const double ratio = FrameRatio(cam_from_model_depth_units);
  return Sim3d{cam_from_model_depth_units.rotation, cam_from_model_depth_units.translation / ratio,
               1.0};
}

}  // namespace grcpose
