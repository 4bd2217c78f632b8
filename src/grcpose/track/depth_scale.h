#pragma once

#include <optional>
#include <string>
#include <vector>

#include "grcpose/geometry/sim3.h"

namespace grcpose {

// Scale of reconstructed ("proxy") depth (issue 14 item 4). A depth network's output has an
// unknown global scale k (depth units per metre) and smooth distortions of a few percent, so it
// cannot fix a generated mesh's scale: a pose estimated on it is right in the image and off by k
// in depth. When the mesh's metric scale is known (--mesh-to-model, or metric CAD), the pose's
// own scale measures k instead: the object is s_est / s_metric times larger in depth units than
// in metres, so
//   k_t = scale(cam_from_model_t)   (cam_from_model = cam_from_obj * model_from_obj^-1)
// and cam_from_model / k_t is metric (a projection does not change when the whole camera frame
// is scaled). The sequence estimate is the confidence-weighted median of the observed k_t; each
// frame may depart from it by at most max_frame_deviation (the local distortion), so a noisy
// per-frame scale does not carry a frame's translation away.
struct ProxyDepthScaleOptions {
  double min_confidence = 0.3;        // frames below this do not enter the sequence estimate
  double max_frame_deviation = 0.05;  // |k_t / k - 1| used for a frame's own correction
  // Observed ratios outside [1 / max_ratio, max_ratio] are rejected as failed estimates.
  double max_ratio = 4.0;
  std::string Validate() const;
};

class ProxyDepthScale {
 public:
  explicit ProxyDepthScale(ProxyDepthScaleOptions options = {});

  // One frame's pose in depth units (cam_from_model with its scale, before the scale is dropped)
  // and its confidence in [0, 1]. Non-finite or implausible ratios are ignored.
  void Observe(const Sim3d& cam_from_model_depth_units, double confidence);
  // k: the weighted median of the accepted ratios; nullopt before any was accepted.
  std::optional<double> SequenceRatio() const;
  // The frame's ratio used for the metric pose: k_t clamped to k (1 +- max_frame_deviation),
  // or k_t itself before the sequence has an estimate.
  double FrameRatio(const Sim3d& cam_from_model_depth_units) const;
  // Metric cam_from_model (scale 1): translation / FrameRatio.
  Sim3d ToMetric(const Sim3d& cam_from_model_depth_units) const;
  int num_observed() const { return static_cast<int>(ratios_.size()); }

 private:
  ProxyDepthScaleOptions options_;
  std::vector<double> ratios_, weights_;
};

}  // namespace grcpose
