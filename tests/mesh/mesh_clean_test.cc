#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <utility>

#include "grcpose/core/error.h"
#include "grcpose/mesh/mesh.h"
#include "mesh/mesh_test_meshes.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using ::testing::HasSubstr;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

using testing::UnitCube;

// Every face's normal points away from the centroid and every point lies inside all planes.
void ExpectClosedOutwardHull(const Mesh& hull, const std::vector<Eigen::Vector3f>& points) {
  Vec3 centroid = Vec3::Zero();
  for (const auto& v : hull.vertices) centroid += v.cast<double>();
  centroid /= hull.vertices.size();
  std::set<std::pair<int, int>> directed_edges;
  for (const auto& f : hull.faces) {
    const Vec3 a = hull.vertices[f[0]].cast<double>(), b = hull.vertices[f[1]].cast<double>(),
               c = hull.vertices[f[2]].cast<double>();
    const Vec3 n = (b - a).cross(c - a);
    ASSERT_GT(n.norm(), 0.0);
    EXPECT_GT(n.dot((a + b + c) / 3.0 - centroid), 0.0);
    for (const auto& p : points) {
      EXPECT_LE(n.normalized().dot(p.cast<double>() - a), 1e-6);
    }
    for (int k = 0; k < 3; ++k) {
      // Each directed edge appears once: consistently oriented, closed 2-manifold.
      EXPECT_TRUE(directed_edges.insert({f[k], f[(k + 1) % 3]}).second);
    }
  }
  for (const auto& [from, to] : directed_edges) EXPECT_TRUE(directed_edges.count({to, from}));
  // Euler characteristic of a sphere: V - E + F = 2.
  const int v = static_cast<int>(hull.vertices.size());
  const int f = static_cast<int>(hull.faces.size());
  EXPECT_EQ(v - static_cast<int>(directed_edges.size()) / 2 + f, 2);
}

TEST(CleanMesh, CleanMeshIsUnchanged) {
  Mesh mesh = UnitCube();
  const Mesh before = mesh;
  const MeshCleaningReport report = CleanMesh(mesh);
  EXPECT_FALSE(report.Changed());
  EXPECT_EQ(mesh.vertices, before.vertices);
  EXPECT_EQ(mesh.faces, before.faces);
  EXPECT_THAT(report.Summary(), HasSubstr("0 non-finite"));
}

TEST(CleanMesh, CountsEachKindOfDefectAndAttributesFollowVertices) {
  Mesh mesh = UnitCube();  // vertices 0..7, 12 faces
  // 8: NaN vertex, 9: infinite vertex, 10: unreferenced, 11..13: collinear triple.
  mesh.vertices.push_back({kNaN, 0, 0});
  mesh.vertices.push_back({0, kInf, 0});
  mesh.vertices.push_back({3, 3, 3});
  mesh.vertices.push_back({0, 0, 2});
  mesh.vertices.push_back({1, 0, 2});
  mesh.vertices.push_back({2, 0, 2});
  // Colour = vertex id / 100, so that we can see which vertex an entry came from.
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    mesh.vertex_colors.emplace_back(i / 100.0f, 0, 0);
  }
  mesh.faces.push_back({0, 1, 8});    // touches NaN vertex -> out of range
  mesh.faces.push_back({9, 1, 2});    // touches infinite vertex -> out of range
  mesh.faces.push_back({0, 1, 14});   // index == vertex count -> out of range
  mesh.faces.push_back({-1, 1, 2});   // negative -> out of range
  mesh.faces.push_back({0, 0, 1});    // repeated index -> degenerate
  mesh.faces.push_back({11, 12, 13});  // collinear, zero area -> degenerate
  mesh.faces.push_back({0, 7, 0});    // repeated index -> degenerate

  const MeshCleaningReport report = CleanMesh(mesh, "defects.ply");
  EXPECT_EQ(report.dropped_nonfinite_vertices, 2);
  EXPECT_EQ(report.dropped_out_of_range_faces, 4);
  EXPECT_EQ(report.dropped_degenerate_faces, 3);
  EXPECT_EQ(report.dropped_unreferenced_vertices, 4);  // 10, 11, 12, 13
  EXPECT_FALSE(report.built_convex_hull);
  EXPECT_TRUE(report.Changed());
  ASSERT_EQ(mesh.vertices.size(), 8u);
  EXPECT_EQ(mesh.faces, UnitCube().faces);
  ASSERT_EQ(mesh.vertex_colors.size(), 8u);
  for (int i = 0; i < 8; ++i) EXPECT_FLOAT_EQ(mesh.vertex_colors[i].x(), i / 100.0f);
}

TEST(CleanMesh, RemapsFacesAfterDroppingVertices) {
  Mesh mesh = UnitCube();
  // Prepend a NaN vertex: every index shifts by one, then cleaning shifts it back.
  mesh.vertices.insert(mesh.vertices.begin(), Eigen::Vector3f(kNaN, kNaN, kNaN));
  mesh.vertex_uvs.assign(mesh.vertices.size(), Eigen::Vector2f::Zero());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) mesh.vertex_uvs[i].x() = float(i);
  for (auto& f : mesh.faces) f += Eigen::Vector3i::Ones();
  mesh.vertex_normals.resize(3);  // wrong length: cannot follow, dropped
  const MeshCleaningReport report = CleanMesh(mesh);
  EXPECT_EQ(report.dropped_nonfinite_vertices, 1);
  EXPECT_EQ(mesh.vertices, UnitCube().vertices);
  EXPECT_EQ(mesh.faces, UnitCube().faces);
  EXPECT_TRUE(mesh.vertex_normals.empty());
  EXPECT_EQ(mesh.vertex_uvs[0].x(), 1.0f);
}

