#include "grcpose/render/rasterizer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numbers>
#include <set>
#include <thread>

#include "grcpose/core/error.h"
#include "grcpose/core/rng.h"
#include "grcpose/geometry/so3.h"
#include "render/render_test_meshes.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using testing::MakeBlob;
using testing::MakeCube;
using testing::MakeGridRectangle;
using testing::MakeRectangle;
using testing::MakeTriangleSoup;
using testing::MakeUvSphere;
using testing::Translation;

PinholeCamera Camera(int width = 640, int height = 480, double f = 500) {
  PinholeCamera c;
  c.fx = f;
  c.fy = f;
  c.cx = width / 2.0;
  c.cy = height / 2.0;
  c.width = width;
  c.height = height;
  return c;
}

Vec3 PixelRay(const PinholeCamera& cam, int x, int y) {
  return Vec3((x + 0.5 - cam.cx) / cam.fx, (y + 0.5 - cam.cy) / cam.fy, 1.0);
}

int CountNonZero(const cv::Mat& mask) { return cv::countNonZero(mask); }

// Object-frame rectangle whose projection at depth z (identity rotation) is [u0, u1] x [v0, v1].
Mesh RectangleProjectingTo(const PinholeCamera& cam, double z, double u0, double v0, double u1,
                           double v1) {
  return MakeRectangle((u0 - cam.cx) * z / cam.fx, (v0 - cam.cy) * z / cam.fy,
                       (u1 - cam.cx) * z / cam.fx, (v1 - cam.cy) * z / cam.fy);
}

// Number of pixels whose coverage differs from the rectangle of pixels [x0, x1) x [y0, y1).
int CoverageMismatches(const cv::Mat& mask, int x0, int y0, int x1, int y1) {
  int bad = 0;
  for (int y = 0; y < mask.rows; ++y) {
    for (int x = 0; x < mask.cols; ++x) {
      const bool inside = x >= x0 && x < x1 && y >= y0 && y < y1;
      bad += (mask.at<uint8_t>(y, x) != 0) != inside;
    }
  }
  return bad;
}

TEST(Render, FrontoParallelRectangleCoversExactPixelsAtExactDepth) {
  const PinholeCamera cam = Camera();
  struct Case {
    double u0, v0, u1, v1;  // projected edges
    int x0, y0, x1, y1;     // expected covered pixels [x0, x1) x [y0, y1)
  };
  // Edges through pixel centres (top-left rule: left/top included, right/bottom excluded), on
  // pixel borders, and in between.
  const Case cases[] = {{100.5, 50.5, 300.5, 150.5, 100, 50, 300, 150},
                        {100.0, 50.0, 300.0, 150.0, 100, 50, 300, 150},
                        {100.25, 50.75, 300.75, 150.25, 100, 51, 301, 150}};
  for (const double z : {2.0, 1.37}) {
    for (const Case& c : cases) {
      const Mesh rect = RectangleProjectingTo(cam, z, c.u0, c.v0, c.u1, c.v1);
      const RenderBuffers b =
          RenderMesh(rect, Translation(0, 0, z), cam, kRenderDepthMask | kRenderFaceId);
      EXPECT_EQ(CoverageMismatches(b.mask, c.x0, c.y0, c.x1, c.y1), 0)
          << "edges " << c.u0 << " " << c.v0 << " " << c.u1 << " " << c.v1;
      EXPECT_EQ(CountNonZero(b.mask), (c.x1 - c.x0) * (c.y1 - c.y0));
      int wrong_depth = 0;
      for (int y = 0; y < cam.height; ++y) {
        for (int x = 0; x < cam.width; ++x) {
          const float d = b.depth.at<float>(y, x);
          const bool covered = b.mask.at<uint8_t>(y, x) != 0;
          const int face = b.face_id.at<int32_t>(y, x);
          if (covered) {
            wrong_depth += d != static_cast<float>(z);
            EXPECT_TRUE(face == 0 || face == 1);
          } else {
            wrong_depth += d != 0.0f;
            EXPECT_EQ(face, -1);
          }
        }
      }
      EXPECT_EQ(wrong_depth, 0) << "z " << z;
    }
  }
}

TEST(Render, TiltedPlaneDepthIsTheRayPlaneIntersection) {
  const PinholeCamera cam = Camera();
  const Mesh plane = MakeRectangle(-0.6, -0.5, 0.6, 0.5);  // two large triangles
  Sim3d cam_from_obj;
  cam_from_obj.rotation = So3Exp(Vec3(0.9, 0.35, 0.1).normalized() * 60.0 * M_PI / 180.0);
  cam_from_obj.translation = Vec3(0.05, -0.02, 1.5);
  const RenderBuffers b =
      RenderMesh(plane, cam_from_obj, cam, kRenderDepthMask | kRenderObjectCoords);
  // Plane n . X = d in the camera frame.
  const Vec3 n = cam_from_obj.rotation * Vec3(0, 0, 1);
  const double d = n.dot(cam_from_obj.translation);
  const Sim3d obj_from_cam = cam_from_obj.Inverse();
  double max_rel = 0, max_coord_err = 0;
  int covered = 0, coverage_errors = 0;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const Vec3 r = PixelRay(cam, x, y);
      const double z = d / n.dot(r);
      const Vec3 x_obj = obj_from_cam * (z * r);
      const double extent = std::max(std::abs(x_obj.x()) / 0.6, std::abs(x_obj.y()) / 0.5);
      const bool is_covered = b.mask.at<uint8_t>(y, x) != 0;
      // Pixels clearly inside (outside) the rectangle must (must not) be covered.
      if (z > 0 && extent < 0.99 && !is_covered) ++coverage_errors;
      if ((z <= 0 || extent > 1.01) && is_covered) ++coverage_errors;
      if (!is_covered) continue;
      ++covered;
      max_rel = std::max(max_rel, std::abs(b.depth.at<float>(y, x) - z) / z);
      const cv::Vec3f o = b.object_coords.at<cv::Vec3f>(y, x);
      max_coord_err = std::max(max_coord_err, (Vec3(o[0], o[1], o[2]) - x_obj).norm());
    }
  }
  EXPECT_GT(covered, 50000);
  EXPECT_EQ(coverage_errors, 0);
  EXPECT_LT(max_rel, 1e-5);  // affine (non-perspective) interpolation is off by ~1e-2 here
  EXPECT_LT(max_coord_err, 1e-5);
}

