#pragma once

// Internal to render/: the two inner loops of the rasterizer that run once per vertex and once
// per small triangle, written twice: with SSE2 (every x86-64 target) and as plain scalar code
// (other targets, and the reference the tests compare the SSE2 versions with, bit for bit).
//  - TransformAndProject: camera-frame vertices and their snapped projections.
//  - SmallCoverage: which of the (at most) 4x4 pixel centres of a small triangle's box it
//    covers, as a 16-bit mask, from the same exact integer edge functions and top-left rule as
//    the row scan of larger triangles.

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace grcpose::render_detail {

// Fixed-point image coordinates in 1/256 pixel (the rasterizer's one grid): pixel centre (x, y)
// sits at (256 x + 128, 256 y + 128).
constexpr int kSubpixelBits = 8;
constexpr int32_t kSubpixel = int32_t{1} << kSubpixelBits;

// ---- Vertices ----------------------------------------------------------------------------

// Snapped projection of a vertex in 1/256 pixel (|coordinates| <= 2^28 + 1 fit int32). x ==
// kNeedsClipping marks a vertex that is non-finite, nearer than z_near or beyond the guard band.
struct ScreenVertex {
  int32_t x, y;
};
constexpr int32_t kNeedsClipping = INT32_MIN;

// Vertices projecting beyond +-kGuardPx pixels are clipped in camera space instead.
constexpr double kGuardPx = 1048576.0;

// floor(256 u + 0.5) for |u| <= 1.5 kGuardPx: truncation, corrected below zero.
inline int64_t SnapToSubpixel(double u) {
  const double scaled = u * kSubpixel + 0.5;
  const int64_t t = static_cast<int64_t>(scaled);
  return static_cast<double>(t) > scaled ? t - 1 : t;
}

// x_cam = M x_obj + t with M = s R (row-major), then u = fx x / z + cx, v = fy y / z + cy.
struct VertexProjection {
  double m[9];
  double t[3];
  double fx, fy, cx, cy;
  double z_near;
};

inline void TransformAndProjectOne(const VertexProjection& p, const Eigen::Vector3f& in,
                                   double* out, ScreenVertex* screen) {
  const double vx = in.x(), vy = in.y(), vz = in.z();
  const double x = p.m[0] * vx + p.m[1] * vy + p.m[2] * vz + p.t[0];
  const double y = p.m[3] * vx + p.m[4] * vy + p.m[5] * vz + p.t[1];
  const double z = p.m[6] * vx + p.m[7] * vy + p.m[8] * vz + p.t[2];
  out[0] = x;
  out[1] = y;
  out[2] = z;
  const double inv_z = 1.0 / z;
  const double u = p.fx * x * inv_z + p.cx;
  const double v = p.fy * y * inv_z + p.cy;
  // Non-finite x or y make u or v fail the guard test; a non-finite z fails the first two.
  const bool usable = z >= p.z_near && z <= std::numeric_limits<double>::max() &&
                      std::abs(u) <= kGuardPx && std::abs(v) <= kGuardPx;
  *screen = usable ? ScreenVertex{static_cast<int32_t>(SnapToSubpixel(u)),
                                  static_cast<int32_t>(SnapToSubpixel(v))}
                   : ScreenVertex{kNeedsClipping, 0};
}

// What the rasterizer needs to know about a whole set of projected vertices.
struct ProjectionSummary {
  double min_z = std::numeric_limits<double>::infinity();  // smallest z, NaN ignored
  bool any_needs_clipping = false;                         // some screen x == kNeedsClipping

  void Merge(const ProjectionSummary& other) {
    min_z = other.min_z < min_z ? other.min_z : min_z;
    any_needs_clipping = any_needs_clipping || other.any_needs_clipping;
  }
};

// Transforms and projects n vertices; out holds 3 n doubles (x, y, z per vertex).
inline ProjectionSummary TransformAndProjectScalar(const VertexProjection& p,
                                                   const Eigen::Vector3f* in, size_t n, double* out,
                                                   ScreenVertex* screen) {
  ProjectionSummary summary;
  for (size_t i = 0; i < n; ++i) {
    TransformAndProjectOne(p, in[i], out + 3 * i, screen + i);
    const double z = out[3 * i + 2];
    summary.min_z = z < summary.min_z ? z : summary.min_z;
    summary.any_needs_clipping = summary.any_needs_clipping || screen[i].x == kNeedsClipping;
  }
  return summary;
}

#if defined(__SSE2__)
// Two vertices per step, with the scalar version's operations in the same order (SSE2 has no
// fused multiply-add), so the results are bit-identical.
inline ProjectionSummary TransformAndProjectSse2(const VertexProjection& p,
                                                 const Eigen::Vector3f* in, size_t n, double* out,
                                                 ScreenVertex* screen) {
  __m128d m[9];
  for (int k = 0; k < 9; ++k) m[k] = _mm_set1_pd(p.m[k]);
  const __m128d tx = _mm_set1_pd(p.t[0]), ty = _mm_set1_pd(p.t[1]), tz = _mm_set1_pd(p.t[2]);
  const __m128d fx = _mm_set1_pd(p.fx), fy = _mm_set1_pd(p.fy);
  const __m128d cx = _mm_set1_pd(p.cx), cy = _mm_set1_pd(p.cy);
  const __m128d z_near = _mm_set1_pd(p.z_near);
  const __m128d max_finite = _mm_set1_pd(std::numeric_limits<double>::max());
  const __m128d guard = _mm_set1_pd(kGuardPx);
  const __m128d abs_mask = _mm_castsi128_pd(_mm_set1_epi64x(INT64_MAX));
  const __m128d one = _mm_set1_pd(1.0), scale = _mm_set1_pd(kSubpixel), half = _mm_set1_pd(0.5);
  const __m128i clipped = _mm_setr_epi32(kNeedsClipping, 0, kNeedsClipping, 0);
  __m128d min_z = _mm_set1_pd(std::numeric_limits<double>::infinity());
  __m128d all_usable = _mm_castsi128_pd(_mm_set1_epi32(-1));

  // floor(256 w + 0.5) of both lanes as int32 in lanes 0 and 1.
  const auto snap = [&](__m128d w) {
    const __m128d scaled = _mm_add_pd(_mm_mul_pd(w, scale), half);
    const __m128i t = _mm_cvttpd_epi32(scaled);
    const __m128d above = _mm_cmpgt_pd(_mm_cvtepi32_pd(t), scaled);
    // The 64-bit lane masks, narrowed to 32-bit lanes 0 and 1, are -1 where t is one too high.
    return _mm_add_epi32(t, _mm_shuffle_epi32(_mm_castpd_si128(above), _MM_SHUFFLE(3, 3, 2, 0)));
  };

  size_t i = 0;
  for (; i + 2 <= n; i += 2) {
    const Eigen::Vector3f& a = in[i];
    const Eigen::Vector3f& b = in[i + 1];
    const __m128d vx = _mm_setr_pd(a.x(), b.x());
    const __m128d vy = _mm_setr_pd(a.y(), b.y());
    const __m128d vz = _mm_setr_pd(a.z(), b.z());
    const auto row = [&](int r, __m128d t) {
      return _mm_add_pd(
          _mm_add_pd(_mm_add_pd(_mm_mul_pd(m[3 * r], vx), _mm_mul_pd(m[3 * r + 1], vy)),
                     _mm_mul_pd(m[3 * r + 2], vz)),
          t);
    };
    const __m128d x = row(0, tx), y = row(1, ty), z = row(2, tz);
    double* o = out + 3 * i;
    _mm_storeu_pd(o, _mm_unpacklo_pd(x, y));
    _mm_storel_pd(o + 2, z);
    _mm_storeu_pd(o + 3, _mm_unpackhi_pd(x, y));
    _mm_storeh_pd(o + 5, z);
    min_z = _mm_min_pd(z, min_z);  // minpd returns its second operand when the first is NaN

    const __m128d inv_z = _mm_div_pd(one, z);
    const __m128d u = _mm_add_pd(_mm_mul_pd(_mm_mul_pd(fx, x), inv_z), cx);
    const __m128d v = _mm_add_pd(_mm_mul_pd(_mm_mul_pd(fy, y), inv_z), cy);
    const __m128d usable =
        _mm_and_pd(_mm_and_pd(_mm_cmpge_pd(z, z_near), _mm_cmple_pd(z, max_finite)),
                   _mm_and_pd(_mm_cmple_pd(_mm_and_pd(u, abs_mask), guard),
                              _mm_cmple_pd(_mm_and_pd(v, abs_mask), guard)));
    const __m128i snapped = _mm_unpacklo_epi32(snap(u), snap(v));  // x0 y0 x1 y1
    all_usable = _mm_and_pd(all_usable, usable);
    const __m128i keep = _mm_castpd_si128(usable);  // per vertex: 64-bit lanes
    _mm_storeu_si128(reinterpret_cast<__m128i*>(screen + i),
                     _mm_or_si128(_mm_and_si128(keep, snapped), _mm_andnot_si128(keep, clipped)));
  }
  double lanes[2];
  _mm_storeu_pd(lanes, min_z);
  ProjectionSummary summary;
  summary.min_z = lanes[0] < lanes[1] ? lanes[0] : lanes[1];
  summary.any_needs_clipping = _mm_movemask_pd(all_usable) != 3;
  if (i < n) {
    summary.Merge(TransformAndProjectScalar(p, in + i, n - i, out + 3 * i, screen + i));
  }
  return summary;
}
#endif

inline ProjectionSummary TransformAndProject(const VertexProjection& p, const Eigen::Vector3f* in,
                                             size_t n, double* out, ScreenVertex* screen) {
#if defined(__SSE2__)
  return TransformAndProjectSse2(p, in, n, out, screen);
#else
  return TransformAndProjectScalar(p, in, n, out, screen);
#endif
}

// ---- Small triangles ---------------------------------------------------------------------

// A triangle qualifies when its vertices span less than this in x and in y: its box then holds at
// most 4 x 4 centres, and (the box being non-empty) every vertex lies within 4 px of the box's
// first centre. That bounds edge directions and centre offsets to int16 and edge values below
// 2^23: exact in int32.
constexpr int32_t kSmallMaxExtent = 4 * kSubpixel;

// A positively oriented triangle (inside: all three edge functions >= 0) with vertices given
// relative to the first centre of its box, (256 px_lo + 128, 256 py_lo + 128), and the box's size
// in centres (1..4 each way).
struct SmallTriangle {
  int32_t x[3], y[3];
  int box_w, box_h;
};

// Bit 4 j + i of the result: centre (px_lo + i, py_lo + j) is covered, for i < box_w, j < box_h.
// Edge k runs from vertex k+1 to vertex k+2 (indices mod 3): E(p) = dx (py - ay) - dy (px - ax)
// - bias, with bias 0 on top edges (dy == 0, dx > 0) and left edges (dy < 0), 1 otherwise.
inline uint32_t BoxMask(int box_w, int box_h) {
  // The row of box_w bits repeated box_h times, 4 bits apart (no carries: the row is < 16).
  return ((1u << box_w) - 1) * (0x1111u & ((1u << (4 * box_h)) - 1));
}

struct SmallEdge {
  int32_t dx, dy, at_origin;  // at_origin: E at the box's first centre
};

inline SmallEdge SmallEdgeOf(const SmallTriangle& t, int k) {
  const int a = (k + 1) % 3, b = (k + 2) % 3;
  SmallEdge e;
  e.dx = t.x[b] - t.x[a];
  e.dy = t.y[b] - t.y[a];
  // Top or left edge exactly when (dy, -dx) < (0, 0) lexicographically, i.e. when the int64
  // dy 2^32 - dx is negative (|dx| < 2^31): bias 1 + (key >> 63), without a branch.
  const int64_t key =
      static_cast<int64_t>(static_cast<uint64_t>(static_cast<int64_t>(e.dy)) << 32) - e.dx;
  const int32_t bias = static_cast<int32_t>(1 + (key >> 63));
  e.at_origin = e.dy * t.x[a] - e.dx * t.y[a] - bias;
  return e;
}

inline uint32_t SmallCoverageScalar(const SmallTriangle& t) {
  const SmallEdge edges[3] = {SmallEdgeOf(t, 0), SmallEdgeOf(t, 1), SmallEdgeOf(t, 2)};
  uint32_t covered = 0;
  for (int j = 0; j < t.box_h; ++j) {
    for (int i = 0; i < t.box_w; ++i) {
      bool inside = true;
      for (const SmallEdge& e : edges) {
        inside = inside && e.at_origin + kSubpixel * (e.dx * j - e.dy * i) >= 0;
      }
      if (inside) covered |= 1u << (4 * j + i);
    }
  }
  return covered;
}

#if defined(__SSE2__)
// The three edges are set up side by side, edge k in lane k: its start a = vertex k+1 and
// end b = vertex k+2, (dx, dy) = b - a, and E at the origin, dy ax - dx ay - bias, from
// _mm_madd_epi16 on the int16 pairs (ax, ay) and (dy, -dx). Then each row j of centres is one
// register per edge: lane i holds the int16 pair (256 i, 256 j), and _mm_madd_epi16 with the
// pair (-dy, dx) gives -dy 256 i + dx 256 j exactly in int32.
[[gnu::always_inline]] inline uint32_t SmallCoverageSse2(const SmallTriangle& t) {
  const __m128i low16 = _mm_set1_epi32(0xFFFF);
  const __m128i zero = _mm_setzero_si128();
  const __m128i xs = _mm_setr_epi32(t.x[0], t.x[1], t.x[2], 0);
  const __m128i ys = _mm_setr_epi32(t.y[0], t.y[1], t.y[2], 0);
  const __m128i ax = _mm_shuffle_epi32(xs, _MM_SHUFFLE(3, 0, 2, 1));  // x1 x2 x0
  const __m128i ay = _mm_shuffle_epi32(ys, _MM_SHUFFLE(3, 0, 2, 1));
  const __m128i dx = _mm_sub_epi32(_mm_shuffle_epi32(xs, _MM_SHUFFLE(3, 1, 0, 2)), ax);
  const __m128i dy = _mm_sub_epi32(_mm_shuffle_epi32(ys, _MM_SHUFFLE(3, 1, 0, 2)), ay);
  const __m128i neg_dx = _mm_sub_epi32(zero, dx);
  const __m128i neg_dy = _mm_sub_epi32(zero, dy);
  const __m128i start = _mm_or_si128(_mm_and_si128(ax, low16), _mm_slli_epi32(ay, 16));
  const __m128i normal = _mm_or_si128(_mm_and_si128(dy, low16), _mm_slli_epi32(neg_dx, 16));
  // Top or left edge: dy < 0, or dy == 0 and dx > 0 (all ones where so); bias = 1 + that.
  const __m128i top_left =
      _mm_or_si128(_mm_cmplt_epi32(dy, zero),
                   _mm_and_si128(_mm_cmpeq_epi32(dy, zero), _mm_cmpgt_epi32(dx, zero)));
  const __m128i at_origin =
      _mm_sub_epi32(_mm_sub_epi32(_mm_madd_epi16(start, normal), _mm_set1_epi32(1)), top_left);
  const __m128i direction = _mm_or_si128(_mm_and_si128(neg_dy, low16), _mm_slli_epi32(dx, 16));

  constexpr int16_t s = kSubpixel;
  const __m128i offsets[4] = {
      _mm_setr_epi16(0, 0, s, 0, 2 * s, 0, 3 * s, 0),
      _mm_setr_epi16(0, s, s, s, 2 * s, s, 3 * s, s),
      _mm_setr_epi16(0, 2 * s, s, 2 * s, 2 * s, 2 * s, 3 * s, 2 * s),
      _mm_setr_epi16(0, 3 * s, s, 3 * s, 2 * s, 3 * s, 3 * s, 3 * s),
  };
  const __m128i direction_of[3] = {_mm_shuffle_epi32(direction, 0x00),
                                   _mm_shuffle_epi32(direction, 0x55),
                                   _mm_shuffle_epi32(direction, 0xAA)};
  const __m128i origin_of[3] = {_mm_shuffle_epi32(at_origin, 0x00),
                                _mm_shuffle_epi32(at_origin, 0x55),
                                _mm_shuffle_epi32(at_origin, 0xAA)};
  __m128i outside[4];
  for (int j = 0; j < 4; ++j) {
    outside[j] = _mm_add_epi32(_mm_madd_epi16(offsets[j], direction_of[0]), origin_of[0]);
    for (int k = 1; k < 3; ++k) {
      outside[j] = _mm_or_si128(
          outside[j], _mm_add_epi32(_mm_madd_epi16(offsets[j], direction_of[k]), origin_of[k]));
    }
  }
  // Signed saturating packs keep each lane's sign: byte 4 j + i is negative where the centre is
  // outside some edge.
  const __m128i bytes = _mm_packs_epi16(_mm_packs_epi32(outside[0], outside[1]),
                                        _mm_packs_epi32(outside[2], outside[3]));
  const uint32_t outside_bits = static_cast<uint32_t>(_mm_movemask_epi8(bytes));
  return ~outside_bits & BoxMask(t.box_w, t.box_h);
}
#endif

[[gnu::always_inline]] inline uint32_t SmallCoverage(const SmallTriangle& t) {
#if defined(__SSE2__)
  return SmallCoverageSse2(t);
#else
  return SmallCoverageScalar(t);
#endif
}

}  // namespace grcpose::render_detail
