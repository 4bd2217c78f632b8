#include "grcpose/geometry/sim3.h"

#include <cmath>
#include <sstream>

namespace grcpose {

Sim3d Sim3d::FromMatrix(const Mat4& m) {
  Sim3d out;
  const Mat3 block = m.topLeftCorner<3, 3>();
  out.scale = std::cbrt(std::abs(block.determinant()));
  out.rotation = ProjectToSo3(out.scale > 0 ? Mat3(block / out.scale) : block);
  out.translation = m.topRightCorner<3, 1>();
  return out;
}

Mat4 Sim3d::ToMatrix() const {
  Mat4 m = Mat4::Identity();
  m.topLeftCorner<3, 3>() = scale * rotation;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Sim3d Sim3d::Exp(const Vec7& xi) {
  Sim3d out;
  out.rotation = So3Exp(xi.head<3>());
  out.translation = xi.segment<3>(3);
  out.scale = std::exp(xi(6));
  return out;
}

Vec7 Sim3d::Log() const {
  Vec7 xi;
  xi << So3Log(rotation), translation, std::log(scale);
  return xi;
}

Sim3d Sim3d::Inverse() const {
  Sim3d out;
  out.rotation = rotation.transpose();
  out.scale = 1.0 / scale;
  out.translation = -out.scale * (out.rotation * translation);
  return out;
}

bool Sim3d::AllFinite() const {
  return rotation.allFinite() && translation.allFinite() && std::isfinite(scale);
}

std::string Sim3d::ToString() const {
  std::ostringstream s;
  s << "Sim3d(scale=" << scale << ", angle_deg=" << RotationAngle(rotation) * 180.0 / M_PI
    << ", t=[" << translation.transpose() << "])";
  return s.str();
}

Sim3d operator*(const Sim3d& c_from_b, const Sim3d& b_from_a) {
  Sim3d c_from_a;
  c_from_a.rotation = c_from_b.rotation * b_from_a.rotation;
  c_from_a.scale = c_from_b.scale * b_from_a.scale;
  c_from_a.translation = c_from_b * b_from_a.translation;
  return c_from_a;
}

void WriteSim3(BinaryWriter& out, const Sim3d& pose) {
  out.Matrix(pose.rotation);
  out.Matrix(pose.translation);
  out.Pod(pose.scale);
}

Sim3d ReadSim3(BinaryReader& in) {
  Sim3d pose;
  in.Matrix(pose.rotation);
  in.Matrix(pose.translation);
  pose.scale = in.Pod<double>();
  return pose;
}

}  // namespace grcpose