// Area (pixels) of the projected silhouette of a sphere: the cone of half-angle alpha around
// the centre direction (angle beta to the optical axis) cut by the plane z = 1 is an ellipse.
double SphereSilhouetteArea(const PinholeCamera& cam, const Vec3& centre, double radius) {
  const double dist = centre.norm();
  const double cos_a2 = 1.0 - radius * radius / (dist * dist);
  const double cos_b = centre.z() / dist, sin_b2 = 1.0 - cos_b * cos_b;
  const double a = cos_a2 - sin_b2;
  const double rhs = cos_b * cos_b - cos_a2 + sin_b2 * cos_b * cos_b / a;
  return std::numbers::pi * rhs / (std::sqrt(a) * std::sqrt(cos_a2)) * cam.fx * cam.fy;
}

TEST(Render, SphereSilhouetteAreaMatchesTheProjectedEllipse) {
  const PinholeCamera cam = Camera();
  const Mesh sphere = MakeUvSphere(0.2, 128, 96);
  for (const Vec3& centre : {Vec3(0, 0, 1.0), Vec3(0.35, -0.2, 1.2), Vec3(-0.3, 0.2, 1.1)}) {
    const RenderBuffers b =
        RenderMesh(sphere, Translation(centre.x(), centre.y(), centre.z()), cam, kRenderMask);
    const double expected = SphereSilhouetteArea(cam, centre, 0.2);
    EXPECT_NEAR(CountNonZero(b.mask) / expected, 1.0, 0.01) << centre.transpose();
  }
}

TEST(Render, CubeSeenFromACornerShowsExactlyThreeFaces) {
  const PinholeCamera cam = Camera();
  const Mesh cube = MakeCube(0.1);
  Sim3d cam_from_obj;
  // The corner direction (1, 1, 1) points at the camera (camera looks along +z).
  cam_from_obj.rotation =
      Eigen::Quaterniond::FromTwoVectors(Vec3(1, 1, 1).normalized(), Vec3(0, 0, -1))
          .toRotationMatrix();
  cam_from_obj.translation = Vec3(0.01, 0.02, 0.9);
  const RenderBuffers b =
      RenderMesh(cube, cam_from_obj, cam, kRenderFaceId | kRenderNormals | kRenderMask);
  int side_pixels[6] = {0, 0, 0, 0, 0, 0};
  double max_normal_err = 0;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const int face = b.face_id.at<int32_t>(y, x);
      if (face < 0) continue;
      ASSERT_LT(face, 12);
      ++side_pixels[face / 2];
      const Vec3 expected = cam_from_obj.rotation * testing::CubeSideNormal(face / 2);
      const cv::Vec3f n = b.normals.at<cv::Vec3f>(y, x);
      max_normal_err = std::max(max_normal_err, (Vec3(n[0], n[1], n[2]) - expected).norm());
    }
  }
  // Sides +x, +y, +z (0, 2, 4) visible with about equal areas; the others hidden.
  for (int side : {1, 3, 5}) EXPECT_EQ(side_pixels[side], 0) << side;
  for (int side : {0, 2, 4}) {
    EXPECT_GT(side_pixels[side], 3000) << side;
    EXPECT_NEAR(3.0 * side_pixels[side] / (side_pixels[0] + side_pixels[2] + side_pixels[4]), 1.0,
                0.05);
  }
  EXPECT_LT(max_normal_err, 1e-5);

  // Looking straight at side -z only that side is visible. (Off the pixel grid: a pixel centre
  // exactly on a cube edge is a depth tie between two sides, which the first drawn wins.)
  const RenderBuffers front =
      RenderMesh(cube, Translation(0.0123, 0.0071, 0.9), cam, kRenderFaceId);
  std::set<int> sides;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const int face = front.face_id.at<int32_t>(y, x);
      if (face >= 0) sides.insert(face / 2);
    }
  }
  EXPECT_EQ(sides, std::set<int>({5}));
}

TEST(Render, NearerItemWinsInOneZBufferRegardlessOfOrder) {
  const PinholeCamera cam = Camera();
  const Mesh sphere = MakeUvSphere(0.15, 64, 48);
  const Mesh cube = MakeCube(0.12);
  RenderItem near_item{&sphere, Translation(-0.05, 0.0, 0.8), 3};
  RenderItem far_item{&cube, Translation(0.1, 0.03, 1.1), 7};
  const RenderBuffers near_only = Render({near_item}, cam, kRenderDepthMask);
  const RenderBuffers far_only = Render({far_item}, cam, kRenderDepthMask);
  const RenderBuffers both = Render({far_item, near_item}, cam, kRenderDepthMask | kRenderFaceId);
  const RenderBuffers swapped = Render({near_item, far_item}, cam, kRenderDepthMask);
  int overlap = 0, errors = 0;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const bool n = near_only.mask.at<uint8_t>(y, x) != 0;
      const bool f = far_only.mask.at<uint8_t>(y, x) != 0;
      overlap += n && f;
      const uint8_t expected = n ? 3 : (f ? 7 : 0);
      const float expected_depth =
          n ? near_only.depth.at<float>(y, x) : (f ? far_only.depth.at<float>(y, x) : 0.0f);
      errors += both.mask.at<uint8_t>(y, x) != expected;
      errors += both.depth.at<float>(y, x) != expected_depth;
    }
  }
  EXPECT_GT(overlap, 5000);
  EXPECT_EQ(errors, 0);
  EXPECT_EQ(cv::norm(both.mask, swapped.mask, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(both.depth, swapped.depth, cv::NORM_INF), 0);
}

