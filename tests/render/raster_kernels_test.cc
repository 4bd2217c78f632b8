// The rasterizer's per-vertex and per-small-triangle kernels: the SSE2 versions against the
// scalar ones (bit for bit), and both against direct definitions.

#include "grcpose/render/raster_kernels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

namespace grcpose::render_detail {
namespace {

// ---- Small-triangle coverage ----

// The definition: centre (i, j) of the box, at offset (256 i, 256 j) from the box's first
// centre, is covered when all three edge functions (top-left rule) are >= 0, in int64.
uint32_t CoverageByDefinition(const SmallTriangle& t) {
  uint32_t covered = 0;
  for (int j = 0; j < t.box_h; ++j) {
    for (int i = 0; i < t.box_w; ++i) {
      const int64_t px = 256 * i, py = 256 * j;
      bool inside = true;
      for (int k = 0; k < 3; ++k) {
        const int64_t ax = t.x[(k + 1) % 3], ay = t.y[(k + 1) % 3];
        const int64_t dx = t.x[(k + 2) % 3] - ax, dy = t.y[(k + 2) % 3] - ay;
        const bool top_left = dy < 0 || (dy == 0 && dx > 0);
        inside = inside && dx * (py - ay) - dy * (px - ax) - (top_left ? 0 : 1) >= 0;
      }
      if (inside) covered |= 1u << (4 * j + i);
    }
  }
  return covered;
}

int64_t SignedArea(const SmallTriangle& t) {
  return int64_t{t.x[1] - t.x[0]} * (t.y[2] - t.y[0]) - int64_t{t.y[1] - t.y[0]} * (t.x[2] - t.x[0]);
}

// Random positively oriented triangles spanning less than 4 px, placed like the rasterizer
// places them: offsets from the first centre of their (non-empty, clamped or not) box.
std::vector<SmallTriangle> RandomSmallTriangles(int count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int32_t> coordinate(0, 4 * 256 - 1);
  std::uniform_int_distribution<int32_t> shift(-700, 700);
  std::vector<SmallTriangle> triangles;
  while (static_cast<int>(triangles.size()) < count) {
    SmallTriangle t;
    // Every third triangle on the sub-pixel grid's coarse lattice, so that centres fall exactly
    // on edges and vertices and the top-left rule decides.
    const bool lattice = triangles.size() % 3 == 0;
    for (int k = 0; k < 3; ++k) {
      t.x[k] = lattice ? 128 * (coordinate(rng) / 128) : coordinate(rng);
      t.y[k] = lattice ? 128 * (coordinate(rng) / 128) : coordinate(rng);
    }
    const int32_t ox = lattice ? 0 : shift(rng), oy = lattice ? 0 : shift(rng);
    for (int k = 0; k < 3; ++k) {
      t.x[k] += ox - 128;
      t.y[k] += oy - 128;
    }
    int32_t min_x = t.x[0], max_x = t.x[0], min_y = t.y[0], max_y = t.y[0];
    for (int k = 1; k < 3; ++k) {
      min_x = std::min(min_x, t.x[k]);
      max_x = std::max(max_x, t.x[k]);
      min_y = std::min(min_y, t.y[k]);
      max_y = std::max(max_y, t.y[k]);
    }
    if (max_x - min_x >= kSmallMaxExtent || max_y - min_y >= kSmallMaxExtent) continue;
    const int64_t area = SignedArea(t);
    if (area == 0) continue;
    if (area < 0) {
      std::swap(t.x[1], t.x[2]);
      std::swap(t.y[1], t.y[2]);
    }
    // The box of centres 256 i (relative) within [min, max], as the rasterizer computes it,
    // re-based so that its first centre is the origin; sometimes clipped by an image border.
    const int32_t lo_x = (min_x + 255) >> 8, hi_x = max_x >> 8;
    const int32_t lo_y = (min_y + 255) >> 8, hi_y = max_y >> 8;
    if (lo_x > hi_x || lo_y > hi_y) continue;
    int32_t first_x = lo_x, last_x = hi_x, first_y = lo_y, last_y = hi_y;
    if (triangles.size() % 5 == 1 && last_x > first_x) ++first_x;  // left border
    if (triangles.size() % 7 == 2 && last_y > first_y) --last_y;   // bottom border
    for (int k = 0; k < 3; ++k) {
      t.x[k] -= 256 * first_x;
      t.y[k] -= 256 * first_y;
    }
    t.box_w = last_x - first_x + 1;
    t.box_h = last_y - first_y + 1;
    triangles.push_back(t);
  }
  return triangles;
}

TEST(SmallCoverage, ScalarMatchesTheEdgeFunctionDefinition) {
  int covered_centres = 0;
  for (const SmallTriangle& t : RandomSmallTriangles(20000, 5)) {
    const uint32_t expected = CoverageByDefinition(t);
    ASSERT_EQ(SmallCoverageScalar(t), expected);
    covered_centres += __builtin_popcount(expected);
  }
  EXPECT_GT(covered_centres, 10000);  // the triangles do cover centres
}

TEST(SmallCoverage, Sse2MatchesScalarBitForBit) {
#if defined(__SSE2__)
  for (const SmallTriangle& t : RandomSmallTriangles(50000, 9)) {
    ASSERT_EQ(SmallCoverageSse2(t), SmallCoverageScalar(t))
        << "triangle (" << t.x[0] << "," << t.y[0] << ") (" << t.x[1] << "," << t.y[1] << ") ("
        << t.x[2] << "," << t.y[2] << ") box " << t.box_w << "x" << t.box_h;
  }
#else
  GTEST_SKIP() << "no SSE2 on this target";
#endif
}

TEST(SmallCoverage, TwoTrianglesSplittingASquareCoverEachCentreOnce) {
  // The square [-128, 640]^2 around the 3x3 centres (0, 256, 512), split along either diagonal;
  // the diagonal runs through three centres, which the top-left rule gives to one side only.
  for (int diagonal = 0; diagonal < 2; ++diagonal) {
    const int32_t lo = -128, hi = 640;
    SmallTriangle a, b;
    if (diagonal == 0) {
      a = {{lo, hi, hi}, {lo, hi, lo}, 4, 4};
      b = {{lo, lo, hi}, {lo, hi, hi}, 4, 4};
    } else {
      a = {{lo, lo, hi}, {lo, hi, lo}, 4, 4};
      b = {{hi, lo, hi}, {lo, hi, hi}, 4, 4};
    }
    for (SmallTriangle* t : {&a, &b}) {
      if (SignedArea(*t) < 0) {
        std::swap(t->x[1], t->x[2]);
        std::swap(t->y[1], t->y[2]);
      }
    }
    const uint32_t ca = SmallCoverage(a), cb = SmallCoverage(b);
    EXPECT_EQ(ca & cb, 0u) << "diagonal " << diagonal;
    // Centres 0, 256, 512 lie inside [-128, 640) (the right and bottom sides are open): 3 x 3.
    EXPECT_EQ(ca | cb, BoxMask(3, 3)) << "diagonal " << diagonal;
  }
}

TEST(SmallCoverage, BoxMaskSelectsTheBoxCentres) {
  EXPECT_EQ(BoxMask(1, 1), 0x1u);
  EXPECT_EQ(BoxMask(4, 1), 0xFu);
  EXPECT_EQ(BoxMask(2, 3), 0x333u);
  EXPECT_EQ(BoxMask(4, 4), 0xFFFFu);
  EXPECT_EQ(BoxMask(3, 2), 0x77u);
}

// ---- Vertex transform and projection ----

VertexProjection TestProjection() {
  VertexProjection p;
  const double m[9] = {0.93, -0.21, 0.3, 0.25, 0.96, -0.12, -0.27, 0.18, 0.95};
  for (int k = 0; k < 9; ++k) p.m[k] = 1.7 * m[k];
  p.t[0] = 0.05;
  p.t[1] = -0.02;
  p.t[2] = 0.8;
  p.fx = 612.5;
  p.fy = 608.25;
  p.cx = 319.5;
  p.cy = 241.0;
  p.z_near = 1e-3;
  return p;
}

std::vector<Eigen::Vector3f> TestVertices() {
  std::mt19937 rng(3);
  // The first 100 near the origin (all projecting well inside the guard band, in front of the
  // camera), the rest spread wider (some behind it).
  std::normal_distribution<float> near(0.0f, 0.05f), wide(0.0f, 0.3f);
  std::vector<Eigen::Vector3f> vertices;
  for (int i = 0; i < 100; ++i) vertices.emplace_back(near(rng), near(rng), near(rng));
  for (int i = 0; i < 3901; ++i) vertices.emplace_back(wide(rng), wide(rng), wide(rng));
  // Behind the camera, at its centre, on the near plane, far outside the image, non-finite.
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  vertices.insert(vertices.end(), {Eigen::Vector3f(0, 0, -2), Eigen::Vector3f(0, 0, -0.8f / 1.7f),
                                   Eigen::Vector3f(1e4f, 0, 0), Eigen::Vector3f(0, 2e3f, 1),
                                   Eigen::Vector3f(nan, 0, 0), Eigen::Vector3f(0, inf, 0),
                                   Eigen::Vector3f(0, 0, -inf), Eigen::Vector3f(0, 0, inf),
                                   Eigen::Vector3f(0.1f, 0.2f, -0.47f)});
  return vertices;
}

TEST(TransformAndProject, ScalarMatchesTheDefinition) {
  const VertexProjection p = TestProjection();
  const std::vector<Eigen::Vector3f> vertices = TestVertices();
  std::vector<double> points(3 * vertices.size());
  std::vector<ScreenVertex> screen(vertices.size());
  const ProjectionSummary summary =
      TransformAndProjectScalar(p, vertices.data(), vertices.size(), points.data(), screen.data());
  double expected_min_z = std::numeric_limits<double>::infinity();
  int usable = 0;
  for (size_t i = 0; i < vertices.size(); ++i) {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) x[r] += p.m[3 * r + c] * static_cast<double>(vertices[i][c]);
      x[r] += p.t[r];
    }
    for (int r = 0; r < 3; ++r) {
      if (std::isfinite(x[r])) {
        EXPECT_NEAR(points[3 * i + r], x[r], 1e-12 * (1 + std::abs(x[r])));
      }
    }
    if (!std::isnan(x.z())) expected_min_z = std::min(expected_min_z, x.z());
    const double u = p.fx * x.x() / x.z() + p.cx, v = p.fy * x.y() / x.z() + p.cy;
    const bool expect_usable = x.allFinite() && x.z() >= p.z_near && std::abs(u) <= kGuardPx &&
                               std::abs(v) <= kGuardPx;
    if (!expect_usable) {
      EXPECT_EQ(screen[i].x, kNeedsClipping) << "vertex " << i;
      continue;
    }
    ++usable;
    // Within a rounding of floor(256 u + 0.5).
    EXPECT_LE(std::abs(screen[i].x - std::floor(256 * u + 0.5)), 1) << "vertex " << i;
    EXPECT_LE(std::abs(screen[i].y - std::floor(256 * v + 0.5)), 1) << "vertex " << i;
  }
  EXPECT_GT(usable, 3500);  // most vertices lie in front of the camera
  EXPECT_EQ(summary.min_z, expected_min_z);
  EXPECT_TRUE(summary.any_needs_clipping);
  // The first 100 random vertices (all in front, within the guard band) need no clipping.
  const ProjectionSummary first = TransformAndProjectScalar(p, vertices.data(), 100, points.data(),
                                                            screen.data());
  for (int i = 0; i < 100; ++i) ASSERT_NE(screen[i].x, kNeedsClipping) << i;
  EXPECT_FALSE(first.any_needs_clipping);
}

