#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <set>

#include "grcpose/mesh/mesh.h"
#include "mesh/mesh_test_meshes.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using testing::UnitCube;

// Axis of the cube face holding p (|p_k| = 0.5), or -1 if p is not on the surface.
int CubeFaceAxis(const Vec3& p) {
  if (p.cwiseAbs().maxCoeff() > 0.5 + 1e-6) return -1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(std::abs(p[k]) - 0.5) < 1e-6) return k;
  }
  return -1;
}

TEST(SampleSurface, CubeSamplesLieOnFacesWithOutwardFaceNormals) {
  Rng rng(testing::TestSeed());
  const SurfaceSamples samples = SampleSurface(UnitCube(), 1000, rng);
  ASSERT_EQ(samples.size(), 1000u);
  ASSERT_EQ(samples.normals.size(), 1000u);
  ASSERT_EQ(samples.colors.size(), 1000u);
  for (size_t i = 0; i < samples.size(); ++i) {
    const Vec3& p = samples.points[i];
    const int axis = CubeFaceAxis(p);
    ASSERT_GE(axis, 0) << p.transpose();
    // No vertex normals: the face normal, which is the face's outward axis.
    Vec3 expected = Vec3::Zero();
    expected[axis] = p[axis] > 0 ? 1.0 : -1.0;
    EXPECT_LT((samples.normals[i] - expected).norm(), 1e-9) << p.transpose();
    EXPECT_EQ(samples.colors[i], Vec3::Constant(0.5));  // no appearance: grey
  }
}

TEST(SampleSurface, InterpolatedVertexNormalsAreUnitAndOutward) {
  Mesh cube = UnitCube();
  ComputeVertexNormals(cube);
  Rng rng(testing::TestSeed());
  const SurfaceSamples samples = SampleSurface(cube, 500, rng);
  for (size_t i = 0; i < samples.size(); ++i) {
    EXPECT_NEAR(samples.normals[i].norm(), 1.0, 1e-9);
    EXPECT_GT(samples.normals[i].dot(samples.points[i]), 0.0);
  }
}

// Two disjoint unit-height rectangles in the plane z = 0: [0,2]x[0,1] (area 2) and
// [5,6]x[0,1] (area 1).
Mesh TwoRectangles() {
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {0, 1, 0},
                   {5, 0, 0}, {6, 0, 0}, {6, 1, 0}, {5, 1, 0}};
  mesh.faces = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}};
  return mesh;
}

TEST(SampleSurface, RandomStageIsUniformByArea) {
  Rng rng(testing::TestSeed());
  const int n = 6000;
  // oversample = 1: FPS keeps every draw, so this measures the area-weighted stage alone.
  const SurfaceSamples samples = SampleSurface(TwoRectangles(), n, rng, 1);
  int big = 0, left_half_of_big = 0;
  for (const Vec3& p : samples.points) {
    ASSERT_NEAR(p.z(), 0.0, 1e-12);
    ASSERT_GE(p.y(), 0.0);
    ASSERT_LE(p.y(), 1.0);
    ASSERT_TRUE((p.x() >= 0 && p.x() <= 2) || (p.x() >= 5 && p.x() <= 6)) << p.transpose();
    if (p.x() <= 2) {
      ++big;
      if (p.x() < 1) ++left_half_of_big;
    }
  }
  // Binomial standard deviation sqrt(n p (1-p)) ~ 37 draws; allow 4 sigma.
  EXPECT_NEAR(big, 2.0 * n / 3.0, 150);
  // Uniform within the rectangle as well (not per triangle vertex-biased).
  EXPECT_NEAR(left_half_of_big, big / 2.0, 130);
}

TEST(SampleSurface, FarthestPointStageKeepsAreaProportions) {
  Rng rng(testing::TestSeed());
  const SurfaceSamples samples = SampleSurface(TwoRectangles(), 300, rng);
  int big = 0;
  for (const Vec3& p : samples.points) big += p.x() <= 2 ? 1 : 0;
  EXPECT_NEAR(big, 200, 20);
}

TEST(SampleSurface, DeterministicGivenTheGenerator) {
  Mesh cube = UnitCube();
  Rng a(7, 0, "surface"), b(7, 0, "surface"), c(8, 0, "surface");
  const SurfaceSamples sa = SampleSurface(cube, 100, a);
  const SurfaceSamples sb = SampleSurface(cube, 100, b);
  const SurfaceSamples sc = SampleSurface(cube, 100, c);
  EXPECT_EQ(sa.points, sb.points);
  EXPECT_EQ(sa.normals, sb.normals);
  EXPECT_NE(sa.points, sc.points);
}

TEST(SampleSurface, VertexColoursInterpolateBarycentrically) {
  // Colour = position on the triangle with corners e_x, e_y, e_z: colour equals barycentrics.
  Mesh mesh;
  mesh.vertices = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  mesh.faces = {{0, 1, 2}};
  mesh.vertex_colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  Rng rng(testing::TestSeed());
  const SurfaceSamples samples = SampleSurface(mesh, 200, rng);
  ASSERT_EQ(samples.size(), 200u);
  for (size_t i = 0; i < samples.size(); ++i) {
    EXPECT_LT((samples.colors[i] - samples.points[i]).norm(), 1e-6);
    EXPECT_NEAR(samples.points[i].sum(), 1.0, 1e-6);
    EXPECT_LT((samples.normals[i] - Vec3::Ones().normalized()).norm(), 1e-9);
  }
}