TEST(Render, ObjectCoordinatesMapBackToTheUnprojectedDepth) {
  Rng rng(testing::TestSeed());
  const PinholeCamera cam = Camera();
  const Mesh blob = MakeBlob(rng, 0.1, 80, 60);
  for (int trial = 0; trial < 3; ++trial) {
    Sim3d cam_from_obj;
    cam_from_obj.rotation = testing::RandomRotation(rng);
    cam_from_obj.translation = Vec3(rng.Uniform(-0.1, 0.1), rng.Uniform(-0.1, 0.1), 0.8);
    cam_from_obj.scale = rng.Uniform(0.5, 2.0);
    const RenderBuffers b =
        RenderMesh(blob, cam_from_obj, cam, kRenderDepth | kRenderObjectCoords | kRenderMask);
    int covered = 0;
    double max_err = 0;
    for (int y = 0; y < cam.height; ++y) {
      for (int x = 0; x < cam.width; ++x) {
        const float z = b.depth.at<float>(y, x);
        if (z == 0) continue;
        ++covered;
        const cv::Vec3f o = b.object_coords.at<cv::Vec3f>(y, x);
        const Vec3 p = cam_from_obj * Vec3(o[0], o[1], o[2]);
        const Vec3 q = cam.Unproject(Vec2(x + 0.5, y + 0.5), z);
        max_err = std::max(max_err, (p - q).norm() / z);
      }
    }
    EXPECT_GT(covered, 2000);
    EXPECT_LT(max_err, 1e-5);
  }
}

// Renders each face alone and checks that the faces' coverages are disjoint and that their
// union is the coverage of the whole mesh.
void ExpectEveryPixelCoveredOnce(const Mesh& mesh, const Sim3d& cam_from_obj,
                                 const PinholeCamera& cam, int expected_total = -1) {
  const RenderBuffers all = RenderMesh(mesh, cam_from_obj, cam, kRenderMask);
  cv::Mat count = cv::Mat::zeros(cam.height, cam.width, CV_32S);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    Mesh single;
    single.vertices = mesh.vertices;
    single.faces = {mesh.faces[f]};
    const RenderBuffers b = RenderMesh(single, cam_from_obj, cam, kRenderMask);
    cv::Mat ones;
    b.mask.convertTo(ones, CV_32S);
    count += ones;
  }
  double max_count = 0;
  cv::minMaxLoc(count, nullptr, &max_count);
  EXPECT_EQ(max_count, 1) << "a pixel is covered by two faces";
  cv::Mat union_mask = count > 0;
  EXPECT_EQ(cv::countNonZero(union_mask != (all.mask > 0)), 0);
  if (expected_total >= 0) {
    EXPECT_EQ(cv::countNonZero(all.mask), expected_total);
  }
}

TEST(Render, SharedEdgesCoverEveryPixelExactlyOnce) {
  const PinholeCamera cam = Camera(160, 120, 150);
  // A square whose diagonal passes through pixel centres (k + 0.5, k + 0.5).
  const Mesh square = RectangleProjectingTo(cam, 1.0, 20.5, 10.5, 120.5, 110.5);
  ExpectEveryPixelCoveredOnce(square, Translation(0, 0, 1.0), cam, 100 * 100);

  // A fan of triangles around a vertex at a pixel centre, with outer vertices on pixel centres
  // at varying depths: many centres lie exactly on shared edges and on the shared vertex.
  Rng rng(testing::TestSeed());
  Mesh fan;
  fan.vertices.push_back(cam.Unproject(Vec2(80.5, 60.5), 1.0).cast<float>());
  const int spokes = 14;
  for (int k = 0; k < spokes; ++k) {
    const double angle = 2 * M_PI * (k + rng.Uniform(-0.3, 0.3)) / spokes;
    const double radius = rng.Uniform(20, 55);
    const Vec2 uv(std::round(80 + radius * std::cos(angle)) + 0.5,
                  std::round(60 + radius * std::sin(angle)) + 0.5);
    fan.vertices.push_back(cam.Unproject(uv, rng.Uniform(0.8, 1.3)).cast<float>());
  }
  for (int k = 0; k < spokes; ++k) fan.faces.emplace_back(0, 1 + k, 1 + (k + 1) % spokes);
  ExpectEveryPixelCoveredOnce(fan, Sim3d::Identity(), cam);

  // A jittered grid under a generic pose (no edge on a special position).
  Mesh grid = MakeGridRectangle(-0.3, -0.25, 0.3, 0.25, 6, 5);
  for (Eigen::Vector3f& v : grid.vertices) {
    v += Eigen::Vector3f(rng.Uniform(-0.02, 0.02), rng.Uniform(-0.02, 0.02),
                         rng.Uniform(-0.02, 0.02));
  }
  Sim3d pose;
  pose.rotation = So3Exp(Vec3(0.3, -0.4, 0.2));
  pose.translation = Vec3(0, 0, 1.2);
  ExpectEveryPixelCoveredOnce(grid, pose, cam);
}

