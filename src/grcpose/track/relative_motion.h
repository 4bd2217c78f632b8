#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "grcpose/geometry/camera.h"
#include "grcpose/geometry/sim3.h"
#include "grcpose/track/candidate.h"

namespace grcpose {

// Relative object motion dG_{t-1->t} from scene alignment (paper §3.1 H_prop, §3 "Temporal
// Bayesian filtering", Appendix A "observed relative-motion cache"): sparse corners inside the
// previous mask tracked by pyramidal Lucas-Kanade with a forward-backward check (on the masked
// object region, started at the mask-centroid displacement), lifted to 3D by depth, aligned by
// RANSAC in the world frame; when that pass lost tracks or has outliers, all corners are
// re-tracked from the positions the fit predicts and re-fitted.
struct RelativeMotionOptions {
  int max_corners = 200;               // cv::goodFeaturesToTrack
  double corner_quality_level = 0.01;  // relative to the strongest corner
  double corner_min_distance_px = 5.0;
  int corner_block_size = 3;
  int mask_dilation_px = 3;  // corners may sit on the silhouette edge
  int lk_window_px = 21;     // cv::calcOpticalFlowPyrLK window (square)
  int lk_max_level = 3;      // pyramid levels above the base image (OpenCV maxLevel)
  int lk_max_iterations = 30;
  double lk_epsilon = 0.01;
  double max_forward_backward_px = 1.0;  // keep a track iff |back(forward(x)) - x| < this
  // Fit only the tracks whose LK windows lie inside both masks (off the silhouettes, where a
  // mask error biases the flow) when at least this many exist; 0: always fit all tracks.
  int min_interior_tracks = 30;
  // Refinement passes: all corners re-tracked with LK started at u_t = pi(cam_from_world_t dG
  // y_{t-1}) of the previous fit, on refine_lk_max_level pyramid levels, then re-fitted; a pass
  // runs only while the tracked fraction of the corners or the inlier ratio is below
  // refine_below_fraction (otherwise LK already converged where the refinement would).
  int refine_passes = 1;
  int refine_lk_max_level = 1;
  int refine_lk_window_px = 0;  // 0: lk_window_px
  double refine_below_fraction = 0.9;
  // A tracked point is lifted only where the 3x3 depth pixels around it all have readings
  // that agree within max(depth_discontinuity_m, depth_discontinuity_fraction x z):
  // silhouette and depth-edge points are dropped (mixed depth, contour-following flow).
  double depth_discontinuity_m = 0.02;
  double depth_discontinuity_fraction = 0.03;
  // 3D-3D: rigid RANSAC Kabsch in the world frame; inlier threshold
  // max(kabsch_threshold_m, kabsch_threshold_diameter_fraction x d_o).
  double kabsch_threshold_m = 0.01;
  double kabsch_threshold_diameter_fraction = 0.05;
  int kabsch_iterations = 192;  // paper: 192 (weighted Kabsch)
  // 3D-2D: RANSAC-PnP of the lifted previous points against the tracked current pixels. LK
  // tracks are sub-pixel, so the threshold is tighter than the 5 px of descriptor matches.
  double pnp_threshold_px = 2.0;
  int pnp_iterations = 512;  // paper: 512
  int min_inliers = 6;       // paper: at least 6 inliers
  // quality = inlier_ratio x min(1, num_inliers / full_quality_inliers).
  double full_quality_inliers = 30.0;
  uint64_t seed = 0;  // RANSAC: Rng(seed, frame_index, "relative_motion")
  // Without current depth, when the current mask is only a search region
  // (RelativeMotionInput::cur_mask_is_region), both images are tracked unmasked: the previous
  // one masked to its silhouette and the current one to a wider region disagree all along the
  // silhouette, and the forward-backward check loses the tracks. First mask only, RGB only,
  // synth hard 11 scene 1 (a cube moving 40 px a frame), frame 1: 53 of 118 lifted corners
  // tracked, 98 of 105 unmasked; edges valid through frame 12 instead of 7.
  bool unmasked_region_without_depth = true;
  std::string Validate() const;  // empty when valid
};

// Two consecutive frames. Images are grey CV_8U (CV_8UC3 BGR is converted); masks CV_8U
// (nonzero = object; an empty Mat means the whole image); depth CV_32F metres (0 or non-finite =
// no reading; an empty Mat means no depth). `prev_lift_depth` stands in for `prev_depth` when
// that is empty, e.g. the rendered depth of the previous pose estimate (RGB-only lane).
struct RelativeMotionInput {
  cv::Mat prev_image, cur_image;
  cv::Mat prev_mask, cur_mask;
  PinholeCamera prev_camera, cur_camera;
  Sim3d prev_cam_from_world, cur_cam_from_world;  // identity when unknown
  cv::Mat prev_depth, cur_depth;
  cv::Mat prev_lift_depth;
  double object_diameter_m = 0;  // d_o; <= 0 uses the absolute Kabsch threshold only
  uint64_t frame_index = 0;      // seeds RANSAC
  // cur_mask bounds where the object may lie (a frame without a mask: the last silhouette,
  // dilated); it is not the object's silhouette.
  bool cur_mask_is_region = false;
};

enum class MotionMethod : int {
  kNone = 0,        // no estimate (invalid edge)
  kKabsch3d3d = 1,  // both depths: 3D-3D rigid RANSAC in the world frame
  kPnp3d2d = 2,     // previous depth (or lift depth) only: PnP RANSAC
};
const char* MotionMethodName(MotionMethod method);

struct RelativeMotionReport {
  // world_from_obj_t ~= edge * world_from_obj_{t-1}; identity with quality 0 when invalid.
  MotionEdge edge;
  MotionMethod method = MotionMethod::kNone;
  int num_corners = 0;   // detected in the previous frame
  int num_tracks = 0;    // surviving LK forward-backward and the current mask (last pass)
  int num_interior = 0;  // tracks whose LK windows lie inside both masks
  int num_lifted = 0;    // tracks fitted (interior ones if enough; for 3D-3D with current 3D)
  int num_inliers = 0;
  double inlier_ratio = 0;
  double residual = 0;        // inlier RMS: metres (3D-3D) or pixels (PnP)
  int num_refine_passes = 0;  // refinement passes whose fit was kept
  std::string message;        // why the edge is invalid (empty when valid)