TEST(SampleSurface, TextureLookupIsBilinearWithVUp) {
  // 2x1 texture: left texel black, right texel white. Along u the colour ramps linearly
  // between the texel centres u = 0.25 and u = 0.75.
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  mesh.faces = {{0, 1, 2}, {0, 2, 3}};
  mesh.vertex_uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  mesh.vertex_colors.assign(4, Eigen::Vector3f(1, 0, 0));  // the texture takes precedence
  mesh.texture = cv::Mat(1, 2, CV_8UC3, cv::Scalar(0, 0, 0));
  mesh.texture.at<cv::Vec3b>(0, 1) = cv::Vec3b(255, 255, 255);
  Rng rng(testing::TestSeed());
  const SurfaceSamples samples = SampleSurface(mesh, 300, rng);
  for (size_t i = 0; i < samples.size(); ++i) {
    const double u = samples.points[i].x();
    const double expected = std::clamp((u - 0.25) / 0.5, 0.0, 1.0);
    EXPECT_NEAR(samples.colors[i].x(), expected, 1e-5) << u;
    EXPECT_NEAR(samples.colors[i].y(), expected, 1e-5) << u;
  }
  // v up: a 1x2 texture with the top row red maps red to v = 1.
  mesh.texture = cv::Mat(2, 1, CV_8UC3, cv::Scalar(255, 0, 0));
  mesh.texture.at<cv::Vec3b>(0, 0) = cv::Vec3b(0, 0, 255);
  Rng rng2(testing::TestSeed());
  const SurfaceSamples vertical = SampleSurface(mesh, 300, rng2);
  for (size_t i = 0; i < vertical.size(); ++i) {
    const double v = vertical.points[i].y();
    EXPECT_NEAR(vertical.colors[i].x(), std::clamp((v - 0.25) / 0.5, 0.0, 1.0), 1e-5) << v;
  }
}

TEST(SampleSurface, EmptyForNoAreaOrNoPoints) {
  Rng rng(testing::TestSeed());
  EXPECT_EQ(SampleSurface(UnitCube(), 0, rng).size(), 0u);
  Mesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.faces = {{0, 1, 2}};
  EXPECT_EQ(SampleSurface(flat, 10, rng).size(), 0u);
}

double MinPairwiseDistance(const std::vector<Vec3>& points, const std::vector<int>& ids) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < ids.size(); ++i) {
    for (size_t j = i + 1; j < ids.size(); ++j) {
      best = std::min(best, (points[ids[i]] - points[ids[j]]).norm());
    }
  }
  return best;
}

double CoveringRadius(const std::vector<Vec3>& points, const std::vector<int>& ids) {
  double worst = 0.0;
  for (const Vec3& p : points) {
    double nearest = std::numeric_limits<double>::infinity();
    for (int id : ids) nearest = std::min(nearest, (p - points[id]).norm());
    worst = std::max(worst, nearest);
  }
  return worst;
}

TEST(FarthestPointSubsample, SpreadsPointsAndStartsFarthestFromCentroid) {
  Rng rng(testing::TestSeed());
  std::vector<Vec3> points;
  for (int i = 0; i < 2000; ++i) points.emplace_back(rng.Uniform(), rng.Uniform(), 0.0);
  points[1234] = Vec3(3, 3, 0);  // an outlier: the farthest from the centroid
  const std::vector<int> ids = FarthestPointSubsample(points, 50);
  ASSERT_EQ(ids.size(), 50u);
  EXPECT_EQ(ids[0], 1234);
  EXPECT_EQ(std::set<int>(ids.begin(), ids.end()).size(), 50u);
  // Greedy FPS property: every selected pair is at least the final covering radius apart.
  const double spacing = MinPairwiseDistance(points, ids);
  EXPECT_GE(spacing, CoveringRadius(points, ids) - 1e-12);
  // 49 well-spread points in the unit square are ~0.14 apart; a random subset is far closer.
  EXPECT_GT(spacing, 0.1);
  std::vector<int> first50(50);
  std::iota(first50.begin(), first50.end(), 0);
  EXPECT_LT(MinPairwiseDistance(points, first50), 0.05);
}

TEST(FarthestPointSubsample, CountBeyondSizeReturnsAll) {
  const std::vector<Vec3> points = {{0, 0, 0}, {1, 0, 0}, {5, 0, 0}};
  const std::vector<int> ids = FarthestPointSubsample(points, 10);
  EXPECT_EQ(ids, (std::vector<int>{2, 0, 1}));
  EXPECT_TRUE(FarthestPointSubsample(points, 0).empty());
  EXPECT_TRUE(FarthestPointSubsample({}, 5).empty());
}

}  // namespace
}  // namespace grcpose
