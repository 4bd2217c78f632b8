#pragma once

// Dense measurement refinement of one pose (paper Appendix "Dense measurement and bounded
// refinement", eq. A7 in the LaTeX numbering; Algorithm 1 lines 16-18):
//   l_meas   = 0.05 l_sil + 3 l_depth + 3 l_p2pl + 0.15 l_rgb,
//   L_refine = l_meas + 0.1 l_delta + 0.05 l_temp,
// minimised by Levenberg-Marquardt from the parent pose, and accepted only when l_meas does not
// increase. The paper runs Adam on a GPU rasterizer; here one CPU ROI render per outer
// iteration gives fixed model points and LM runs on them (as ICG), with analytic Jacobians.

#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "grcpose/geometry/camera.h"
#include "grcpose/geometry/sim3.h"
#include "grcpose/mesh/mesh.h"

namespace grcpose {

class SparseViewpointModel;

// One frame's measurements; nothing is copied, the images must outlive the call.
struct RefineInput {
  PinholeCamera camera;
  cv::Mat mask;  // CV_8U, nonzero = object (empty: no silhouette term)
  // CV_8U, nonzero = the object may be hidden there (FrameInput::occluded; empty: none): a
  // contour point projected there outside the mask carries no silhouette information.
  cv::Mat occluded;
  cv::Mat depth;  // CV_32F metres, measured depth only, 0 = no reading (empty: no depth terms)
  cv::Mat bgr;    // CV_8UC3 (colour term; used only with a mesh that has appearance)
  const Mesh* mesh = nullptr;  // object mesh in the object frame
  // Optional sparse viewpoint model of `mesh` (viewpoint_model.h): the correspondence sets then
  // come from its nearest view instead of a render at each outer iteration.
  const SparseViewpointModel* views = nullptr;
  // Prediction from the previous frame's motion edge, for l_temp (optional).
  std::optional<Sim3d> cam_from_obj_temporal;
};

struct RefineOptions {
  int iterations = 10;          // LM steps; paper settings 0/10/20/40/100 (0 = return the start)
  int steps_per_render = 5;     // LM steps on one correspondence set before re-rendering
  bool estimate_scale = false;  // free scale (generated mesh with measured depth)
  // Paper weights (eq. A7).
  double w_sil = 0.05, w_depth = 3, w_p2pl = 3, w_rgb = 0.15, w_delta = 0.1, w_temp = 0.05;
  // Huber thresholds: paper for depth (10 mm), p2pl (5 mm), chromaticity (0.10); the silhouette
  // threshold is ours (px of the frame).
  double huber_depth_m = 0.010, huber_p2pl_m = 0.005, huber_rgb = 0.10, huber_sil_px = 2.0;
  // Gates: a depth or p2pl residual beyond gate_depth_m (occluder, background) and a silhouette
  // residual beyond gate_sil_px count as outliers at a constant cost.
  double gate_depth_m = 0.05, gate_sil_px = 20.0;
  // Scales of l_delta / l_temp: 0.5 |xi|^2 with rotation in rad, translation in object
  // bounding-box diagonals (in the camera) and log scale, so that with the paper's weights the
  // priors only hold directions the measurements leave unconstrained. Tighter scales (e.g.
  // 0.14 rad, 0.1 diagonals) bias a weakly constrained (round) object towards the start: on the
  // benchmark blob they leave 1.8 deg of a 5 deg error instead of 0.6 deg.
  double prior_rotation_rad = 1.0, prior_translation_fraction = 1.0, prior_log_scale = 1.0;
  int max_surface_points = 400;  // sparse sets: surface points (depth, p2pl, rgb)
  int max_contour_points = 200;  //              silhouette contour points
  int max_render_px = 160;       // longer side of the correspondence render
  // Set when the mesh passes IsClosedOutwardSurface (mesh/): the renders skip back faces
  // (RenderOptions::closed_surfaces), about half the render time.
  bool closed_surface = false;
  std::string Validate() const;  // empty when valid
};

// Per-term values of the loss (each normalised as described in refine_terms.h).
struct RefineTerms {
  double sil = 0, depth = 0, p2pl = 0, rgb = 0, delta = 0, temp = 0;
};

struct RefineResult {
  Sim3d cam_from_obj;  // refined; the start when rejected
  // l_meas at the start and at the refined pose, each the mean over the correspondence sets
  // rendered at the start and at the refined pose (accept rule: after <= before).
  double loss_before = 0;
  double loss_after = 0;
  RefineTerms terms_before, terms_after;
  int iterations = 0;     // LM steps run
  int renders = 0;        // correspondence renders, the final one for the accept rule included
  bool accepted = false;  // false: the start is returned
  int num_contour_points = 0, num_depth_points = 0, num_color_points = 0;  // first set
  double ms_prepare = 0, ms_render = 0, ms_solve = 0;  // SDF/chroma, renders+sets, LM
  std::string message;                                 // why the start was returned, when it was
};

namespace refine_detail {
struct FrameData;
}

// One frame's measurement images (mask SDF, occluded pixels, chromaticity) over the union of
// the regions that RefinePose would prepare for each of `starts`, for several refinements of
// that frame (the frame estimator refines up to 9 modes against one mask). Null data when no
// term is active or the union is larger than the separate regions together.
struct PreparedRefineFrame {
  std::shared_ptr<const refine_detail::FrameData> data;
};
PreparedRefineFrame PrepareRefineFrame(const RefineInput& input,
                                       const std::vector<Sim3d>& starts_cam_from_obj);

// Refines start_cam_from_obj against the frame's mask, depth and colour. Without any
// measurement term (no mask and no depth), with a degenerate input or 0 iterations it returns
// the start with accepted = false. `prepared` (from the same input) is used when it covers the
// start's region; the SDF there is then the one of the larger region (equal wherever the mask's
// boundary nearest a pixel lies in both). Throws OptionsError when options.Validate() fails.
RefineResult RefinePose(const RefineInput& input, const Sim3d& start_cam_from_obj,
                        const RefineOptions& options = {},
                        const PreparedRefineFrame& prepared = {});

}  // namespace grcpose
