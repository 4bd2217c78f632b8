#pragma once

// Trust-region rotation fusion (paper eq. 8 and the bounded output fusion of the appendix,
// eq. A6 in the LaTeX numbering): the released pose keeps the parent's translation and scale
// and moves only its rotation towards the update, by a weight bounded by the candidate
// support radius eta_t:
//   omega_t = iota_t min{1, eta_t / d_SO3(R_upd, R_parent)},
//   R_out   = Proj_SO3((1 - omega_t) R_parent + omega_t R_upd),  subject to d(R_out, R_parent) <=
//   eta_t.

#include <limits>
#include <span>
#include <string>

#include "grcpose/geometry/sim3.h"

namespace grcpose {

struct FusionOptions {
  double confidence = 1.0;              // iota_t in [0, 1] (FusionConfidence)
  double min_support_radius_rad = 0.0;  // lane minimum of eta_t; below it the parent is kept
  // An update farther than reject_beyond_factor * eta_t from the parent lies outside the trust
  // region and is rejected (omega_t = 0). Infinity keeps eq. A6 as written, where such an
  // update is only shrunk (omega_t = iota_t eta_t / d).
  double reject_beyond_factor = std::numeric_limits<double>::infinity();
  std::string Validate() const;  // empty when valid
};

// iota_t = sqrt(o_t (1 - H~(q_t))): posterior mass o_t in [0, 1] and the entropy of q_t
// normalised by log K, in [0, 1]; clamped to [0, 1].
double FusionConfidence(double posterior_mass, double normalized_entropy);

// eta_t = sqrt(sum_h pi(h) d_SO3(R_h, R_parent)^2), the weights normalised to sum 1 (0 when
// they sum to 0 or the spans are empty). Sizes must match (std::invalid_argument).
double SupportRadius(std::span<const Mat3> candidate_rotations, std::span<const double> weights,
                     const Mat3& parent_rotation);

// omega_t of eq. A6 for the given support radius; 0 when eta_t is below the minimum, the
// update is rejected as above, or an input is not finite.
double RotationFusionWeight(const Mat3& parent_rotation, const Mat3& update_rotation,
                            double support_radius_rad, const FusionOptions& options);

// The fused pose: parent translation and scale, rotation as above and never farther than
// eta_t from the parent (the constrained minimiser of eq. 8 lies on the geodesic from the
// parent, so a chordal mix that overshoots is pulled back onto it at eta_t). Throws
// OptionsError when options.Validate() fails.
Sim3d FuseRotationTrustRegion(const Sim3d& parent_cam_from_obj, const Sim3d& update_cam_from_obj,
                              double support_radius_rad, const FusionOptions& options = {});

}  // namespace grcpose
