#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include "grcpose/mesh/mesh.h"
#include "mesh/mesh_test_meshes.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

double BruteForceDiameter(const std::vector<Eigen::Vector3f>& points) {
  double best = 0.0;
  for (size_t i = 0; i < points.size(); ++i) {
    for (size_t j = i + 1; j < points.size(); ++j) {
      best = std::max(best, (points[i].cast<double>() - points[j].cast<double>()).squaredNorm());
    }
  }
  return std::sqrt(best);
}

Mesh PointsMesh(std::vector<Eigen::Vector3f> points) {
  Mesh mesh;
  mesh.vertices = std::move(points);
  return mesh;
}

TEST(MeshDiameter, MatchesBruteForceOnRandomShapes) {
  Rng rng(testing::TestSeed());
  for (int trial = 0; trial < 6; ++trial) {
    std::vector<Eigen::Vector3f> points;
    const Vec3 axes(rng.Uniform(0.1, 2.0), rng.Uniform(0.1, 2.0), rng.Uniform(0.1, 2.0));
    for (int i = 0; i < 1500; ++i) {
      Vec3 p = testing::RandomUnitVector(rng);
      // Alternate: exactly on an ellipsoid (every point a hull vertex), or a noisy blob.
      if (trial % 2 == 1) p *= rng.Uniform(0.7, 1.0);
      points.push_back(p.cwiseProduct(axes).cast<float>());
    }
    EXPECT_NEAR(MeshDiameter(PointsMesh(points)), BruteForceDiameter(points), 1e-12) << trial;
  }
}

TEST(MeshDiameter, PlanarAndTinySets) {
  EXPECT_EQ(MeshDiameter(PointsMesh({})), 0.0);
  EXPECT_EQ(MeshDiameter(PointsMesh({{1, 2, 3}})), 0.0);
  EXPECT_NEAR(MeshDiameter(PointsMesh({{0, 0, 0}, {3, 4, 0}})), 5.0, 1e-12);
  // Coplanar: no 3D hull; still exact.
  Rng rng(testing::TestSeed());
  std::vector<Eigen::Vector3f> flat;
  for (int i = 0; i < 300; ++i) flat.emplace_back(rng.Uniform(), rng.Uniform(), 0.0f);
  EXPECT_NEAR(MeshDiameter(PointsMesh(flat)), BruteForceDiameter(flat), 1e-12);
  // Collinear and coincident points.
  std::vector<Eigen::Vector3f> line, same(100, Eigen::Vector3f(0.3f, -2.0f, 7.0f));
  for (int i = 0; i < 300; ++i) line.push_back(Eigen::Vector3f(1, 2, 3) * float(rng.Uniform()));
  EXPECT_NEAR(MeshDiameter(PointsMesh(line)), BruteForceDiameter(line), 1e-12);
  EXPECT_EQ(MeshDiameter(PointsMesh(same)), 0.0);
  // Non-finite vertices are ignored.
  flat.emplace_back(std::nanf(""), 0.0f, 0.0f);
  EXPECT_NEAR(MeshDiameter(PointsMesh(flat)), BruteForceDiameter({flat.begin(), flat.end() - 1}),
              1e-12);
}

TEST(MeshDiameter, HundredThousandVertexBlobWithKnownDiameter) {
  // 100k points: half exactly on the sphere of radius 0.99 (all hull vertices, the hard case
  // for pruning), half inside near it; plus two antipodal points at radius 1. The diameter is
  // that pair's distance and no other pair comes within 0.01 of it.
  Rng rng(testing::TestSeed());
  std::vector<Eigen::Vector3f> points;
  points.reserve(100002);
  for (int i = 0; i < 100000; ++i) {
    const double radius = (i % 2 == 0) ? 0.99 : 0.99 * std::pow(rng.Uniform(), 0.05);
    points.push_back((testing::RandomUnitVector(rng) * radius).cast<float>());
  }
  const Vec3 axis = testing::RandomUnitVector(rng);
  points.insert(points.begin() + 31337, axis.cast<float>());
  points.push_back((-axis).cast<float>());
  const Mesh mesh = PointsMesh(points);
  const auto start = std::chrono::steady_clock::now();
  const double diameter = MeshDiameter(mesh);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double expected =
      (points[31337].cast<double>() - points.back().cast<double>()).norm();  // 2 up to float
  EXPECT_NEAR(diameter, expected, 1e-12);
  std::printf("MeshDiameter on %zu vertices: %.3f s\n", points.size(), seconds);
}

TEST(MeshBoundingBox, IgnoresNonFiniteVertices) {
  const Mesh mesh = PointsMesh({{1, 2, 3}, {-1, 5, 0}, {std::nanf(""), 100, 100}});
  const Eigen::AlignedBox3d box = MeshBoundingBox(mesh);
  EXPECT_EQ(box.min(), Vec3(-1, 2, 0));
  EXPECT_EQ(box.max(), Vec3(1, 5, 3));
  EXPECT_TRUE(MeshBoundingBox(Mesh{}).isEmpty());
}

