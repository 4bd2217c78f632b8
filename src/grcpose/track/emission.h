#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "grcpose/geometry/sim3.h"
#include "grcpose/mesh/mesh.h"
#include "grcpose/render/rasterizer.h"
#include "grcpose/track/observation.h"

namespace grcpose {

// Emission e_t(h) (paper §3.3): each candidate is rendered into a region of interest around the
// observed mask and compared with the frame. Raw residuals per candidate:
//   mask F1 against the observed (visible) mask, occlusion-aware: a rendered pixel outside the
//   mask is not counted against a pose where measured depth shows something in front of it or
//   FrameInput::occluded marks it;
//   normalised depth residual (measured depth only: proxy geometry never enters dense terms);
//   chromaticity residual (when the mesh has colour);
//   image-centre displacement (projected object centre vs mask centroid, px; left out when
//   FrameInput::occluded touches the mask, since an occluder moves the visible centroid).
// They are robustly standardised across the frame's candidates (median / MAD with floors) and
// combined as e = w_f1 z(F1) - w_depth z(depth) - w_chroma z(chroma) - w_centre z(centre)
//                + w_support z(match mass).
struct EmissionOptions {
  int roi_size = 64;                  // ROI render resolution (square)
  double roi_enlarge = 1.35;          // ROI side = enlarge * max(mask bbox side, projected size)
  double depth_clip_rel = 0.3;        // depth residual clipped at this * diameter per pixel
  double occlusion_margin_rel = 0.1;  // observed depth this much (* d) in front = occluder
  // Colour weighs as much as the silhouette: it is what tells apart poses whose silhouettes
  // agree (a mug whose handle is hidden, a box turned by 180 degrees). Causal AR with 0.5 ->
  // 1.0 (`--all-modes --threads 1`, synth hard 11 / 12 / 13 / 14, medium 7): RGB only 43.0 /
  // 45.1 / 52.7 / 53.5 / 76.3 -> 45.1 / 49.7 / 52.2 / 52.9 / 79.0; metric CAD + depth 83.6 /
  // 82.0 / 86.4 / 84.9 / 96.7 -> 84.6 / 82.2 / 86.1 / 85.0 / 97.8; generated mesh + depth
  // (hard) 76.1 / 68.6 / 73.7 / 76.1 -> 80.8 / 74.1 / 73.4 / 74.9. With the first mask only
  // (medium 7 / hard 11) RGB only 68.3 / 22.4 -> 69.3 / 21.0 and depth 94.4 / 58.6 -> 94.1 /
  // 54.7. 2.0 scored higher still RGB only (46.7 / 50.3 / 53.1 / 54.1 / 79.3) but was not
  // taken: the generator renders its colours with the very shading emission renders, closer
  // than a real camera's colours are to a scanned or generated mesh's.
  double w_f1 = 1.0, w_depth = 1.0, w_chroma = 1.0, w_centre = 0.25, w_support = 0.25;
  // MAD floors keep z-scores bounded when candidates agree.
  double floor_f1 = 0.03, floor_depth = 0.02, floor_chroma = 0.01, floor_centre_px = 2.0,
         floor_support = 0.05;
  std::string Validate() const;
};

struct CandidateResiduals {
  double mask_f1 = 0;          // [0, 1]
  double depth_residual = 0;   // mean |dz| / d over overlapping pixels, clipped; 0 if no depth
  double chroma_residual = 0;  // mean |chroma diff| over overlap; 0 without colour
  double centre_px = 0;
  double support = 0;           // match mass from the matcher
  double overlap_fraction = 0;  // rendered-and-observed pixels / observed pixels
  double visible_ratio = 0;     // observed pixels / rendered silhouette pixels, in [0, 1]
  bool depth_used = false;
};

// Per-frame ROI state (observed mask, depth and chromaticity resampled once).
class EmissionScorer {
 public:
  // closed_surface: mesh_in_obj passed IsClosedOutwardSurface (renders skip its back faces).
  EmissionScorer(const EmissionOptions& options, const Mesh& mesh_in_obj,
                 bool closed_surface = false);
  void SetFrame(const FrameInput& frame, const Observation& observation, double metric_diameter_m);
  CandidateResiduals Score(const Sim3d& cam_from_obj, double support) const;
  // Robust standardisation across candidates and the weighted sum: one emission per candidate.
  std::vector<double> Combine(const std::vector<CandidateResiduals>& residuals) const;

 private:
  EmissionOptions options_;
  const Mesh& mesh_;
  RenderOptions render_options_;
  PinholeCamera camera_;
  double x0_ = 0, y0_ = 0, side_ = 1;
  PinholeCamera roi_camera_;
  cv::Mat roi_mask_;      // CV_8U 0/1
  cv::Mat roi_depth_;     // CV_32F metres, 0 invalid
  cv::Mat roi_chroma_;    // CV_32FC2 (r, g) chromaticity
  cv::Mat roi_occluded_;  // CV_8U 0/1 (FrameInput::occluded), empty when none
  int roi_mask_area_ = 0;
  bool use_depth_ = false, use_colour_ = false, use_centre_ = true;
  double diameter_m_ = 1;
  Vec2 mask_centroid_ = Vec2::Zero();
};

// Calibrated-looking confidence in [0, 1] from absolute residuals (not z-scores): high only when
// the silhouette agrees and, with depth, the surface agrees.
double EmissionConfidence(const CandidateResiduals& r);

}  // namespace grcpose
