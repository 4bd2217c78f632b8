#pragma once

// Sparse viewpoint model of a mesh for refinement without rendering in the loop (the sparse
// contour and surface points that ICG's region and depth modalities precompute per viewpoint).
// For each of `num_views` directions on a Fibonacci sphere around the mesh, one render from that
// direction gives the silhouette's contour points and a grid of visible surface points with
// their normals and colour, in the object frame. A pose then reads the view nearest its camera
// centre's direction: the in-plane rotation does not change the silhouette, and the distance
// changes it only through perspective. Views are rendered on first use (each once, whichever
// thread asks first; the result depends only on the view), so a track pays for the few hundred
// views it looks from, not for the sphere.

#include <atomic>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "grcpose/geometry/sim3.h"
#include "grcpose/mesh/mesh.h"

namespace grcpose {

struct SparseViewpointOptions {
  int num_views = 2562;  // directions (ICG's sphere of 2562 viewpoints, about 4 deg apart)
  int render_px = 128;   // side of each view's square render
  int max_contour_points = 200, max_surface_points = 400;
  double distance_radii = 4.0;   // camera distance from the mesh centre, in bounding radii
  bool closed_surface = false;   // RenderOptions::closed_surfaces (IsClosedOutwardSurface)
  std::string Validate() const;  // empty when valid
};

// What one view sees, in the object frame.
struct SparseView {
  Vec3 direction_in_obj = Vec3::UnitZ();  // unit, from the mesh centre towards the camera
  std::vector<Vec3> contour_in_obj;       // surface points at the silhouette's contour pixels
  std::vector<Vec3> surface_in_obj, surface_normal_in_obj;
  std::vector<cv::Vec3b> surface_bgr;  // mesh colour at each surface point (BGR)
  // A render pixel's size at the mesh centre's distance, in object units: contour points lie
  // half of it inside the silhouette.
  double pixel_size_obj = 0;
};

class SparseViewpointModel {
 public:
  // Keeps a copy of the mesh. Throws OptionsError for invalid options, InputError for an empty
  // mesh.
  SparseViewpointModel(const Mesh& mesh, const SparseViewpointOptions& options = {});

  // Index of the direction nearest `direction_in_obj` (need not be unit; ties: lowest index).
  int NearestView(const Vec3& direction_in_obj) const;
  // The view nearest the direction of cam_from_obj's camera centre from the mesh centre.
  const SparseView& ViewFor(const Sim3d& cam_from_obj) const;
  // View k (0 <= k < num_views()), rendered on first use.
  const SparseView& View(int k) const;

  int num_views() const { return static_cast<int>(directions_.size()); }
  const Vec3& centre_in_obj() const { return centre_in_obj_; }
  int num_rendered() const { return num_rendered_.load(); }  // views rendered so far

 private:
  SparseView RenderView(int k) const;

  Mesh mesh_;
  SparseViewpointOptions options_;
  Vec3 centre_in_obj_ = Vec3::Zero();
  double radius_obj_ = 0;
  std::vector<Vec3> directions_;
  mutable std::unique_ptr<std::once_flag[]> once_;
  mutable std::vector<std::unique_ptr<const SparseView>> views_;
  mutable std::atomic<int> num_rendered_{0};
};

}  // namespace grcpose