TEST(TransformAndProject, Sse2MatchesScalarBitForBit) {
#if defined(__SSE2__)
  const VertexProjection p = TestProjection();
  const std::vector<Eigen::Vector3f> vertices = TestVertices();
  // All vertices (some need clipping); all but the last (an odd count); the first 100 (none
  // needs clipping); one; none.
  for (size_t n : {vertices.size(), vertices.size() - 1, size_t{100}, size_t{1}, size_t{0}}) {
    std::vector<double> points_a(3 * n + 3, -7.0), points_b(3 * n + 3, -7.0);
    std::vector<ScreenVertex> screen_a(n + 1, {1, 2}), screen_b(n + 1, {1, 2});
    const ProjectionSummary a =
        TransformAndProjectScalar(p, vertices.data(), n, points_a.data(), screen_a.data());
    const ProjectionSummary b =
        TransformAndProjectSse2(p, vertices.data(), n, points_b.data(), screen_b.data());
    EXPECT_EQ(a.min_z, b.min_z) << "n = " << n;
    EXPECT_EQ(a.any_needs_clipping, b.any_needs_clipping) << "n = " << n;
    for (size_t i = 0; i < 3 * n + 3; ++i) {
      // NaN coordinates compare unequal to themselves; compare their bits.
      ASSERT_EQ(std::memcmp(&points_a[i], &points_b[i], sizeof(double)), 0) << "n " << n << " i " << i;
    }
    for (size_t i = 0; i <= n; ++i) {
      ASSERT_EQ(screen_a[i].x, screen_b[i].x) << "n " << n << " vertex " << i;
      ASSERT_EQ(screen_a[i].y, screen_b[i].y) << "n " << n << " vertex " << i;
    }
  }
#else
  GTEST_SKIP() << "no SSE2 on this target";
#endif
}

TEST(TransformAndProject, SnapIsTheFloorOfTheScaledCoordinate) {
  for (double u : {0.0, 0.5 / 256, -0.5 / 256, 1.0, -1.0, 3.998046875, -3.998046875, 1e6, -1e6,
                   1.5 * kGuardPx, -1.5 * kGuardPx, 0.001953125, -0.001953125}) {
    EXPECT_EQ(SnapToSubpixel(u), static_cast<int64_t>(std::floor(u * 256.0 + 0.5))) << u;
  }
}

}  // namespace
}  // namespace grcpose::render_detail