TEST(RenderRoi, EqualsTheCropOfTheFullRenderAtScaleOne) {
  Rng rng(testing::TestSeed());
  const PinholeCamera cam = Camera();
  Mesh blob = MakeBlob(rng, 0.12, 90, 60);
  blob.vertex_colors.assign(blob.vertices.size(), Eigen::Vector3f(0.8f, 0.3f, 0.1f));
  Sim3d cam_from_obj;
  cam_from_obj.rotation = testing::RandomRotation(rng);
  cam_from_obj.translation = Vec3(0.02, -0.01, 0.7);
  const RenderBuffers full = RenderMesh(blob, cam_from_obj, cam, kRenderAll);
  const int x0 = 250, y0 = 170, w = 128, h = 96;
  const RenderBuffers roi = RenderRoi(blob, cam_from_obj, cam, x0, y0, w, h, w, h, kRenderAll);
  const cv::Rect rect(x0, y0, w, h);
  ASSERT_EQ(roi.mask.size(), cv::Size(w, h));
  EXPECT_GT(cv::countNonZero(roi.mask), 3000);
  EXPECT_EQ(cv::norm(roi.mask, full.mask(rect), cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(roi.face_id, full.face_id(rect), cv::NORM_INF), 0);
  EXPECT_LT(cv::norm(roi.depth, full.depth(rect), cv::NORM_INF), 1e-6);
  EXPECT_LT(cv::norm(roi.object_coords, full.object_coords(rect), cv::NORM_INF), 1e-6);
  EXPECT_LT(cv::norm(roi.normals, full.normals(rect), cv::NORM_INF), 1e-5);
  EXPECT_LE(cv::norm(roi.color, full.color(rect), cv::NORM_INF), 1);
}

TEST(RenderRoi, ScaledCropSamplesTheSurfaceAtTheRoiPixelCentres) {
  const PinholeCamera cam = Camera();
  const double radius = 0.1;
  const Vec3 centre(0.05, 0.02, 0.8);
  const Mesh sphere = MakeUvSphere(radius, 128, 96);
  // A 2x magnified ROI around the sphere: crop 100 x 80 rendered at 200 x 160.
  const PinholeCamera roi_cam = cam.CroppedAndScaled(300, 220, 100, 80, 200, 160);
  const RenderBuffers roi = RenderRoi(sphere, Translation(centre.x(), centre.y(), centre.z()), cam,
                                      300, 220, 100, 80, 200, 160, kRenderDepthMask);
  int covered = 0, errors = 0;
  for (int y = 0; y < roi_cam.height; ++y) {
    for (int x = 0; x < roi_cam.width; ++x) {
      // Ray-sphere: |t r - c|^2 = R^2, nearest root; depth = t (r_z = 1).
      const Vec3 r = PixelRay(roi_cam, x, y);
      const double a = r.squaredNorm(), bq = -2 * r.dot(centre);
      const double c = centre.squaredNorm() - radius * radius;
      const double disc = bq * bq - 4 * a * c;
      const float z = roi.depth.at<float>(y, x);
      if (disc < 0) {
        errors += z != 0;  // a silhouette pixel may be covered only near the rim
        continue;
      }
      const double t = (-bq - std::sqrt(disc)) / (2 * a);
      if (z == 0) continue;
      // Away from grazing rays, where the inscribed tessellation's depth error is amplified.
      const double miss = (centre - centre.dot(r) / a * r).norm();
      if (miss > 0.9 * radius) continue;
      ++covered;
      if (std::abs(z - t) > 2e-3 * t) ++errors;
    }
  }
  EXPECT_GT(covered, 10000);
  EXPECT_EQ(errors, 0);
  // The ROI covers the same image area at 4x the pixel count.
  const RenderBuffers full =
      RenderMesh(sphere, Translation(centre.x(), centre.y(), centre.z()), cam, kRenderMask);
  const double full_area = cv::countNonZero(full.mask(cv::Rect(300, 220, 100, 80)));
  EXPECT_NEAR(cv::countNonZero(roi.mask) / (4 * full_area), 1.0, 0.02);
}

TEST(Render, Sim3ScaleScalesTheSilhouetteButNotTheObjectCoordinates) {
  const PinholeCamera cam = Camera();
  const Mesh sphere = MakeUvSphere(0.1, 128, 96);
  Sim3d cam_from_obj = Translation(0.02, 0.01, 1.0);
  cam_from_obj.scale = 2.0;
  const RenderBuffers b =
      RenderMesh(sphere, cam_from_obj, cam, kRenderMask | kRenderObjectCoords | kRenderDepth);
  EXPECT_NEAR(CountNonZero(b.mask) / SphereSilhouetteArea(cam, cam_from_obj.translation, 0.2), 1.0,
              0.01);
  double min_r = 1e9, max_r = 0, min_depth = 1e9;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      if (b.mask.at<uint8_t>(y, x) == 0) continue;
      const cv::Vec3f o = b.object_coords.at<cv::Vec3f>(y, x);
      const double r = Vec3(o[0], o[1], o[2]).norm();
      min_r = std::min(min_r, r);
      max_r = std::max(max_r, r);
      min_depth = std::min<double>(min_depth, b.depth.at<float>(y, x));
    }
  }
  EXPECT_GT(min_r, 0.0995);  // inscribed tessellation: slightly inside the unit-scale sphere
  EXPECT_LT(max_r, 0.1 + 1e-6);
  EXPECT_NEAR(min_depth, 1.0 - 0.2, 1e-3);

  // The same as pre-scaled vertices with scale 1 (up to a few pixels of rounding).
  Mesh scaled = sphere;
  for (Eigen::Vector3f& v : scaled.vertices) v *= 2.0f;
  const RenderBuffers b2 = RenderMesh(scaled, Translation(0.02, 0.01, 1.0), cam, kRenderMask);
  EXPECT_LE(cv::countNonZero(b.mask != b2.mask), 5);
}