TEST(ComputeVertexNormals, CubeCornersPointDiagonallyOutward) {
  Mesh mesh = testing::UnitCube();
  ComputeVertexNormals(mesh);
  ASSERT_EQ(mesh.vertex_normals.size(), 8u);
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3f expected = mesh.vertices[i].normalized();
    // Area weighting over the 3 faces meeting at a corner: each corner is in 1 or 2 triangles
    // per face, so the sum is not exactly diagonal; it must be outward and close to it.
    EXPECT_NEAR(mesh.vertex_normals[i].norm(), 1.0f, 1e-6f);
    EXPECT_GT(mesh.vertex_normals[i].dot(expected), 0.9f) << i;
  }
}


TEST(IsClosedOutwardSurface, AcceptsClosedOutwardMeshesOnly) {
  const Mesh cube = testing::UnitCube();
  EXPECT_TRUE(IsClosedOutwardSurface(cube));

  // Texture seams: every face with its own three vertex copies is still closed by position.
  Mesh seams;
  for (const Eigen::Vector3i& f : cube.faces) {
    const int base = static_cast<int>(seams.vertices.size());
    for (int k = 0; k < 3; ++k) seams.vertices.push_back(cube.vertices[f[k]]);
    seams.faces.emplace_back(base, base + 1, base + 2);
  }
  EXPECT_TRUE(IsClosedOutwardSurface(seams));

  Mesh inward = cube;  // closed and consistent, but facing inwards (negative volume)
  for (Eigen::Vector3i& f : inward.faces) std::swap(f[1], f[2]);
  EXPECT_FALSE(IsClosedOutwardSurface(inward));

  Mesh open = cube;  // one face missing: three edges with a single face
  open.faces.pop_back();
  EXPECT_FALSE(IsClosedOutwardSurface(open));

  Mesh flipped_one = cube;  // one face against its neighbours
  std::swap(flipped_one.faces[3][1], flipped_one.faces[3][2]);
  EXPECT_FALSE(IsClosedOutwardSurface(flipped_one));

  Mesh doubled = cube;  // a face repeated: its edges are shared by three faces
  doubled.faces.push_back(doubled.faces[0]);
  EXPECT_FALSE(IsClosedOutwardSurface(doubled));

  Mesh two_cubes = cube;  // two disjoint closed parts are still a closed surface
  for (const Eigen::Vector3f& v : cube.vertices) {
    two_cubes.vertices.push_back(v + Eigen::Vector3f(3, 0, 0));
  }
  for (const Eigen::Vector3i& f : cube.faces) two_cubes.faces.push_back(f.array() + 8);
  EXPECT_TRUE(IsClosedOutwardSurface(two_cubes));

  Mesh nan_vertex = cube;
  nan_vertex.vertices[0].x() = std::nanf("");
  EXPECT_FALSE(IsClosedOutwardSurface(nan_vertex));
  EXPECT_FALSE(IsClosedOutwardSurface(Mesh{}));
}

TEST(ComputeVertexNormals, FlatPatchGetsFaceNormalWeightedByArea) {
  Mesh mesh;
  // A large triangle facing +z and a tiny one facing +x share vertex 0.
  mesh.vertices = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}, {0, 0.01f, 0}, {0, 0, 0.01f}};
  mesh.faces = {{0, 1, 2}, {0, 3, 4}};
  ComputeVertexNormals(mesh);
  EXPECT_GT(mesh.vertex_normals[0].z(), 0.999f);
  EXPECT_NEAR(mesh.vertex_normals[3].x(), 1.0f, 1e-6f);
  EXPECT_NEAR(mesh.vertex_normals[1].z(), 1.0f, 1e-6f);
}

TEST(TransformMesh, MovesVerticesAndRotatesNormals) {
  Rng rng(testing::TestSeed());
  const Sim3d b_from_a = testing::RandomSim3(rng);
  Mesh mesh;
  mesh.vertices = {{1, 2, 3}, {-1, 0, 0.5f}};
  mesh.vertex_normals = {{0, 0, 1}, {1, 0, 0}};
  const Mesh before = mesh;
  TransformMesh(mesh, b_from_a);
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT((mesh.vertices[i].cast<double>() - b_from_a * before.vertices[i].cast<double>())
                  .norm(),
              1e-5);
    EXPECT_LT((mesh.vertex_normals[i].cast<double>() -
               b_from_a.rotation * before.vertex_normals[i].cast<double>())
                  .norm(),
              1e-6);
  }
}

}  // namespace
}  // namespace grcpose
