#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "grcpose/core/rng.h"
#include "grcpose/geometry/camera.h"
#include "grcpose/geometry/sim3.h"

namespace grcpose {

class DescriptorExtractor;
struct DenseDescriptors;

// Chromaticity (r, g) / (r + g + b) of a BGR colour, each channel plus 1 (defined for black):
// the colour with its brightness taken out, as the emission and the mask prediction compare it.
inline cv::Vec2f Chromaticity(const cv::Vec3b& bgr) {
  const float sum = static_cast<float>(bgr[0]) + bgr[1] + bgr[2] + 3.0f;
  return cv::Vec2f((bgr[2] + 1.0f) / sum, (bgr[1] + 1.0f) / sum);
}

// Which scene geometry a frame carries (DESIGN.md §1, three lanes).
enum class DepthKind { kNone, kMeasured, kProxy };
const char* DepthKindName(DepthKind kind);

// One frame as the tracker receives it. Nothing here is kept after Step() returns.
struct FrameInput {
  int frame_index = 0;
  cv::Mat bgr;   // CV_8UC3
  cv::Mat mask;  // CV_8U, nonzero = visible object pixels (may be empty or all zero)
  PinholeCamera camera;
  Sim3d cam_from_world;  // identity when the dataset has no camera poses
  cv::Mat depth;         // CV_32F metres along +z, 0 = no reading; empty for RGB only
  DepthKind depth_kind = DepthKind::kNone;
  cv::Mat
      points_in_world;  // optional CV_32FC3 point map (e.g. from .npy); used where depth is empty
  // Optional CV_8U, nonzero = pixels where the object may be hidden behind something (an
  // occluder's mask): outside `mask` there, a rendered pixel of a pose is not evidence against
  // it (emission and refinement). Without measured depth, which shows occluders by itself, the
  // tracker fills it when the mask shrinks inside the silhouette it predicted (OcclusionHint).
  cv::Mat occluded;
};

struct ObservationOptions {
  int num_samples = 512;     // N_s scene samples inside the mask, stratified on a grid
  int min_mask_pixels = 64;  // fewer visible pixels: the object counts as invisible
  std::string Validate() const;
};

// Scene evidence of one frame: samples {u_j, p_j^w, d_j, v_j, f_j^s} inside the mask (paper
// Algorithm 1, line 1), plus mask statistics used by retrieval and emission.
struct Observation {
  PinholeCamera camera;
  Sim3d cam_from_world, world_from_cam;
  DepthKind depth_kind = DepthKind::kNone;
  cv::Mat mask;  // CV_8U 0/255, full image
  int mask_area = 0;
  cv::Rect mask_bbox;
  Vec2 mask_centroid = Vec2::Zero();
  bool visible = false;                  // mask_area >= min_mask_pixels
  std::optional<double> median_depth_m;  // over valid samples

  std::vector<Vec2> pixels;           // u_j (continuous image coordinates, pixel centres)
  std::vector<Vec3> points_in_cam;    // back-projected where v_j
  std::vector<Vec3> points_in_world;  // p_j^w where v_j
  std::vector<double> depths_m;       // d_j (0 where invalid)
  std::vector<char> valid;            // v_j: a 3D point exists
  Eigen::MatrixXf descriptors;        // f_j^s, N_s x C, rows L2-normalised (zero = none)
  int num_valid = 0;

  size_t size() const { return pixels.size(); }
  bool HasScenePoints() const { return num_valid > 0; }
};

// Builds the observation: mask statistics, stratified samples (one random pixel per occupied
// grid cell, grid sized for ~num_samples cells), their 3D points from depth or the point map,
// and descriptors sampled from `descriptors` (already extracted for this frame).
Observation BuildObservation(const FrameInput& frame, const DenseDescriptors& descriptors,
                             const ObservationOptions& options, Rng& rng);

// Frame checks shared by the tracker and the CLI: sizes agree, K valid. Empty when fine.
std::string ValidateFrame(const FrameInput& frame);

}  // namespace grcpose