TEST(Render, NearPlaneClipsTrianglesAndSkipsMeshesBehindTheCamera) {
  const PinholeCamera cam = Camera();
  const Mesh sphere = MakeUvSphere(0.2, 64, 48);
  const RenderBuffers behind = RenderMesh(sphere, Translation(0, 0, -1.0), cam, kRenderAll);
  EXPECT_EQ(cv::countNonZero(behind.mask), 0);
  EXPECT_EQ(cv::countNonZero(behind.depth), 0);

  // Camera inside the sphere: every pixel sees the far side; the near side is clipped away.
  const RenderBuffers inside = RenderMesh(sphere, Translation(0, 0, 0.05), cam, kRenderDepthMask);
  double min_depth = 1e9;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const float z = inside.depth.at<float>(y, x);
      if (z > 0) min_depth = std::min<double>(min_depth, z);
    }
  }
  EXPECT_GT(cv::countNonZero(inside.mask), 0);
  EXPECT_GE(min_depth, 1e-3 * (1 - 1e-6));
}

// A floor y = 0.5 below the camera as one quad from z = z_min to z = 20, |x| <= 100. With
// f = 200, c = (320, 240), its row v sees depth 0.5 f / (v - 240).
void ExpectFloorRows(double z_min, double z_near, int first_row, int last_row) {
  PinholeCamera cam = Camera(640, 480, 200);
  Mesh floor;
  const float z0 = static_cast<float>(z_min);
  floor.vertices = {
      {-100.f, 0.5f, z0}, {100.f, 0.5f, z0}, {100.f, 0.5f, 20.f}, {-100.f, 0.5f, 20.f}};
  floor.faces = {{0, 1, 2}, {0, 2, 3}};
  RenderOptions options;
  options.z_near_m = z_near;
  const RenderBuffers b = RenderMesh(floor, Sim3d::Identity(), cam, kRenderDepthMask, options);
  int coverage_errors = 0;
  double max_rel = 0;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const bool expected = y >= first_row && y <= last_row;
      const float z = b.depth.at<float>(y, x);
      coverage_errors += (z > 0) != expected;
      if (z > 0) {
        const double analytic = 0.5 * cam.fy / (y + 0.5 - cam.cy);
        max_rel = std::max(max_rel, std::abs(z - analytic) / analytic);
      }
    }
  }
  EXPECT_EQ(coverage_errors, 0) << "z_min " << z_min << " z_near " << z_near;
  EXPECT_LT(max_rel, 1e-5);
}

TEST(Render, FloorCrossingTheNearPlaneIsClippedExactlyThere) {
  // Starts behind the camera; clipped at z = 0.5, i.e. at v = 240 + 200 = 440; the far edge
  // z = 20 projects to v = 245.
  ExpectFloorRows(-5.0, 0.5, 245, 439);
}

TEST(Render, VerticesProjectingFarOutsideTheImageAreClippedToTheGuardBand) {
  // A vertex at z = 1.5 mm, x = 100 m projects to u ~ 1.3e7 px.
  ExpectFloorRows(0.0015, 1e-3, 245, 479);
}

// Brute-force reference: nearest ray-triangle hit (Moller-Trumbore) per pixel centre.
TEST(Render, MatchesBruteForceRayCastingOnATriangleSoup) {
  Rng rng(testing::TestSeed());
  const PinholeCamera cam = Camera(160, 120, 150);
  const Mesh soup = MakeTriangleSoup(rng, 400, Vec3(0, 0, 1.0), Vec3(0.5, 0.4, 0.3), 0.25);
  const RenderBuffers b = RenderMesh(soup, Sim3d::Identity(), cam, kRenderDepth | kRenderFaceId);
  int covered = 0, mismatches = 0;
  double max_rel = 0;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const Vec3 r = PixelRay(cam, x, y);
      double best = 1e30;
      int best_face = -1;
      for (size_t f = 0; f < soup.faces.size(); ++f) {
        const Vec3 p0 = soup.vertices[soup.faces[f][0]].cast<double>();
        const Vec3 e1 = soup.vertices[soup.faces[f][1]].cast<double>() - p0;
        const Vec3 e2 = soup.vertices[soup.faces[f][2]].cast<double>() - p0;
        const Vec3 pv = r.cross(e2);
        const double det = e1.dot(pv);
        if (std::abs(det) < 1e-15) continue;
        const Vec3 tv = -p0;
        const double u = tv.dot(pv) / det;
        const Vec3 qv = tv.cross(e1);
        const double v = r.dot(qv) / det;
        const double t = e2.dot(qv) / det;
        if (u < 0 || v < 0 || u + v > 1 || t <= 0) continue;
        if (t < best) {
          best = t;
          best_face = static_cast<int>(f);
        }
      }
      const int face = b.face_id.at<int32_t>(y, x);
      covered += best_face >= 0;
      if (face != best_face) {
        ++mismatches;
      } else if (face >= 0) {
        max_rel = std::max(max_rel, std::abs(b.depth.at<float>(y, x) - best) / best);
      }
    }
  }
  EXPECT_GT(covered, 8000);
  // Differences only where a pixel centre is within snapping distance (1/512 px) of an edge.
  EXPECT_LE(mismatches, covered / 200);
  EXPECT_LT(max_rel, 1e-5);
}

