// Quadric-error edge collapse (mesh/simplify.h), judged by what it is for: renders of the
// decimated mesh in a hypothesis-sized crop match the original's.

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>

#include "grcpose/core/rng.h"
#include "grcpose/geometry/so3.h"
#include "grcpose/mesh/simplify.h"
#include "grcpose/render/rasterizer.h"
#include "render_test_meshes.h"

namespace grcpose {
namespace {

constexpr double kRadius = 0.1;

Mesh Blob() {
  Rng rng(3, 0, "decimate_test_blob");
  Mesh mesh = testing::MakeBlob(rng, kRadius, 100, 76);  // 15000 faces
  mesh.vertex_colors.resize(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3f& p = mesh.vertices[i];
    mesh.vertex_colors[i] = Eigen::Vector3f(0.5f + 4 * p.x(), 0.5f, 0.5f - 4 * p.z());
  }
  return mesh;
}

// Mask IoU and mean |depth difference| (m, over pixels both cover) of 64 x 64 crops around the
// object, as the emission renders candidates, over a few poses.
struct CropAgreement {
  double min_iou = 1, max_mean_depth_m = 0;
};

CropAgreement CompareCrops(const Mesh& a, const Mesh& b) {
  const PinholeCamera camera =
      PinholeCamera::FromK((Mat3() << 600, 0, 320, 0, 600, 240, 0, 0, 1).finished(), 640, 480);
  CropAgreement out;
  for (int k = 0; k < 6; ++k) {
    Sim3d pose;
    pose.rotation = So3Exp(Vec3(0.4 * k, 0.9 * k + 0.2, -0.3 * k));
    pose.translation = Vec3(0.02 * k - 0.05, 0.01 * k, 0.6);
    const auto uv = camera.Project(pose.translation);
    const double side = 2.4 * kRadius * camera.fx / 0.6;
    const RenderBuffers ra = RenderRoi(a, pose, camera, uv->x() - side / 2, uv->y() - side / 2,
                                       side, side, 64, 64, kRenderDepthMask);
    const RenderBuffers rb = RenderRoi(b, pose, camera, uv->x() - side / 2, uv->y() - side / 2,
                                       side, side, 64, 64, kRenderDepthMask);
    const double inter = cv::countNonZero(ra.mask & rb.mask);
    const double uni = cv::countNonZero(ra.mask | rb.mask);
    out.min_iou = std::min(out.min_iou, inter / uni);
    double depth_sum = 0;
    int both = 0;
    for (int y = 0; y < 64; ++y) {
      for (int x = 0; x < 64; ++x) {
        const float za = ra.depth.at<float>(y, x), zb = rb.depth.at<float>(y, x);
        if (za > 0 && zb > 0) {
          depth_sum += std::abs(za - zb);
          ++both;
        }
      }
    }
    out.max_mean_depth_m = std::max(out.max_mean_depth_m, depth_sum / std::max(1, both));
  }
  return out;
}

TEST(DecimateByEdgeCollapse, KeepsTheCropRendersOfAClosedBlob) {
  const Mesh blob = Blob();
  ASSERT_TRUE(IsClosedOutwardSurface(blob));
  const Mesh small = DecimateByEdgeCollapse(blob, 2000);
  EXPECT_LE(small.faces.size(), 2000u);
  EXPECT_GE(small.faces.size(), 1990u);
  EXPECT_TRUE(IsClosedOutwardSurface(small));  // manifold, no flipped face
  EXPECT_EQ(small.vertex_colors.size(), small.vertices.size());
  EXPECT_EQ(small.vertex_normals.size(), small.vertices.size());
  const CropAgreement agree = CompareCrops(blob, small);
  EXPECT_GT(agree.min_iou, 0.99);
  EXPECT_LT(agree.max_mean_depth_m, 0.0005);  // 0.5 mm on a 20 cm object
  // Colours follow their surface: the decimated vertex near the +x pole is still red-shifted.
  size_t east = 0;
  for (size_t i = 0; i < small.vertices.size(); ++i) {
    if (small.vertices[i].x() > small.vertices[east].x()) east = i;
  }
  EXPECT_NEAR(small.vertex_colors[east].x(), 0.5 + 4 * small.vertices[east].x(), 0.05);
}

// Vertex clustering to the same budget is what the render mesh used before: it shrinks and
// roughens the silhouette, which the edge collapse does not.
TEST(DecimateByEdgeCollapse, IsCloserThanVertexClustering) {
  const Mesh blob = Blob();
  const Mesh collapsed = DecimateByEdgeCollapse(blob, 1000);
  Mesh clustered;
  for (double cell = 0.002; cell < 0.1; cell *= 1.1) {
    clustered = ClusterVertices(blob, cell);
    if (clustered.faces.size() <= 1000) break;
  }
  EXPECT_GT(CompareCrops(blob, collapsed).min_iou, CompareCrops(blob, clustered).min_iou);
}

TEST(DecimateByEdgeCollapse, HoldsOpenBoundariesAndIsDeterministic) {
  // A flat 60 x 60 grid (7200 faces): every interior collapse is free, so only the boundary
  // planes keep the outline; the rectangle must keep its corners.
  const Mesh grid = testing::MakeGridRectangle(-0.1, -0.05, 0.1, 0.05, 60, 60);
  const Mesh small = DecimateByEdgeCollapse(grid, 200);
  EXPECT_LE(small.faces.size(), 200u);
  const Eigen::AlignedBox3d box = MeshBoundingBox(small);
  EXPECT_NEAR(box.min().x(), -0.1, 1e-6);
  EXPECT_NEAR(box.max().x(), 0.1, 1e-6);
  EXPECT_NEAR(box.min().y(), -0.05, 1e-6);
  EXPECT_NEAR(box.max().y(), 0.05, 1e-6);
  double area = 0;
  for (const Eigen::Vector3i& f : small.faces) {
    const Vec3 a = small.vertices[f[0]].cast<double>(), b = small.vertices[f[1]].cast<double>(),
               c = small.vertices[f[2]].cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  EXPECT_NEAR(area, 0.2 * 0.1, 1e-6);  // no fold, no hole
  const Mesh again = DecimateByEdgeCollapse(grid, 200);
  ASSERT_EQ(again.faces.size(), small.faces.size());
  for (size_t i = 0; i < small.faces.size(); ++i) EXPECT_EQ(again.faces[i], small.faces[i]);
  for (size_t i = 0; i < small.vertices.size(); ++i)
    EXPECT_EQ(again.vertices[i], small.vertices[i]);
}

// Colour painted on a flat face (vertex colours, as a generated mesh carries its texture) must
// survive: a position-only simplifier collapses every interior vertex of a plane for free and
// blends the ten stripes of this one into each other.
TEST(DecimateByEdgeCollapse, KeepsAColourPatternOnAFlatFace) {
  Mesh grid = testing::MakeGridRectangle(-0.1, -0.1, 0.1, 0.1, 60, 60);  // 7200 faces
  grid.vertex_colors.resize(grid.vertices.size());
  for (size_t i = 0; i < grid.vertices.size(); ++i) {
    const bool red = static_cast<int>(std::floor((grid.vertices[i].x() + 0.1) / 0.02)) % 2 == 0;
    grid.vertex_colors[i] =
        red ? Eigen::Vector3f(0.9f, 0.1f, 0.1f) : Eigen::Vector3f(0.1f, 0.1f, 0.9f);
  }
  const Mesh small = DecimateByEdgeCollapse(grid, 200);
  EXPECT_LE(small.faces.size(), 200u);
  const PinholeCamera camera =
      PinholeCamera::FromK((Mat3() << 600, 0, 320, 0, 600, 240, 0, 0, 1).finished(), 640, 480);
  Sim3d pose;
  pose.translation = Vec3(0, 0, 0.6);
  const RenderBuffers a = RenderRoi(grid, pose, camera, 200, 120, 240, 240, 64, 64, kRenderColor);
  const RenderBuffers b = RenderRoi(small, pose, camera, 200, 120, 240, 240, 64, 64, kRenderColor);
  cv::Mat diff;
  cv::absdiff(a.color, b.color, diff);
  const cv::Scalar mean = cv::mean(diff);
  // Of 255 (the stripes differ by 204). Colour-blind collapses (meshoptimizer 0.18) give 7.3.
  EXPECT_LT((mean[0] + mean[1] + mean[2]) / 3, 1.0);
}

TEST(SimplifyForRendering, KeepsAMeshWithinTheBudget) {
  const Mesh blob = Blob();
  const Mesh same = SimplifyForRendering(blob, 20000);
  EXPECT_EQ(same.faces.size(), blob.faces.size());
  EXPECT_LE(SimplifyForRendering(blob, 3000).faces.size(), 3000u);
}

}  // namespace
}  // namespace grcpose
