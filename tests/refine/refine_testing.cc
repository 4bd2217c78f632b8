#include "refine/refine_testing.h"

#include "grcpose/render/rasterizer.h"
#include "testing/testing.h"

namespace grcpose::testing {

Mesh MakeColoredBox(const Vec3& half_extent) {
  Mesh mesh;
  for (int axis = 0; axis < 3; ++axis) {
    for (const int sign : {1, -1}) {
      // Side with outward normal sign * e_axis; (a, b) span it so that a x b = outward normal.
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      const int first = static_cast<int>(mesh.vertices.size());
      for (const auto& [ua, ub] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
        Eigen::Vector3f v;
        v[axis] = static_cast<float>(sign * half_extent[axis]);
        v[a] = static_cast<float>(ua * half_extent[a]);
        v[b] = static_cast<float>(ub * half_extent[b]);
        mesh.vertices.push_back(v);
      }
      if (sign > 0) {
        mesh.faces.emplace_back(first, first + 1, first + 2);
        mesh.faces.emplace_back(first, first + 2, first + 3);
      } else {
        mesh.faces.emplace_back(first, first + 2, first + 1);
        mesh.faces.emplace_back(first, first + 3, first + 2);
      }
    }
  }
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    // Saturated, distinct hues around the colour wheel.
    const double hue = 2.0 * M_PI * static_cast<double>((i * 7) % 24) / 24.0;
    mesh.vertex_colors.emplace_back(static_cast<float>(0.5 + 0.45 * std::cos(hue)),
                                    static_cast<float>(0.5 + 0.45 * std::cos(hue - 2.1)),
                                    static_cast<float>(0.5 + 0.45 * std::cos(hue + 2.1)));
  }
  return mesh;
}

const Mesh& RefineTestBox() {
  static const Mesh mesh = MakeColoredBox(Vec3(0.04, 0.06, 0.08));
  return mesh;
}

Sim3d ObjectPoseInFront() {
  Sim3d pose;
  pose.rotation = So3Exp(Vec3(0.5, -0.7, 0.3));
  pose.translation = Vec3(0.02, -0.01, 0.6);
  return pose;
}

SyntheticFrame RenderSyntheticFrame(const Mesh& mesh, const Sim3d& cam_from_obj,
                                    const PinholeCamera& camera) {
  const RenderBuffers buffers =
      RenderMesh(mesh, cam_from_obj, camera, kRenderDepth | kRenderMask | kRenderColor);
  SyntheticFrame frame;
  frame.depth = buffers.depth;
  frame.mask = buffers.mask * 255;
  frame.bgr = cv::Mat(camera.height, camera.width, CV_8UC3, cv::Scalar(128, 128, 128));
  buffers.color.copyTo(frame.bgr, buffers.mask);
  return frame;
}

Sim3d PerturbPose(Rng& rng, const Sim3d& cam_from_obj, double angle_rad, double translation_m) {
  Sim3d out = cam_from_obj;
  out.rotation = RotationOfAngle(rng, angle_rad) * cam_from_obj.rotation;
  out.translation += translation_m * RandomUnitVector(rng);
  return out;
}

}  // namespace grcpose::testing