TEST(Render, VertexColoursAreInterpolatedPerspectiveCorrectly) {
  const PinholeCamera cam = Camera();
  Mesh rect = MakeRectangle(-0.5, -0.4, 0.5, 0.4);
  // Red at x = -0.5, blue at x = 0.5: colour linear in object x.
  for (const Eigen::Vector3f& v : rect.vertices) {
    rect.vertex_colors.emplace_back(v.x() < 0 ? 1.0f : 0.0f, 0.0f, v.x() < 0 ? 0.0f : 1.0f);
  }
  RenderOptions no_shading;
  no_shading.ambient = 1.0;
  Sim3d cam_from_obj;
  cam_from_obj.rotation = So3Exp(Vec3(0.2, 1.0, 0).normalized() * 1.0);
  cam_from_obj.translation = Vec3(0, 0, 1.2);
  const RenderBuffers b =
      RenderMesh(rect, cam_from_obj, cam, kRenderColor | kRenderObjectCoords, no_shading);
  int covered = 0, errors = 0;
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const cv::Vec3b c = b.color.at<cv::Vec3b>(y, x);
      const cv::Vec3f o = b.object_coords.at<cv::Vec3f>(y, x);
      if (o == cv::Vec3f(0, 0, 0)) continue;
      ++covered;
      const double s = (o[0] + 0.5) / 1.0;  // 0 red .. 1 blue
      errors += std::abs(c[0] - 255 * s) > 1.0 || c[1] != 0 || std::abs(c[2] - 255 * (1 - s)) > 1.0;
    }
  }
  EXPECT_GT(covered, 20000);
  EXPECT_EQ(errors, 0);
}

