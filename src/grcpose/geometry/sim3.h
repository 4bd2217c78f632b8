#pragma once

#include <string>

#include "grcpose/core/binary_io.h"
#include "grcpose/geometry/so3.h"

namespace grcpose {

// A similarity transform b_from_a acting as x_b = scale * (rotation * x_a) + translation.
// Name variables by their frames: cam_from_obj, world_from_obj, cam_from_world. A rigid pose is
// a Sim3d with scale 1 (metric CAD lane).
struct Sim3d {
  Mat3 rotation = Mat3::Identity();
  Vec3 translation = Vec3::Zero();
  double scale = 1.0;

  static Sim3d Identity() { return {}; }
  // From a 4x4 [sR t; 0 1] matrix: scale = cbrt(det(sR)), rotation projected onto SO(3).
  static Sim3d FromMatrix(const Mat4& m);
  Mat4 ToMatrix() const;

  // Tangent order, stated once: xi = [omega (3), v (3), sigma (1)] with
  // rotation = So3Exp(omega), scale = exp(sigma), translation = v. This "decoupled" chart is
  // what the paper's bounded Lie updates and the tests use; it is not the coupled Sim(3) exp.
  static Sim3d Exp(const Vec7& xi);
  Vec7 Log() const;

  Sim3d Inverse() const;
  Vec3 operator*(const Vec3& x_in_a) const { return scale * (rotation * x_in_a) + translation; }
  bool AllFinite() const;
  std::string ToString() const;
};

// Composition: c_from_a = c_from_b * b_from_a.
Sim3d operator*(const Sim3d& c_from_b, const Sim3d& b_from_a);

// Distance helpers used by NMS, the filter and tests.
// Sim3d keeps its scale apart, so its rotation is in SO(3) already: the geodesic angle needs no
// projection (GeodesicDistanceSo3 is for 3x3 blocks that still carry a scale).
inline double RotationDistance(const Sim3d& a, const Sim3d& b) {
  return RotationAngle(a.rotation.transpose() * b.rotation);
}
inline double TranslationDistance(const Sim3d& a, const Sim3d& b) {
  return (a.translation - b.translation).norm();
}

// Binary cache files (core/binary_io.h): rotation, translation, scale.
void WriteSim3(BinaryWriter& out, const Sim3d& pose);
Sim3d ReadSim3(BinaryReader& in);

}  // namespace grcpose
