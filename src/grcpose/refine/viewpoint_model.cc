#include "grcpose/refine/viewpoint_model.h"

#include <cmath>

#include "grcpose/core/error.h"
#include "grcpose/geometry/camera.h"
#include "grcpose/refine/refine_terms.h"
#include "grcpose/render/rasterizer.h"

namespace grcpose {
namespace {

// N near-uniform unit directions: the Fibonacci (golden-angle) spiral, pole to pole.
std::vector<Vec3> FibonacciSphere(int n) {
  std::vector<Vec3> directions;
  directions.reserve(static_cast<size_t>(n));
  const double golden_angle = M_PI * (3.0 - std::sqrt(5.0));
  for (int k = 0; k < n; ++k) {
    const double z = 1.0 - (2.0 * k + 1.0) / n;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden_angle * k;
    directions.emplace_back(r * std::cos(phi), r * std::sin(phi), z);
  }
  return directions;
}

}  // namespace

std::string SparseViewpointOptions::Validate() const {
  if (num_views < 1) return "sparse views: num_views must be >= 1";
  if (render_px < 16 || render_px > 2048) return "sparse views: render_px must be in [16, 2048]";
  if (max_contour_points < 1 || max_surface_points < 1)
    return "sparse views: max_contour_points and max_surface_points must be >= 1";
  if (!(distance_radii > 1.05) || !std::isfinite(distance_radii))
    return "sparse views: distance_radii must be finite and > 1.05";
  return {};
}

SparseViewpointModel::SparseViewpointModel(const Mesh& mesh, const SparseViewpointOptions& options)
    : mesh_(mesh), options_(options) {
  if (const std::string e = options.Validate(); !e.empty()) throw OptionsError(e);
  if (mesh.vertices.empty() || mesh.faces.empty()) {
    throw InputError("<mesh>", "sparse viewpoint model of an empty mesh");
  }
  centre_in_obj_ = MeshBoundingBox(mesh).center();
  for (const Eigen::Vector3f& v : mesh.vertices)
    radius_obj_ = std::max(radius_obj_, (v.cast<double>() - centre_in_obj_).norm());
  if (!(radius_obj_ > 0) || !std::isfinite(radius_obj_)) {
    throw InputError("<mesh>", "sparse viewpoint model of a degenerate mesh");
  }
  directions_ = FibonacciSphere(options.num_views);
  once_ = std::make_unique<std::once_flag[]>(directions_.size());
  views_.resize(directions_.size());
}

int SparseViewpointModel::NearestView(const Vec3& direction_in_obj) const {
  int best = 0;
  double best_dot = -2;
  for (size_t k = 0; k < directions_.size(); ++k) {
    const double dot = directions_[k].dot(direction_in_obj);
    if (dot > best_dot) {
      best_dot = dot;
      best = static_cast<int>(k);
    }
  }
  return best;
}

const SparseView& SparseViewpointModel::ViewFor(const Sim3d& cam_from_obj) const {
  const Vec3 camera_centre_in_obj = cam_from_obj.Inverse().translation;
  return View(NearestView(camera_centre_in_obj - centre_in_obj_));
}

const SparseView& SparseViewpointModel::View(int k) const {
  if (k < 0 || k >= num_views()) throw OptionsError("SparseViewpointModel::View: no such view");
  std::call_once(once_[k], [&] {
    views_[k] = std::make_unique<const SparseView>(RenderView(k));
    ++num_rendered_;
  });
  return *views_[k];
}

SparseView SparseViewpointModel::RenderView(int k) const {
  SparseView view;
  view.direction_in_obj = directions_[k];
  const double distance = options_.distance_radii * radius_obj_;
  // Any roll serves: the silhouette does not depend on it.
  const Sim3d cam_from_obj = LookAtCamFromObj(directions_[k], centre_in_obj_, distance);
  // The bounding sphere fills 95% of the render.
  const int n = options_.render_px;
  PinholeCamera camera;
  camera.width = camera.height = n;
  camera.fx = camera.fy =
      0.475 * n * std::sqrt(distance * distance - radius_obj_ * radius_obj_) / radius_obj_;
  camera.cx = camera.cy = 0.5 * n;
  view.pixel_size_obj = distance / camera.fx;

  RenderOptions render_options;
  render_options.closed_surfaces = options_.closed_surface;
  const RenderItem item{&mesh_, cam_from_obj, 1};
  const RenderBuffers buffers = Render({item}, camera, kRenderMask | kRenderFaceId, render_options);
  std::vector<SurfacePixel> pixels =
      refine_detail::ContourPixels(buffers, options_.max_contour_points);
  const size_t num_contour = pixels.size();
  refine_detail::AppendGridPixels(buffers, options_.max_surface_points, &pixels);
  const std::vector<SurfaceAttributes> at = ResolveSurface(
      item, camera, pixels, kRenderObjectCoords | kRenderNormals | kRenderColor, render_options);
  const Mat3 obj_from_cam_rotation = cam_from_obj.rotation.transpose();
  for (size_t i = 0; i < at.size(); ++i) {
    const cv::Vec3f& p = at[i].point_in_obj;
    if (i < num_contour) {
      view.contour_in_obj.emplace_back(p[0], p[1], p[2]);
      continue;
    }
    const cv::Vec3f& normal = at[i].normal_in_cam;
    view.surface_in_obj.emplace_back(p[0], p[1], p[2]);
    view.surface_normal_in_obj.push_back(obj_from_cam_rotation *
                                         Vec3(normal[0], normal[1], normal[2]));
    view.surface_bgr.push_back(at[i].color);
  }
  return view;
}

}  // namespace grcpose