TEST(CleanMesh, PointCloudBecomesItsConvexHull) {
  Rng rng(testing::TestSeed());
  Mesh mesh = UnitCube();
  mesh.faces.clear();
  const int interior = 50;
  for (int i = 0; i < interior; ++i) {
    mesh.vertices.emplace_back(rng.Uniform(-0.4, 0.4), rng.Uniform(-0.4, 0.4),
                               rng.Uniform(-0.4, 0.4));
  }
  mesh.vertices.push_back({kNaN, 0, 0});
  for (size_t i = 0; i < mesh.vertices.size(); ++i) mesh.vertex_colors.emplace_back(i, 0, 0);
  const std::vector<Eigen::Vector3f> finite(mesh.vertices.begin(), mesh.vertices.end() - 1);

  const MeshCleaningReport report = CleanMesh(mesh, "cloud.ply");
  EXPECT_TRUE(report.built_convex_hull);
  EXPECT_EQ(report.dropped_nonfinite_vertices, 1);
  EXPECT_EQ(report.dropped_unreferenced_vertices, interior);
  ASSERT_EQ(mesh.vertices.size(), 8u);
  EXPECT_EQ(mesh.faces.size(), 12u);
  for (size_t i = 0; i < 8; ++i) {
    // The colours still identify the corners they came with (corner k had colour k).
    const int original = static_cast<int>(mesh.vertex_colors[i].x());
    EXPECT_EQ(mesh.vertices[i], UnitCube().vertices[original]);
  }
  ExpectClosedOutwardHull(mesh, finite);
}

TEST(CleanMesh, PlyPointCloudFileBecomesHull) {
  const auto dir = testing::TempDir();
  Rng rng(testing::TestSeed());
  {
    std::ofstream out(dir / "cloud.ply");
    out << "ply\nformat ascii 1.0\nelement vertex 200\nproperty float x\nproperty float y\n"
           "property float z\nend_header\n";
    for (int i = 0; i < 200; ++i) {
      const Vec3 p = testing::RandomUnitVector(rng) * rng.Uniform(0.5, 1.0);
      out << p.x() << " " << p.y() << " " << p.z() << "\n";
    }
  }
  Mesh mesh = LoadMesh(dir / "cloud.ply");
  const std::vector<Eigen::Vector3f> points = mesh.vertices;
  const MeshCleaningReport report = CleanMesh(mesh, dir / "cloud.ply");
  EXPECT_TRUE(report.built_convex_hull);
  EXPECT_GT(mesh.faces.size(), 10u);
  EXPECT_EQ(mesh.vertices.size() + report.dropped_unreferenced_vertices, 200u);
  ExpectClosedOutwardHull(mesh, points);
}

TEST(CleanMesh, CoplanarOrTooFewPointsAreInputErrors) {
  Mesh flat;
  for (int i = 0; i < 20; ++i) flat.vertices.emplace_back(i % 5, i / 5, 1.0f);
  try {
    CleanMesh(flat, "flat_cloud.ply");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("flat_cloud.ply"));
    EXPECT_THAT(e.what(), HasSubstr("non-coplanar"));
  }
  Mesh three;
  three.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {kNaN, 0, 1}};
  EXPECT_THROW(CleanMesh(three, "three.ply"), InputError);
  Mesh empty;
  EXPECT_THROW(CleanMesh(empty, "empty.ply"), InputError);
  // Only degenerate faces and collinear points: no hull either.
  Mesh line;
  line.vertices = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {3, 3, 3}};
  line.faces = {{0, 1, 2}, {1, 2, 3}};
  EXPECT_THROW(CleanMesh(line, "line.ply"), InputError);
}

TEST(ConvexHullMesh, RandomPointsGiveClosedOutwardHull) {
  Rng rng(testing::TestSeed());
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 500; ++i) {
    points.push_back((testing::RandomUnitVector(rng) * std::cbrt(rng.Uniform())).cast<float>());
  }
  const Mesh hull = ConvexHullMesh(points);
  ASSERT_GT(hull.faces.size(), 20u);
  ExpectClosedOutwardHull(hull, points);
  // Hull vertices are input points.
  for (const auto& v : hull.vertices) {
    EXPECT_NE(std::find(points.begin(), points.end(), v), points.end());
  }
}

TEST(ConvexHullMesh, DegenerateInputGivesEmptyMesh) {
  EXPECT_TRUE(ConvexHullMesh({}).faces.empty());
  EXPECT_TRUE(ConvexHullMesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}).faces.empty());
  EXPECT_TRUE(ConvexHullMesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {2, 3, 0}}).faces.empty());
  EXPECT_TRUE(ConvexHullMesh({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}}).faces.empty());
}

}  // namespace
}  // namespace grcpose