TEST(Render, LambertShadingAndGreyWithoutAppearance) {
  const PinholeCamera cam = Camera();
  const Mesh rect = MakeRectangle(-0.3, -0.3, 0.3, 0.3);
  // Facing the camera-side light: full brightness of the 0.5 grey albedo.
  const RenderBuffers facing = RenderMesh(rect, Translation(0, 0, 1), cam, kRenderColor);
  const cv::Vec3b grey = facing.color.at<cv::Vec3b>(240, 320);
  EXPECT_NEAR(grey[0], 127.5, 1.0);
  EXPECT_TRUE(grey[0] == grey[1] && grey[1] == grey[2]);
  EXPECT_EQ(facing.color.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  // Tilted by 60 degrees: ambient + (1 - ambient) cos 60.
  Sim3d tilted = Translation(0, 0, 1);
  tilted.rotation = So3Exp(Vec3(0, M_PI / 3, 0));
  const RenderOptions options;
  const RenderBuffers b = RenderMesh(rect, tilted, cam, kRenderColor | kRenderNormals, options);
  const double expected = 127.5 * (options.ambient + (1 - options.ambient) * 0.5);
  const cv::Vec3b c = b.color.at<cv::Vec3b>(240, 320);
  EXPECT_NEAR(c[0], expected, 1.0);
  EXPECT_EQ(c[0], c[1]);
  EXPECT_EQ(c[1], c[2]);
  // The normal is the rotated -z axis, facing the camera.
  const cv::Vec3f n = b.normals.at<cv::Vec3f>(240, 320);
  EXPECT_NEAR((Vec3(n[0], n[1], n[2]) - tilted.rotation * Vec3(0, 0, -1)).norm(), 0, 1e-6);
  // Seen from behind, the normal is turned towards the camera.
  Sim3d behind = Translation(0, 0, 1);
  behind.rotation = So3Exp(Vec3(0, M_PI, 0));
  const RenderBuffers back = RenderMesh(rect, behind, cam, kRenderNormals);
  const cv::Vec3f nb = back.normals.at<cv::Vec3f>(240, 320);
  EXPECT_NEAR(nb[2], -1.0f, 1e-6);
}

TEST(Render, TextureIsSampledBilinearlyWithVUp) {
  const PinholeCamera cam = Camera();
  // Projects to u in [100, 300], v in [100, 300]: texel (i, j) of the 2x2 texture has its centre
  // at image (150 + 100 i, 150 + 100 j).
  Mesh rect = RectangleProjectingTo(cam, 1.0, 100, 100, 300, 300);
  rect.texture = cv::Mat(2, 2, CV_8UC3);
  rect.texture.at<cv::Vec3b>(0, 0) = cv::Vec3b(200, 0, 0);      // top-left
  rect.texture.at<cv::Vec3b>(0, 1) = cv::Vec3b(0, 200, 0);      // top-right
  rect.texture.at<cv::Vec3b>(1, 0) = cv::Vec3b(0, 0, 200);      // bottom-left
  rect.texture.at<cv::Vec3b>(1, 1) = cv::Vec3b(100, 100, 100);  // bottom-right
  RenderOptions no_shading;
  no_shading.ambient = 1.0;
  const RenderBuffers b = RenderMesh(rect, Translation(0, 0, 1), cam, kRenderColor, no_shading);
  auto close = [](const cv::Vec3b& got, const cv::Vec3d& want, double tol) {
    return std::abs(got[0] - want[0]) <= tol && std::abs(got[1] - want[1]) <= tol &&
           std::abs(got[2] - want[2]) <= tol;
  };
  // Pixel centres 0.5 px (1% of a texel) from the texel centres.
  EXPECT_TRUE(close(b.color.at<cv::Vec3b>(150, 150), {200, 0, 0}, 3))
      << b.color.at<cv::Vec3b>(150, 150);
  EXPECT_TRUE(close(b.color.at<cv::Vec3b>(150, 250), {0, 200, 0}, 3))
      << b.color.at<cv::Vec3b>(150, 250);
  EXPECT_TRUE(close(b.color.at<cv::Vec3b>(250, 150), {0, 0, 200}, 3))
      << b.color.at<cv::Vec3b>(250, 150);
  EXPECT_TRUE(close(b.color.at<cv::Vec3b>(250, 250), {100, 100, 100}, 3));
  // Clamped at the border, bilinear in between: midway between the top texels.
  EXPECT_TRUE(close(b.color.at<cv::Vec3b>(101, 101), {200, 0, 0}, 1));
  EXPECT_TRUE(close(b.color.at<cv::Vec3b>(120, 200), {100, 100, 0}, 3))
      << b.color.at<cv::Vec3b>(120, 200);
  // Vertex colours are ignored when a texture is present.
  rect.vertex_colors.assign(rect.vertices.size(), Eigen::Vector3f(1, 1, 1));
  const RenderBuffers b2 = RenderMesh(rect, Translation(0, 0, 1), cam, kRenderColor, no_shading);
  EXPECT_EQ(cv::norm(b.color, b2.color, cv::NORM_INF), 0);
}

// ResolveSurface gives what the render writes, bit for bit, at every covered pixel: a coloured
// blob with vertex normals (interpolated, Lambert-shaded colour), a textured rectangle, and a
// crop at a scale.
TEST(ResolveSurface, EqualsTheRenderAtEveryCoveredPixel) {
  const PinholeCamera cam = Camera();
  Rng rng(5, 0, "resolve_surface_test");
  Mesh blob = testing::MakeBlob(rng, 0.1, 40, 30);
  blob.vertex_colors.resize(blob.vertices.size());
  for (size_t i = 0; i < blob.vertices.size(); ++i) {
    blob.vertex_colors[i] = Eigen::Vector3f(0.5f + 3 * blob.vertices[i].x(), 0.4f, 0.6f);
  }
  Sim3d blob_pose = Translation(0.02, -0.01, 0.7);
  blob_pose.rotation = So3Exp(Vec3(0.3, -0.5, 0.2));
  Mesh rect = RectangleProjectingTo(cam, 1.0, 100, 100, 300, 300);
  rect.texture = cv::Mat(2, 2, CV_8UC3, cv::Scalar(30, 180, 90));
  rect.texture.at<cv::Vec3b>(1, 0) = cv::Vec3b(0, 0, 200);
  const unsigned attributes = kRenderObjectCoords | kRenderNormals | kRenderColor;
  const std::vector<std::pair<const Mesh*, Sim3d>> cases = {{&blob, blob_pose},
                                                            {&rect, Translation(0, 0, 1)}};
  for (const PinholeCamera& camera : {cam, cam.CroppedAndScaled(250, 170, 140, 140, 96, 96)}) {
    for (const auto& [mesh, pose] : cases) {
      const RenderBuffers full = RenderMesh(*mesh, pose, camera, kRenderAll);
      std::vector<SurfacePixel> pixels;
      for (int y = 0; y < camera.height; ++y) {
        for (int x = 0; x < camera.width; ++x) {
          const int face = full.face_id.at<int32_t>(y, x);
          if (face >= 0) pixels.push_back({x, y, face});
        }
      }
      ASSERT_GT(pixels.size(), 100u);
      const std::vector<SurfaceAttributes> at =
          ResolveSurface({mesh, pose, 1}, camera, pixels, attributes);
      ASSERT_EQ(at.size(), pixels.size());
      int differ = 0;
      for (size_t k = 0; k < pixels.size(); ++k) {
        const int x = pixels[k].x, y = pixels[k].y;
        differ += at[k].point_in_obj != full.object_coords.at<cv::Vec3f>(y, x);
        differ += at[k].normal_in_cam != full.normals.at<cv::Vec3f>(y, x);
        differ += at[k].color != full.color.at<cv::Vec3b>(y, x);
      }
      EXPECT_EQ(differ, 0);
    }
  }
  EXPECT_THROW(ResolveSurface({&blob, blob_pose, 1}, cam, {{10, 10, -1}}, attributes),
               OptionsError);
}

TEST(Render, BackFaceCullingDropsFacesSeenFromBehind) {
  const PinholeCamera cam = Camera();
  const Mesh rect = MakeRectangle(-0.2, -0.2, 0.2, 0.2);
  Sim3d behind = Translation(0, 0, 1);
  behind.rotation = So3Exp(Vec3(M_PI, 0, 0));
  RenderOptions cull;
  cull.cull_back_faces = true;
  EXPECT_GT(cv::countNonZero(RenderMesh(rect, behind, cam, kRenderMask).mask), 10000);
  EXPECT_EQ(cv::countNonZero(RenderMesh(rect, behind, cam, kRenderMask, cull).mask), 0);
  EXPECT_GT(cv::countNonZero(RenderMesh(rect, Translation(0, 0, 1), cam, kRenderMask, cull).mask),
            10000);
  // A closed mesh looks the same with and without culling.
  const Mesh sphere = MakeUvSphere(0.2, 64, 48);
  const RenderBuffers a = RenderMesh(sphere, Translation(0, 0, 1), cam, kRenderDepthMask);
  const RenderBuffers c = RenderMesh(sphere, Translation(0, 0, 1), cam, kRenderDepthMask, cull);
  EXPECT_EQ(cv::norm(a.depth, c.depth, cv::NORM_INF), 0);
}

// closed_surfaces skips back faces; from outside a closed outward surface that changes nothing
// but the silhouette's rounding: the mask is identical, and depth differs only at a few rim
// pixels where snapping let a back face's plane, extrapolated past its true edge, win the
// z-test by a hair.
TEST(Render, ClosedSurfacesSkipBackFacesWithTheSameResult) {
  Rng rng(testing::TestSeed());
  const std::vector<Mesh> meshes = {MakeUvSphere(0.1, 40, 30), MakeBlob(rng, 0.1, 60, 40),
                                    MakeCube(0.08)};
  const PinholeCamera cam = Camera(160, 120, 150);
  RenderOptions closed;
  closed.closed_surfaces = true;
  for (size_t m = 0; m < meshes.size(); ++m) {
    for (int trial = 0; trial < 8; ++trial) {
      Sim3d pose;
      pose.rotation = So3Exp(Vec3(rng.Normal(), rng.Normal(), rng.Normal()));
      pose.translation =
          Vec3(rng.Uniform(-0.1, 0.1), rng.Uniform(-0.08, 0.08), rng.Uniform(0.3, 0.8));
      // Full frame and a downscaled crop (triangles of about a pixel).
      for (const PinholeCamera& c : {cam, cam.CroppedAndScaled(40, 30, 80, 60, 24, 18)}) {
        const RenderBuffers all = RenderMesh(meshes[m], pose, c, kRenderDepthMask);
        const RenderBuffers front = RenderMesh(meshes[m], pose, c, kRenderDepthMask, closed);
        ASSERT_GT(CountNonZero(all.mask), 0);
        EXPECT_EQ(CountNonZero(all.mask != front.mask), 0) << "mesh " << m << " trial " << trial;
        cv::Mat diff;
        cv::absdiff(all.depth, front.depth, diff);
        const cv::Mat rel = diff / (all.depth + 1e-9);
        double max_rel = 0;
        cv::minMaxLoc(rel, nullptr, &max_rel, nullptr, nullptr, all.mask);
        EXPECT_LT(max_rel, 1e-3) << "mesh " << m << " trial " << trial;
        EXPECT_LE(CountNonZero(rel > 1e-6), CountNonZero(all.mask) / 50 + 1)
            << "mesh " << m << " trial " << trial;
      }
    }
  }
  // A camera inside the sphere sees only back faces: culling is not applied, so the result is
  // the same as without the option.
  const Sim3d inside = Translation(0, 0, 0.02);
  const RenderBuffers all = RenderMesh(meshes[0], inside, cam, kRenderDepthMask);
  const RenderBuffers front = RenderMesh(meshes[0], inside, cam, kRenderDepthMask, closed);
  EXPECT_GT(CountNonZero(all.mask), 1000);
  EXPECT_EQ(CountNonZero(all.mask != front.mask), 0);
  EXPECT_EQ(CountNonZero(all.depth != front.depth), 0);
}

TEST(Render, OnlyRequestedBuffersAreFilled) {
  const PinholeCamera cam = Camera(64, 48, 60);
  const Mesh sphere = MakeUvSphere(0.2, 16, 12);
  const RenderBuffers b = RenderMesh(sphere, Translation(0, 0, 1), cam, kRenderMask);
  EXPECT_FALSE(b.mask.empty());
  EXPECT_TRUE(b.depth.empty() && b.normals.empty() && b.object_coords.empty() &&
              b.face_id.empty() && b.color.empty());
  const RenderBuffers all = RenderMesh(sphere, Translation(0, 0, 1), cam, kRenderAll);
  EXPECT_EQ(all.depth.type(), CV_32F);
  EXPECT_EQ(all.mask.type(), CV_8U);
  EXPECT_EQ(all.normals.type(), CV_32FC3);
  EXPECT_EQ(all.object_coords.type(), CV_32FC3);
  EXPECT_EQ(all.face_id.type(), CV_32S);
  EXPECT_EQ(all.color.type(), CV_8UC3);
  EXPECT_EQ(all.depth.size(), cv::Size(64, 48));
}

TEST(Render, IsDeterministicAcrossCallsAndThreads) {
  Rng rng(testing::TestSeed());
  const PinholeCamera cam = Camera();
  const Mesh blob = MakeBlob(rng, 0.15, 60, 40);
  Sim3d pose = Translation(0, 0, 0.9);
  pose.rotation = testing::RandomRotation(rng);
  const RenderBuffers a = RenderMesh(blob, pose, cam, kRenderAll);
  RenderBuffers b;
  std::thread worker([&] { b = RenderMesh(blob, pose, cam, kRenderAll); });
  worker.join();
  const RenderBuffers c = RenderMesh(blob, pose, cam, kRenderAll);
  for (const RenderBuffers* other : std::initializer_list<const RenderBuffers*>{&b, &c}) {
    EXPECT_EQ(std::memcmp(a.depth.data, other->depth.data, a.depth.total() * 4), 0);
    EXPECT_EQ(cv::norm(a.face_id, other->face_id, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(a.color, other->color, cv::NORM_INF), 0);
  }
}

TEST(Render, RejectsInvalidOptionsAndMeshes) {
  RenderOptions options;
  EXPECT_EQ(options.Validate(), "");
  options.z_near_m = 0;
  EXPECT_NE(options.Validate(), "");
  options = {};
  options.ambient = 1.5;
  EXPECT_NE(options.Validate(), "");
  options = {};
  options.light_dir_in_cam = Vec3::Zero();
  EXPECT_NE(options.Validate(), "");

  const PinholeCamera cam = Camera(64, 48, 60);
  Mesh rect = MakeRectangle(-0.1, -0.1, 0.1, 0.1);
  RenderOptions bad;
  bad.z_near_m = -1;
  EXPECT_THROW(RenderMesh(rect, Translation(0, 0, 1), cam, kRenderMask, bad), OptionsError);
  PinholeCamera bad_cam = cam;
  bad_cam.fx = 0;
  EXPECT_THROW(RenderMesh(rect, Translation(0, 0, 1), bad_cam, kRenderMask), OptionsError);
  EXPECT_THROW(Render({RenderItem{}}, cam, kRenderMask), OptionsError);
  rect.faces.emplace_back(0, 1, 7);
  EXPECT_THROW(RenderMesh(rect, Translation(0, 0, 1), cam, kRenderMask), InputError);
  // A diverged (non-finite) pose renders nothing instead of failing.
  Sim3d nan_pose = Translation(0, 0, std::nan(""));
  rect.faces.pop_back();
  EXPECT_EQ(cv::countNonZero(RenderMesh(rect, nan_pose, cam, kRenderMask).mask), 0);
}

}  // namespace
}  // namespace grcpose