  Sim3d Motion() const { return Sim3d{edge.rotation, edge.translation, 1.0}; }
};

// Estimates dG_{t-1->t} in the world frame. Path: both depths (measured or proxy) -> 3D-3D;
// otherwise (or if 3D-3D fails) previous depth / lift depth -> PnP; no depth -> invalid (2D tracks
// alone do not fix the metric motion). Deterministic (OpenCV corner/flow code plus a seeded Rng).
// Throws InputError for inconsistent image sizes/types or an invalid camera, OptionsError for
// invalid options.
RelativeMotionReport EstimateRelativeMotion(const RelativeMotionInput& input,
                                            const RelativeMotionOptions& options = {});

// How far world_motion moves the object's origin (world_from_obj), in units of diameter_m:
// a plausibility check of an edge (Tracker drops edges beyond TrackerOptions::
// max_edge_motion_rel). 0 for a non-positive diameter.
double MotionDisplacementRel(const Sim3d& world_motion, const Sim3d& world_from_obj,
                             double diameter_m);

// A coarse translation-only motion for a frame whose edge is invalid (too few tracked corners on
// a textureless or heavily occluded object, a jump too fast for LK): the object's centre moves
// in the image as the mask's centroid does, and in depth as the median measured depth inside
// the mask does (both depths measured), else it keeps its depth; rotation is unknown and left
// as identity. `prev_cam_from_obj` is the previous pose estimate. nullopt when either mask has
// fewer than `min_mask_pixels` pixels or the centre does not project. World-frame motion, as
// RelativeMotionReport::Motion().
std::optional<Sim3d> EstimateCentroidMotion(const RelativeMotionInput& input,
                                            const Sim3d& prev_cam_from_obj, int min_mask_pixels);

}  // namespace grcpose
