#include "grcpose/refine/fusion.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "grcpose/core/error.h"

namespace grcpose {

std::string FusionOptions::Validate() const {
  if (!std::isfinite(confidence) || confidence < 0 || confidence > 1) {
    return "confidence must lie in [0, 1]";
  }
  if (!std::isfinite(min_support_radius_rad) || min_support_radius_rad < 0) {
    return "min_support_radius_rad must be finite and >= 0";
  }
  if (std::isnan(reject_beyond_factor) || reject_beyond_factor <= 0) {
    return "reject_beyond_factor must be > 0 (infinity allowed)";
  }
  return {};
}

double FusionConfidence(double posterior_mass, double normalized_entropy) {
  const double o = std::clamp(posterior_mass, 0.0, 1.0);
  const double h = std::clamp(normalized_entropy, 0.0, 1.0);
  const double iota = std::sqrt(o * (1.0 - h));
  return std::isfinite(iota) ? iota : 0.0;
}

double SupportRadius(std::span<const Mat3> candidate_rotations, std::span<const double> weights,
                     const Mat3& parent_rotation) {
  if (candidate_rotations.size() != weights.size()) {
    throw std::invalid_argument("SupportRadius: rotations and weights sizes differ");
  }
  double weight_sum = 0, weighted = 0;
  for (size_t h = 0; h < weights.size(); ++h) {
    if (!(weights[h] > 0) || !std::isfinite(weights[h])) continue;
    const double d = RotationAngle(candidate_rotations[h].transpose() * parent_rotation);
    weight_sum += weights[h];
    weighted += weights[h] * d * d;
  }
  return weight_sum > 0 ? std::sqrt(weighted / weight_sum) : 0.0;
}

double RotationFusionWeight(const Mat3& parent_rotation, const Mat3& update_rotation,
                            double support_radius_rad, const FusionOptions& options) {
  if (!std::isfinite(support_radius_rad) || !parent_rotation.allFinite() ||
      !update_rotation.allFinite()) {
    return 0.0;
  }
  if (support_radius_rad <= 0 || support_radius_rad < options.min_support_radius_rad) return 0.0;
  const double d = RotationAngle(parent_rotation.transpose() * update_rotation);
  if (d > options.reject_beyond_factor * support_radius_rad) return 0.0;
  if (d <= support_radius_rad) return options.confidence;
  return options.confidence * support_radius_rad / d;
}

Sim3d FuseRotationTrustRegion(const Sim3d& parent_cam_from_obj, const Sim3d& update_cam_from_obj,
                              double support_radius_rad, const FusionOptions& options) {
  if (const std::string error = options.Validate(); !error.empty()) {
    throw OptionsError("FusionOptions: " + error);
  }
  const double w = RotationFusionWeight(parent_cam_from_obj.rotation, update_cam_from_obj.rotation,
                                        support_radius_rad, options);
  Sim3d out = parent_cam_from_obj;
  if (w <= 0) return out;
  const Mat3 mixed =
      ProjectToSo3((1.0 - w) * parent_cam_from_obj.rotation + w * update_cam_from_obj.rotation);
  // The mix lies on the geodesic from the parent to the update; for w > 1/2 the chordal mix
  // can overshoot w d, so it is clamped to the trust-region boundary along that geodesic.
  const Vec3 omega = So3Log(mixed * parent_cam_from_obj.rotation.transpose());
  const double angle = omega.norm();
  out.rotation =
      angle <= support_radius_rad
          ? mixed
          : Mat3(So3Exp(omega * (support_radius_rad / angle)) * parent_cam_from_obj.rotation);
  return out;
}

}  // namespace grcpose
