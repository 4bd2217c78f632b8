#pragma once

#include <optional>
#include <string>

#include "grcpose/geometry/sim3.h"
#include "grcpose/geometry/so3.h"

namespace grcpose {

// Pinhole camera without distortion. Pixel convention (as BOP/OpenGL): u = fx x/z + cx in
// continuous image coordinates; integer pixel (x, y) covers [x, x+1) x [y, y+1), so its centre
// is (x + 0.5, y + 0.5). The rasterizer samples at centres.
struct PinholeCamera {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;

  static PinholeCamera FromK(const Mat3& k, int width, int height);
  Mat3 K() const;

  // Empty when valid; otherwise what is wrong (non-finite or non-positive focal, bad size).
  std::string Validate() const;

  // Projection of a point in the camera frame; nullopt when z <= 0.
  std::optional<Vec2> Project(const Vec3& p_in_cam) const;
  // Back-projection of image point uv (continuous coordinates) at depth z (metres, along +z).
  Vec3 Unproject(const Vec2& uv, double depth_m) const;
  // Unit viewing ray through uv.
  Vec3 Ray(const Vec2& uv) const;

  // The camera of the sub-image [x0, x0+w) x [y0, y0+h) (x0, y0 may be fractional or negative).
  PinholeCamera Cropped(double x0, double y0, int w, int h) const;
  // The camera of the image resized by (sx, sy) = (new_width / width, new_height / height);
  // continuous coordinates scale as u' = sx * u.
  PinholeCamera Scaled(double sx, double sy, int new_width, int new_height) const;
  // Crop [x0, x0+crop_w) x [y0, y0+crop_h) then resize it to out_w x out_h: the ROI camera used
  // for mask-centred crops and hypothesis renders.
  PinholeCamera CroppedAndScaled(double x0, double y0, double crop_w, double crop_h, int out_w,
                                 int out_h) const;
};

// cam_from_obj of a camera at c_o + distance * camera_dir looking at c_o; the image "up" is the
// object's +z axis, or +y when looking along z (|camera_dir . z| > 0.99).
Sim3d LookAtCamFromObj(const Vec3& camera_dir_in_obj, const Vec3& centre_in_obj, double distance);

}  // namespace grcpose
