#include "grcpose/geometry/camera.h"

#include <cmath>

namespace grcpose {

PinholeCamera PinholeCamera::FromK(const Mat3& k, int width, int height) {
  PinholeCamera c;
  c.fx = k(0, 0);
  c.fy = k(1, 1);
  c.cx = k(0, 2);
  c.cy = k(1, 2);
  c.width = width;
  c.height = height;
  return c;
}

Mat3 PinholeCamera::K() const {
  Mat3 k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

std::string PinholeCamera::Validate() const {
  if (!std::isfinite(fx) || !std::isfinite(fy) || !std::isfinite(cx) || !std::isfinite(cy)) {
    return "camera intrinsics are not finite";
  }
  if (fx <= 0 || fy <= 0) return "camera focal lengths must be positive";
  if (width <= 0 || height <= 0) return "camera image size must be positive";
  return {};
}

std::optional<Vec2> PinholeCamera::Project(const Vec3& p_in_cam) const {
  if (!(p_in_cam.z() > 0)) return std::nullopt;
  return Vec2(fx * p_in_cam.x() / p_in_cam.z() + cx, fy * p_in_cam.y() / p_in_cam.z() + cy);
}

Vec3 PinholeCamera::Unproject(const Vec2& uv, double depth_m) const {
  return Vec3((uv.x() - cx) / fx * depth_m, (uv.y() - cy) / fy * depth_m, depth_m);
}

Vec3 PinholeCamera::Ray(const Vec2& uv) const { return Unproject(uv, 1.0).normalized(); }

PinholeCamera PinholeCamera::Cropped(double x0, double y0, int w, int h) const {
  PinholeCamera c = *this;
  c.cx -= x0;
  c.cy -= y0;
  c.width = w;
  c.height = h;
  return c;
}

PinholeCamera PinholeCamera::Scaled(double sx, double sy, int new_width, int new_height) const {
  PinholeCamera c;
  c.fx = fx * sx;
  c.fy = fy * sy;
  c.cx = cx * sx;
  c.cy = cy * sy;
  c.width = new_width;
  c.height = new_height;
  return c;
}

PinholeCamera PinholeCamera::CroppedAndScaled(double x0, double y0, double crop_w, double crop_h,
                                              int out_w, int out_h) const {
  PinholeCamera c = *this;
  c.cx -= x0;
  c.cy -= y0;
  return c.Scaled(out_w / crop_w, out_h / crop_h, out_w, out_h);
}

Sim3d LookAtCamFromObj(const Vec3& camera_dir_in_obj, const Vec3& centre_in_obj, double distance) {
  const Vec3 z_cam = -camera_dir_in_obj.normalized();  // optical axis, towards the object
  const Vec3 up = std::abs(z_cam.z()) > 0.99 ? Vec3::UnitY() : Vec3::UnitZ();
  // Image y points down, so x = (-up) x z and y = z x x.
  const Vec3 x_cam = (-up).cross(z_cam).normalized();
  const Vec3 y_cam = z_cam.cross(x_cam);
  Sim3d cam_from_obj;
  cam_from_obj.rotation.row(0) = x_cam.transpose();
  cam_from_obj.rotation.row(1) = y_cam.transpose();
  cam_from_obj.rotation.row(2) = z_cam.transpose();
  cam_from_obj.translation = Vec3(0, 0, distance) - cam_from_obj.rotation * centre_in_obj;
  return cam_from_obj;
}

}  // namespace grcpose
