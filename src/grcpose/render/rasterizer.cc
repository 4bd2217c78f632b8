#include "grcpose/render/rasterizer.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <string>
#include <utility>

#include "grcpose/core/error.h"
#include "grcpose/render/raster_kernels.h"

// Design (one render, single-threaded, deterministic):
//  1. Every item's vertices are transformed once into a reused camera-frame buffer and projected;
//     projections are snapped to a 1/256-pixel grid.
//  2. Visibility pass: each triangle is tested over its pixel bounding box with integer
//     (exact) edge functions and the top-left rule, at pixel centres (x + 0.5, y + 0.5). Larger
//     triangles are scanned row by row at once; a triangle spanning under 4 px gets its covered
//     centres as one mask (raster_kernels.h) and, if it covers any, is queued and written after
//     the item's other faces. The z-test compares 1/z, which is affine in image coordinates
//     (perspective-correct). The pass writes only 1/z and the winning face's global index.
//  3. Resolve pass: depth (the reciprocal of the stored 1/z) and a single item's mask are
//     written in vectorized passes over the z-buffer. For each covered pixel, the other requested
//     outputs are computed from the winning face by intersecting the pixel's viewing ray with
//     the face's plane (exact perspective-correct barycentrics), so unrequested attributes cost
//     nothing and occluded fragments are never shaded.
// Triangles crossing z = z_near, or projecting beyond a +-2^20 px guard band, are clipped in
// camera space (Sutherland-Hodgman) before snapping.

namespace grcpose {

std::string RenderOptions::Validate() const {
  if (!std::isfinite(z_near_m) || z_near_m <= 0) return "z_near_m must be positive and finite";
  if (!light_dir_in_cam.allFinite() || light_dir_in_cam.norm() < 1e-12) {
    return "light_dir_in_cam must be a finite, non-zero vector";
  }
  if (!std::isfinite(ambient) || ambient < 0 || ambient > 1) return "ambient must lie in [0, 1]";
  return {};
}

namespace {

// Fixed-point image coordinates in 1/256 pixel. Snapping every projected vertex to this grid
// makes the edge functions exact integers, so the top-left rule is exact: a pixel centre on an
// edge shared by two triangles belongs to exactly one of them (no cracks, no double coverage).
using render_detail::kSubpixelBits;
constexpr int64_t kSubpixel = render_detail::kSubpixel;
constexpr int64_t kHalfPixel = kSubpixel / 2;
// The guard band (render_detail::kGuardPx, 2^20 px; vertices beyond it are clipped in camera
// space) bounds fixed-point coordinates by 2^28 and edge-function products by 2^59 (exact in
// int64).
constexpr int kMaxImageSide = 1 << 16;
// Albedo of meshes without vertex colours or texture (the grey of SurfaceSamples).
constexpr double kGreyAlbedo = 0.5;

using render_detail::kGuardPx;
using render_detail::kNeedsClipping;
using render_detail::ScreenVertex;
using render_detail::SnapToSubpixel;

// u = fx x / z + cx, v = fy y / z + cy (continuous image coordinates, pixel centres at +0.5).
inline void ProjectToImage(const PinholeCamera& camera, const Vec3& p, double* u, double* v) {
  const double inv_z = 1.0 / p.z();
  *u = camera.fx * p.x() * inv_z + camera.cx;
  *v = camera.fy * p.y() * inv_z + camera.cy;
}

// A function of the continuous image position, f(u, v) = a u + b v + c.
struct PixelPlane {
  double a = 0, b = 0, c = 0;
  double At(double u, double v) const { return a * u + b * v + c; }
};

// The camera's pixel grid with the reciprocal focal lengths, so that mapping a ray form to
// pixels costs no division (it runs once per covered face).
struct RayToPixels {
  double inv_fx, inv_fy, cx, cy;
  explicit RayToPixels(const PinholeCamera& camera)
      : inv_fx(1.0 / camera.fx), inv_fy(1.0 / camera.fy), cx(camera.cx), cy(camera.cy) {}
};

// The linear form w . r of the viewing ray r = ((u - cx) / fx, (v - cy) / fy, 1) as a pixel
// plane.
PixelPlane RayFormToPixels(const Vec3& w, const RayToPixels& grid) {
  PixelPlane plane;
  plane.a = w.x() * grid.inv_fx;
  plane.b = w.y() * grid.inv_fy;
  plane.c = w.z() - plane.a * grid.cx - plane.b * grid.cy;
  return plane;
}

inline bool Finite(const PixelPlane& p) {
  return std::isfinite(p.a) && std::isfinite(p.b) && std::isfinite(p.c);
}

// With n = (p1 - p0) x (p2 - p0), the ray point t r lies on the face's plane when
// t (n . r) = n . p0; since r_z = 1, z = t and 1/z = (n . r) / (n . p0): affine in (u, v).
// False when the plane passes through the camera centre (an edge-on face covers nothing).
bool InverseDepthPlane(const Vec3& p0, const Vec3& p1, const Vec3& p2, const RayToPixels& grid,
                       PixelPlane* plane) {
  const Vec3 n = (p1 - p0).cross(p2 - p0);
  const double n_dot_p0 = n.dot(p0);
  if (!(std::abs(n_dot_p0) > 0)) return false;
  *plane = RayFormToPixels(n * (1.0 / n_dot_p0), grid);
  return Finite(*plane);
}

struct DepthTarget {
  float* inv_depth;  // 1/z of the nearest fragment, 0 = empty
  int32_t* ids;      // global face index of that fragment; valid only where inv_depth > 0
  int width, height;
  bool cull_back_faces;
};

// The inverse-depth plane of the face being rasterized, computed on its first covered pixel
// (most triangles of a dense mesh in a small crop cover no pixel centre at all) and stored in
// the per-face table the resolve pass reads.
struct LazyFacePlane {
  const Vec3* p[3];
  const RayToPixels* grid;
  PixelPlane* plane;  // the face's table entry
  int state = 0;      // 0: not computed, 1: valid, -1: degenerate

  bool Get() {
    if (state == 0) state = InverseDepthPlane(*p[0], *p[1], *p[2], *grid, plane) ? 1 : -1;
    return state > 0;
  }
};

// Rows at least this wide are first narrowed to the covered span.
constexpr int64_t kSpanMinWidth = 4;

// A projected triangle in snapped coordinates, ordered to positive signed area (the inside is
// where all three edge functions are >= 0), with the box of pixel centres it may cover (clamped
// to the target) and the extent of its vertices (not clamped).
struct ScreenTriangle {
  int64_t x0, y0, x1, y1, x2, y2;
  int64_t px_lo, px_hi, py_lo, py_hi;
  int64_t extent_x, extent_y;
};

// Orients and bounds the triangle with snapped vertices (x_i, y_i). False when it covers no
// pixel centre for certain: zero area, a culled back face, or an empty box. A front face
// (counter-clockwise seen from outside) has negative signed area in these y-down coordinates.
// The orientation comes first: with back faces culled, half of a closed mesh stops there.
[[gnu::always_inline]] inline bool SetUpTriangle(const DepthTarget& target, int64_t x0, int64_t y0,
                                                 int64_t x1, int64_t y1, int64_t x2, int64_t y2,
                                                 ScreenTriangle* tri) {
  const int64_t area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0);
  if (area == 0) return false;
  if (area > 0) {
    if (target.cull_back_faces) return false;
  } else {
    std::swap(x1, x2);
    std::swap(y1, y2);
  }
  // Pixels whose centres 256 x + 128 lie in [min, max].
  const int64_t min_x = std::min({x0, x1, x2}), max_x = std::max({x0, x1, x2});
  tri->px_lo = std::max<int64_t>((min_x - kHalfPixel + kSubpixel - 1) >> kSubpixelBits, 0);
  tri->px_hi = std::min<int64_t>((max_x - kHalfPixel) >> kSubpixelBits, target.width - 1);
  if (tri->px_lo > tri->px_hi) return false;
  const int64_t min_y = std::min({y0, y1, y2}), max_y = std::max({y0, y1, y2});
  tri->py_lo = std::max<int64_t>((min_y - kHalfPixel + kSubpixel - 1) >> kSubpixelBits, 0);
  tri->py_hi = std::min<int64_t>((max_y - kHalfPixel) >> kSubpixelBits, target.height - 1);
  if (tri->py_lo > tri->py_hi) return false;
  tri->extent_x = max_x - min_x;
  tri->extent_y = max_y - min_y;
  tri->x0 = x0;
  tri->y0 = y0;
  tri->x1 = x1;
  tri->y1 = y1;
  tri->x2 = x2;
  tri->y2 = y2;
  return true;
}

// Edge a->b of a positively oriented triangle as E(p) = dx (py - ay) - dy (px - ax) - bias.
// Top-left rule: with this orientation a top edge runs in +x (dy == 0, dx > 0) and a left edge
// has dy < 0; centres exactly on any other edge are outside, which the bias 1 implements on
// integers.
struct EdgeFunction {
  int64_t ax, ay, dx, dy, bias;
  EdgeFunction(int64_t ax_, int64_t ay_, int64_t bx, int64_t by)
      : ax(ax_), ay(ay_), dx(bx - ax_), dy(by - ay_) {
    bias = (dy < 0 || (dy == 0 && dx > 0)) ? 0 : 1;
  }
  int64_t At(int64_t px, int64_t py) const { return dx * (py - ay) - dy * (px - ax) - bias; }
};

// The edges v1->v2, v2->v0 and v0->v1 of an oriented triangle (edge k is opposite vertex k).
std::array<EdgeFunction, 3> EdgesOf(const ScreenTriangle& t) {
  return {EdgeFunction(t.x1, t.y1, t.x2, t.y2), EdgeFunction(t.x2, t.y2, t.x0, t.y0),
          EdgeFunction(t.x0, t.y0, t.x1, t.y1)};
}

// Triangles spanning less than 4 px each way (almost every face of a dense mesh in a hypothesis
// crop) get their covered centres as one 16-bit mask (raster_kernels.h: the same exact
// edge functions as the row scan, all 16 centres of the box at once) and visit only those.
inline bool IsSmall(const ScreenTriangle& t) {
  return t.extent_x < render_detail::kSmallMaxExtent && t.extent_y < render_detail::kSmallMaxExtent;
}

// The covered-centre mask of a small triangle (bit 4 j + i: centre (px_lo + i, py_lo + j)).
[[gnu::always_inline]] inline uint32_t SmallTriangleCoverage(const ScreenTriangle& t) {
  const int64_t cx0 = t.px_lo * kSubpixel + kHalfPixel, cy0 = t.py_lo * kSubpixel + kHalfPixel;
  const render_detail::SmallTriangle relative{
      {static_cast<int32_t>(t.x0 - cx0), static_cast<int32_t>(t.x1 - cx0),
       static_cast<int32_t>(t.x2 - cx0)},
      {static_cast<int32_t>(t.y0 - cy0), static_cast<int32_t>(t.y1 - cy0),
       static_cast<int32_t>(t.y2 - cy0)},
      static_cast<int>(t.px_hi - t.px_lo + 1),
      static_cast<int>(t.py_hi - t.py_lo + 1)};
  return render_detail::SmallCoverage(relative);
}

// z-tests and writes the fragments of the centres in a non-empty coverage mask.
inline void WriteCoveredCentres(const DepthTarget& target, const PixelPlane& plane, int64_t px_lo,
                                int64_t py_lo, uint32_t covered, int32_t id) {
  do {
    const int bit = std::countr_zero(covered);
    covered &= covered - 1;
    const int64_t x = px_lo + (bit & 3), y = py_lo + (bit >> 2);
    const float inv_z = static_cast<float>(plane.a * (static_cast<double>(x) + 0.5) +
                                           plane.b * (static_cast<double>(y) + 0.5) + plane.c);
    const int64_t i = y * target.width + x;
    if (inv_z > target.inv_depth[i]) {
      target.inv_depth[i] = inv_z;
      target.ids[i] = id;
    }
  } while (covered != 0);
}

void RasterSmallTriangle(const DepthTarget& target, const ScreenTriangle& t,
                         LazyFacePlane& face_plane, int32_t id) {
  const uint32_t covered = SmallTriangleCoverage(t);
  if (covered == 0 || !face_plane.Get()) return;
  WriteCoveredCentres(target, *face_plane.plane, t.px_lo, t.py_lo, covered, id);
}

// A small triangle that covers some centre, kept for the second half of an item's visibility
// pass. Appending every small triangle's mask and advancing only past non-empty ones replaces a
// branch on coverage, which for the tiny faces of a dense mesh is as good as a coin toss.
struct CoveredSmallFace {
  int32_t face;  // within the item's mesh
  int32_t px_lo, py_lo;
  uint32_t covered;
};

// Scans a larger triangle row by row over its box, narrowing wide rows to the covered span.
// Edge functions are stepped incrementally, exact in int64.
void RasterLargeTriangle(const DepthTarget& target, const ScreenTriangle& t,
                         LazyFacePlane& face_plane, int32_t id) {
  const int64_t px_lo = t.px_lo, px_hi = t.px_hi, py_lo = t.py_lo, py_hi = t.py_hi;
  const int64_t cx0 = px_lo * kSubpixel + kHalfPixel, cy0 = py_lo * kSubpixel + kHalfPixel;
  int64_t row[3], step_x[3], step_y[3];
  double inv_step_x[3];
  const std::array<EdgeFunction, 3> edges = EdgesOf(t);
  for (int e = 0; e < 3; ++e) {
    row[e] = edges[e].At(cx0, cy0);
    step_x[e] = -edges[e].dy * kSubpixel;
    step_y[e] = edges[e].dx * kSubpixel;
  }
  const int64_t row_width = px_hi - px_lo;
  // The span reciprocals are only needed for wide rows (most triangles of a dense mesh cover a
  // pixel or two; three divisions each would dominate their cost).
  if (row_width >= kSpanMinWidth) {
    for (int e = 0; e < 3; ++e) {
      inv_step_x[e] = step_x[e] != 0 ? 1.0 / static_cast<double>(step_x[e]) : 0.0;
    }
  }

  bool have_plane = false;
  double pa = 0, pb = 0, pc = 0;
  for (int64_t y = py_lo; y <= py_hi;
       ++y, row[0] += step_y[0], row[1] += step_y[1], row[2] += step_y[2]) {
    int64_t w0 = row[0], w1 = row[1], w2 = row[2];
    int64_t k_lo = 0, k_hi = row_width;
    if (row_width >= kSpanMinWidth) {
      // Edge e is non-negative for k >= -w/s (s > 0) or k <= -w/s (s < 0). The span is
      // computed in double and rounded outwards; the exact integer test below still decides.
      double lo = 0, hi = static_cast<double>(row_width);
      const int64_t w[3] = {w0, w1, w2};
      for (int e = 0; e < 3; ++e) {
        const double k = -static_cast<double>(w[e]) * inv_step_x[e];
        if (step_x[e] > 0) {
          lo = std::max(lo, k);
        } else if (step_x[e] < 0) {
          hi = std::min(hi, k);
        } else if (w[e] < 0) {
          hi = -1;
        }
      }
      if (hi < lo - 1) continue;
      k_lo = std::max<int64_t>(static_cast<int64_t>(std::floor(lo)), 0);
      k_hi = std::min<int64_t>(static_cast<int64_t>(std::ceil(hi)), row_width);
      w0 += k_lo * step_x[0];
      w1 += k_lo * step_x[1];
      w2 += k_lo * step_x[2];
    }
    float* z_row = target.inv_depth + y * target.width + px_lo;
    int32_t* id_row = target.ids + y * target.width + px_lo;
    const double v = static_cast<double>(y) + 0.5;
    const double u0 = static_cast<double>(px_lo) + 0.5;
    for (int64_t k = k_lo; k <= k_hi; ++k) {
      if ((w0 | w1 | w2) >= 0) {
        if (!have_plane) {
          if (!face_plane.Get()) return;
          pa = face_plane.plane->a;
          pb = face_plane.plane->b;
          pc = face_plane.plane->c;
          have_plane = true;
        }
        const float inv_z = static_cast<float>(pa * (u0 + static_cast<double>(k)) + pb * v + pc);
        if (inv_z > z_row[k]) {
          z_row[k] = inv_z;
          id_row[k] = id;
        }
      }
      w0 += step_x[0];
      w1 += step_x[1];
      w2 += step_x[2];
    }
  }
}

[[gnu::always_inline]] inline void RasterSetUpTriangle(const DepthTarget& target,
                                                       const ScreenTriangle& t,
                                                       LazyFacePlane& face_plane, int32_t id) {
  if (IsSmall(t)) {
    RasterSmallTriangle(target, t, face_plane, id);
  } else {
    RasterLargeTriangle(target, t, face_plane, id);
  }
}

void RasterTriangle(const DepthTarget& target, int64_t x0, int64_t y0, int64_t x1, int64_t y1,
                    int64_t x2, int64_t y2, LazyFacePlane& face_plane, int32_t id) {
  ScreenTriangle t;
  if (SetUpTriangle(target, x0, y0, x1, y1, x2, y2, &t)) {
    RasterSetUpTriangle(target, t, face_plane, id);
  }
}

struct ClipVertex {
  Vec3 p;
  bool snapped = false;  // an original vertex whose snapped projection is reused
  int64_t sx = 0, sy = 0;
};

// Signed distance to clipping plane k (inside >= 0), in camera space: the near plane z = z_near
// and the guard-band planes u = -G, u = G, v = -G, v = G (planes through the camera centre).
inline double ClipDistance(int k, const Vec3& p, const PinholeCamera& camera, double z_near) {
  switch (k) {
    case 0:
      return p.z() - z_near;
    case 1:
      return camera.fx * p.x() + (camera.cx + kGuardPx) * p.z();
    case 2:
      return (kGuardPx - camera.cx) * p.z() - camera.fx * p.x();
    case 3:
      return camera.fy * p.y() + (camera.cy + kGuardPx) * p.z();
    default:
      return (kGuardPx - camera.cy) * p.z() - camera.fy * p.y();
  }
}

constexpr int kMaxClipVertices = 3 + 5;

// Sutherland-Hodgman against one plane. The crossing point is interpolated from the inside
// vertex towards the outside one, so an edge shared by two triangles is cut at bit-identical
// points in both and the clipped mesh stays watertight.
int ClipPolygon(const ClipVertex* in, int n, int k, const PinholeCamera& camera, double z_near,
                ClipVertex* out) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const ClipVertex& a = in[i];
    const ClipVertex& b = in[i + 1 == n ? 0 : i + 1];
    const double da = ClipDistance(k, a.p, camera, z_near);
    const double db = ClipDistance(k, b.p, camera, z_near);
    const bool a_in = da >= 0, b_in = db >= 0;
    if (a_in) out[m++] = a;
    if (a_in != b_in) {
      const ClipVertex& inside = a_in ? a : b;
      const ClipVertex& outside = a_in ? b : a;
      const double d_in = a_in ? da : db, d_out = a_in ? db : da;
      const double s = d_in / (d_in - d_out);
      ClipVertex cut;
      cut.p = inside.p + s * (outside.p - inside.p);
      out[m++] = cut;
    }
  }
  return m;
}

// A face with a vertex behind the near plane or beyond the guard band: clip in camera space,
// then fan-triangulate the convex polygon; all pieces share the face's plane and id.
void RasterClippedFace(const DepthTarget& target, const PinholeCamera& camera, double z_near,
                       const Vec3* const p[3], const ScreenVertex* const screen[3],
                       LazyFacePlane& plane, int32_t id) {
  ClipVertex buffer_a[kMaxClipVertices + 1], buffer_b[kMaxClipVertices + 1];
  for (int i = 0; i < 3; ++i) {
    if (!p[i]->allFinite()) return;
    buffer_a[i].p = *p[i];
    buffer_a[i].snapped = screen[i]->x != kNeedsClipping;
    buffer_a[i].sx = screen[i]->x;
    buffer_a[i].sy = screen[i]->y;
  }
  ClipVertex* in = buffer_a;
  ClipVertex* out = buffer_b;
  int n = 3;
  for (int k = 0; k < 5 && n >= 3; ++k) {
    bool all_inside = true;
    for (int i = 0; i < n && all_inside; ++i) {
      all_inside = ClipDistance(k, in[i].p, camera, z_near) >= 0;
    }
    if (all_inside) continue;
    n = ClipPolygon(in, n, k, camera, z_near, out);
    std::swap(in, out);
  }
  if (n < 3) return;
  for (int i = 0; i < n; ++i) {
    if (in[i].snapped) continue;
    double u, w;
    ProjectToImage(camera, in[i].p, &u, &w);
    if (!std::isfinite(u) || !std::isfinite(w)) return;
    // Clipped points lie on the guard planes up to rounding; the clamp keeps int64 exactness.
    u = std::clamp(u, -1.5 * kGuardPx, 1.5 * kGuardPx);
    w = std::clamp(w, -1.5 * kGuardPx, 1.5 * kGuardPx);
    in[i].sx = SnapToSubpixel(u);
    in[i].sy = SnapToSubpixel(w);
  }
  for (int i = 1; i + 1 < n; ++i) {
    RasterTriangle(target, in[0].sx, in[0].sy, in[i].sx, in[i].sy, in[i + 1].sx, in[i + 1].sy,
                   plane, id);
  }
}

struct ItemSetup {
  const Mesh* mesh = nullptr;
  Mat3 rotation = Mat3::Identity();      // rotates object-frame normals into the camera frame
  int64_t face_begin = 0, face_end = 0;  // global face index range
  int64_t vertex_begin = 0;              // offset into the camera-vertex buffer
  uint8_t id = 0;
  bool has_normals = false, has_colors = false, has_texture = false;
  cv::Mat texture;  // CV_8UC3 BGR
};

// Per visible face: what the resolve pass needs, computed once per render on first use.
struct FaceShading {
  PixelPlane bary1, bary2;  // barycentric lambda_k = bary_k(u, v) z (u, v)
  Vec3 normal;              // unit face normal in the camera frame, turned towards the camera
  bool back_facing = false;
};

// Barycentrics of the ray point: with P = [p0 p1 p2] (columns) and z r = P lambda,
// lambda = z P^-1 r, and the rows of P^-1 are (p1 x p2, p2 x p0, p0 x p1) / det P, with
// det P = n . p0 for n = (p1 - p0) x (p2 - p0); row 0 sums with the others to the 1/z plane.
void ComputeFaceShading(const Vec3& p0, const Vec3& p1, const Vec3& p2, const RayToPixels& grid,
                        FaceShading* shading) {
  const Vec3 n = (p1 - p0).cross(p2 - p0);
  const double det = n.dot(p0);
  const double inv_det = 1.0 / det;
  shading->bary1 = RayFormToPixels(p2.cross(p0) * inv_det, grid);
  shading->bary2 = RayFormToPixels(p0.cross(p1) * inv_det, grid);
  // n . p0 > 0: the normal points away from the camera, the face is seen from behind.
  shading->back_facing = det > 0;
  shading->normal = (shading->back_facing ? -n : n).normalized();
}

// Bilinear lookup at uv (v up, OBJ/glTF): texel (i, j) has its centre at
// u = (i + 0.5) / W, v = 1 - (j + 0.5) / H. uv outside [0, 1] wraps (repeat); neighbours clamp
// at the border. Returns BGR in [0, 1].
Vec3 SampleTextureBgr(const cv::Mat& texture, double u, double v) {
  if (u < 0 || u > 1) u -= std::floor(u);
  if (v < 0 || v > 1) v -= std::floor(v);
  const double x = u * texture.cols - 0.5, y = (1.0 - v) * texture.rows - 0.5;
  const double fx = std::floor(x), fy = std::floor(y);
  const double tx = x - fx, ty = y - fy;
  const int x0 = std::clamp(static_cast<int>(fx), 0, texture.cols - 1);
  const int x1 = std::clamp(static_cast<int>(fx) + 1, 0, texture.cols - 1);
  const int y0 = std::clamp(static_cast<int>(fy), 0, texture.rows - 1);
  const int y1 = std::clamp(static_cast<int>(fy) + 1, 0, texture.rows - 1);
  const cv::Vec3b* r0 = texture.ptr<cv::Vec3b>(y0);
  const cv::Vec3b* r1 = texture.ptr<cv::Vec3b>(y1);
  Vec3 bgr;
  for (int c = 0; c < 3; ++c) {
    const double top = (1 - tx) * r0[x0][c] + tx * r0[x1][c];
    const double bottom = (1 - tx) * r1[x0][c] + tx * r1[x1][c];
    bgr[c] = ((1 - ty) * top + ty * bottom) / 255.0;
  }
  return bgr;
}

cv::Mat TextureAsBgr(const cv::Mat& texture, const std::string& what) {
  if (texture.type() == CV_8UC3) return texture;
  cv::Mat bgr;
  if (texture.type() == CV_8UC4) {
    cv::cvtColor(texture, bgr, cv::COLOR_BGRA2BGR);
  } else if (texture.type() == CV_8UC1) {
    cv::cvtColor(texture, bgr, cv::COLOR_GRAY2BGR);
  } else {
    throw InputError(what, "texture must be 8-bit with 1, 3 or 4 channels");
  }
  return bgr;
}

// Buffers reused across renders on the same thread (no allocation in the steady state).
struct Scratch {
  std::vector<float> inv_depth;
  std::vector<int32_t> ids;
  std::vector<Vec3> points;          // camera-frame vertices of all items
  std::vector<ScreenVertex> screen;  // their snapped projections
  std::vector<PixelPlane> planes;    // per face: 1/z plane, written when the face covers a pixel
  std::vector<CoveredSmallFace> covered_small;  // one item's small faces covering some centre
  std::vector<FaceShading> faces;
  std::vector<uint32_t> face_stamp;  // == stamp: faces[i] is computed for this render
  uint32_t stamp = 0;
};

Scratch& ThreadScratch() {
  thread_local Scratch scratch;
  return scratch;
}

// The first face with a vertex index outside [0, vertices), or -1: one pass the compiler
// vectorizes, so that the face loops need no check of their own.
int64_t FirstFaceWithIndexOutOfRange(const Mesh& mesh) {
  static_assert(sizeof(Eigen::Vector3i) == 3 * sizeof(int32_t), "faces are packed index triples");
  const uint32_t nv = static_cast<uint32_t>(mesh.vertices.size());
  const int32_t* indices = reinterpret_cast<const int32_t*>(mesh.faces.data());
  const size_t n = 3 * mesh.faces.size();
  uint32_t any_bad = 0;
  for (size_t i = 0; i < n; ++i) any_bad |= static_cast<uint32_t>(indices[i]) >= nv ? 1u : 0u;
  if (any_bad == 0) return -1;
  for (size_t i = 0; i < n; ++i) {
    if (static_cast<uint32_t>(indices[i]) >= nv) return static_cast<int64_t>(i / 3);
  }
  return -1;
}

inline bool PoseUsable(const Sim3d& pose) { return pose.AllFinite() && pose.scale > 0; }

// The items' meshes checked and laid out in one face and vertex index space.
struct ItemsSetup {
  std::vector<ItemSetup> setups;
  int64_t total_faces = 0, total_vertices = 0;
};

ItemsSetup SetUpItems(const std::vector<RenderItem>& items, bool want_color) {
  ItemsSetup out;
  std::vector<ItemSetup>& setups = out.setups;
  int64_t& total_faces = out.total_faces;
  int64_t& total_vertices = out.total_vertices;
  setups.resize(items.size());
  for (size_t k = 0; k < items.size(); ++k) {
    const RenderItem& item = items[k];
    if (item.mesh == nullptr)
      throw OptionsError("RenderItem " + std::to_string(k) + " has no mesh");
    const Mesh& mesh = *item.mesh;
    const std::string what = "render item " + std::to_string(k) + " mesh";
    const size_t nv = mesh.vertices.size();
    if (!mesh.vertex_normals.empty() && mesh.vertex_normals.size() != nv) {
      throw InputError(what, "vertex_normals must be empty or one per vertex");
    }
    if (!mesh.vertex_colors.empty() && mesh.vertex_colors.size() != nv) {
      throw InputError(what, "vertex_colors must be empty or one per vertex");
    }
    if (const int64_t f = FirstFaceWithIndexOutOfRange(mesh); f >= 0) {
      throw InputError(what, "face " + std::to_string(f) + " has a vertex index outside [0, " +
                                 std::to_string(nv) + ")");
    }
    ItemSetup& s = setups[k];
    s.mesh = &mesh;
    s.rotation = item.cam_from_obj.rotation;
    s.id = item.id;
    s.face_begin = total_faces;
    s.vertex_begin = total_vertices;
    total_faces += static_cast<int64_t>(mesh.faces.size());
    total_vertices += static_cast<int64_t>(nv);
    s.face_end = total_faces;
    s.has_normals = !mesh.vertex_normals.empty();
    s.has_texture = want_color && mesh.HasTexture();
    s.has_colors = mesh.HasColors();
    if (s.has_texture) s.texture = TextureAsBgr(mesh.texture, what);
  }
  return out;
}

// One item into the z-buffer: its vertices transformed and projected once, then its faces
// (large ones rasterized at once, small ones after, in face order).
// x_cam = s R x_obj + t for the item's vertices (and their snapped projections), written to
// the scratch buffers at the item's vertex offset.
render_detail::ProjectionSummary TransformItem(const ItemSetup& s, const Sim3d& cam_from_obj,
                                               const PinholeCamera& camera, double z_near,
                                               Scratch& scratch) {
  const Mesh& mesh = *s.mesh;
  const Mat3 sr = cam_from_obj.scale * cam_from_obj.rotation;
  const Vec3& t = cam_from_obj.translation;
  render_detail::VertexProjection projection;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) projection.m[3 * r + c] = sr(r, c);
    projection.t[r] = t[r];
  }
  projection.fx = camera.fx;
  projection.fy = camera.fy;
  projection.cx = camera.cx;
  projection.cy = camera.cy;
  projection.z_near = z_near;
  static_assert(sizeof(Vec3) == 3 * sizeof(double), "camera-frame vertices are packed xyz");
  return render_detail::TransformAndProject(
      projection, mesh.vertices.data(), mesh.vertices.size(),
      reinterpret_cast<double*>(scratch.points.data() + s.vertex_begin),
      scratch.screen.data() + s.vertex_begin);
}

void RasterizeItem(const ItemSetup& s, const Sim3d& cam_from_obj, const PinholeCamera& camera,
                   const RenderOptions& options, const RayToPixels& grid, Scratch& scratch,
                   DepthTarget& target) {
  const double z_near = options.z_near_m;
  const Mesh& mesh = *s.mesh;
  // Vertices transformed once per render.
  const render_detail::ProjectionSummary projected =
      TransformItem(s, cam_from_obj, camera, z_near, scratch);
  Vec3* points = scratch.points.data() + s.vertex_begin;
  const ScreenVertex* screen = scratch.screen.data() + s.vertex_begin;
  const size_t nv = mesh.vertices.size();
  target.cull_back_faces = options.cull_back_faces;
  if (options.closed_surfaces && !options.cull_back_faces) {
    // The camera centre lies outside the vertex bounds for certain when every vertex is in
    // front of it (the usual case); otherwise the whole box decides.
    bool camera_outside = projected.min_z > 0;
    if (!camera_outside) {
      Eigen::AlignedBox3d bounds_in_cam;
      for (size_t i = 0; i < nv; ++i) bounds_in_cam.extend(points[i]);
      camera_outside = !bounds_in_cam.contains(Vec3::Zero());
    }
    target.cull_back_faces = camera_outside;
  }
  const bool may_clip = projected.any_needs_clipping;
  PixelPlane* planes = scratch.planes.data() + s.face_begin;
  if (scratch.covered_small.size() < mesh.faces.size()) {
    scratch.covered_small.resize(mesh.faces.size());
  }
  CoveredSmallFace* covered_small = scratch.covered_small.data();
  size_t num_covered_small = 0;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    const ScreenVertex a = screen[face[0]], b = screen[face[1]], c = screen[face[2]];
    const int32_t id = static_cast<int32_t>(s.face_begin + static_cast<int64_t>(f));
    // (The loop is unswitched on may_clip: most renders need no clipping at all.)
    if (!may_clip || (a.x != kNeedsClipping && b.x != kNeedsClipping && c.x != kNeedsClipping)) {
      ScreenTriangle triangle;
      if (!SetUpTriangle(target, a.x, a.y, b.x, b.y, c.x, c.y, &triangle)) continue;
      if (IsSmall(triangle)) {
        const uint32_t covered = SmallTriangleCoverage(triangle);
        covered_small[num_covered_small] = {static_cast<int32_t>(f),
                                            static_cast<int32_t>(triangle.px_lo),
                                            static_cast<int32_t>(triangle.py_lo), covered};
        num_covered_small += covered != 0 ? 1 : 0;
        continue;
      }
      LazyFacePlane plane{
          {&points[face[0]], &points[face[1]], &points[face[2]]}, &grid, &planes[f], 0};
      RasterLargeTriangle(target, triangle, plane, id);
    } else {
      LazyFacePlane plane{
          {&points[face[0]], &points[face[1]], &points[face[2]]}, &grid, &planes[f], 0};
      const ScreenVertex* sv[3] = {&screen[face[0]], &screen[face[1]], &screen[face[2]]};
      RasterClippedFace(target, camera, z_near, plane.p, sv, plane, id);
    }
  }
  // Second half: the small faces that cover some centre, in face order.
  for (size_t k = 0; k < num_covered_small; ++k) {
    const CoveredSmallFace& small = covered_small[k];
    const Eigen::Vector3i& face = mesh.faces[small.face];
    if (!InverseDepthPlane(points[face[0]], points[face[1]], points[face[2]], grid,
                           &planes[small.face])) {
      continue;
    }
    WriteCoveredCentres(target, planes[small.face], small.px_lo, small.py_lo, small.covered,
                        static_cast<int32_t>(s.face_begin + small.face));
  }
}

// Which outputs a render writes.
struct WantedOutputs {
  bool depth = false, mask = false, coords = false, face_id = false, normals = false, color = false;
  bool one_item = false;
  // Barycentrics are needed for object coordinates, colour and interpolated vertex normals.
  bool Shading() const { return coords || color || normals; }
};

RenderBuffers AllocateBuffers(int height, int width, const WantedOutputs& want) {
  RenderBuffers buffers;
  const bool want_depth = want.depth, want_mask = want.mask, want_coords = want.coords,
             want_face_id = want.face_id, want_normals = want.normals, want_color = want.color;
  const bool one_item = want.one_item;
  // Depth, and the mask of a single item, are written at every pixel below.
  if (want_depth) buffers.depth.create(height, width, CV_32F);
  if (want_mask) {
    if (one_item) {
      buffers.mask.create(height, width, CV_8U);
    } else {
      buffers.mask = cv::Mat::zeros(height, width, CV_8U);
    }
  }
  if (want_normals) buffers.normals = cv::Mat::zeros(height, width, CV_32FC3);
  if (want_coords) buffers.object_coords = cv::Mat::zeros(height, width, CV_32FC3);
  if (want_face_id) buffers.face_id = cv::Mat(height, width, CV_32S, cv::Scalar(-1));
  if (want_color) buffers.color = cv::Mat::zeros(height, width, CV_8UC3);
  return buffers;
}

// The attributes of `face` (of the item `s`) at pixel centre (u, v), z its depth there: object
// coordinates, the normal (interpolated vertex normals, else the face's) and the shaded colour,
// each only when asked for.
[[gnu::always_inline]] inline void ShadePixel(const ItemSetup& s, const Eigen::Vector3i& face,
                                              const FaceShading& shading, double u, double v,
                                              double z, bool want_coords, bool want_normals,
                                              bool want_color, const RenderOptions& options,
                                              const Vec3& light, SurfaceAttributes* out) {
  const Mesh& mesh = *s.mesh;
  const double b1 = shading.bary1.At(u, v) * z;
  const double b2 = shading.bary2.At(u, v) * z;
  const double b0 = 1.0 - b1 - b2;
  if (want_coords) {
    const Vec3 x_obj = b0 * mesh.vertices[face[0]].cast<double>() +
                       b1 * mesh.vertices[face[1]].cast<double>() +
                       b2 * mesh.vertices[face[2]].cast<double>();
    out->point_in_obj = cv::Vec3f(static_cast<float>(x_obj.x()), static_cast<float>(x_obj.y()),
                                  static_cast<float>(x_obj.z()));
  }
  if (!want_normals && !want_color) return;
  Vec3 normal = shading.normal;
  if (s.has_normals) {
    const Vec3 n_obj = b0 * mesh.vertex_normals[face[0]].cast<double>() +
                       b1 * mesh.vertex_normals[face[1]].cast<double>() +
                       b2 * mesh.vertex_normals[face[2]].cast<double>();
    const Vec3 n_cam = s.rotation * n_obj;
    const double norm = n_cam.norm();
    if (norm > 1e-12) normal = (shading.back_facing ? -n_cam : n_cam) / norm;
  }
  if (want_normals) {
    out->normal_in_cam = cv::Vec3f(static_cast<float>(normal.x()), static_cast<float>(normal.y()),
                                   static_cast<float>(normal.z()));
  }
  if (!want_color) return;
  Vec3 bgr = Vec3::Constant(kGreyAlbedo);
  if (s.has_texture) {
    const Eigen::Vector2f& t0 = mesh.vertex_uvs[face[0]];
    const Eigen::Vector2f& t1 = mesh.vertex_uvs[face[1]];
    const Eigen::Vector2f& t2 = mesh.vertex_uvs[face[2]];
    bgr = SampleTextureBgr(s.texture, b0 * t0.x() + b1 * t1.x() + b2 * t2.x(),
                           b0 * t0.y() + b1 * t1.y() + b2 * t2.y());
  } else if (s.has_colors) {
    const Vec3 rgb = b0 * mesh.vertex_colors[face[0]].cast<double>() +
                     b1 * mesh.vertex_colors[face[1]].cast<double>() +
                     b2 * mesh.vertex_colors[face[2]].cast<double>();
    bgr = Vec3(rgb.z(), rgb.y(), rgb.x());
  }
  // Lambert with ambient: albedo (ambient + (1 - ambient) max(0, n . l)).
  const double shade = options.ambient + (1.0 - options.ambient) * std::max(0.0, normal.dot(light));
  out->color = cv::Vec3b(cv::saturate_cast<uint8_t>(255.0 * shade * bgr[0]),
                         cv::saturate_cast<uint8_t>(255.0 * shade * bgr[1]),
                         cv::saturate_cast<uint8_t>(255.0 * shade * bgr[2]));
}

// Resolve pass: the outputs of the winning face at each covered pixel centre (face normals and
// barycentric planes computed once per visible face, on first use).
void ResolvePixels(const std::vector<ItemSetup>& setups, Scratch& scratch, const RayToPixels& grid,
                   const WantedOutputs& want, const RenderOptions& options, int width, int height,
                   RenderBuffers& buffers) {
  const bool want_mask = want.mask, want_coords = want.coords, want_face_id = want.face_id,
             want_normals = want.normals, want_color = want.color;
  const bool one_item = want.one_item;
  const bool need_shading = want.Shading();
  const uint32_t stamp = scratch.stamp;
  const Vec3 light = options.light_dir_in_cam.normalized();
  size_t current = 0;
  for (int y = 0; y < height; ++y) {
    const float* z_row = scratch.inv_depth.data() + static_cast<size_t>(y) * width;
    const int32_t* id_row = scratch.ids.data() + static_cast<size_t>(y) * width;
    uint8_t* mask_row = want_mask && !one_item ? buffers.mask.ptr<uint8_t>(y) : nullptr;
    int32_t* face_row = want_face_id ? buffers.face_id.ptr<int32_t>(y) : nullptr;
    const double v = y + 0.5;
    for (int x = 0; x < width; ++x) {
      if (!(z_row[x] > 0)) continue;
      const int32_t gid = id_row[x];
      if (gid < setups[current].face_begin || gid >= setups[current].face_end) {
        current = 0;
        while (gid >= setups[current].face_end) ++current;
      }
      const ItemSetup& s = setups[current];
      if (mask_row != nullptr) mask_row[x] = s.id;
      if (want_face_id) face_row[x] = static_cast<int32_t>(gid - s.face_begin);
      if (!need_shading) continue;

      const double u = x + 0.5;
      const double z = 1.0 / scratch.planes[gid].At(u, v);

      const Mesh& mesh = *s.mesh;
      const Eigen::Vector3i& face = mesh.faces[gid - s.face_begin];
      FaceShading& shading = scratch.faces[gid];
      if (scratch.face_stamp[gid] != stamp) {
        const Vec3* points = scratch.points.data() + s.vertex_begin;
        ComputeFaceShading(points[face[0]], points[face[1]], points[face[2]], grid, &shading);
        scratch.face_stamp[gid] = stamp;
      }
      SurfaceAttributes a;
      ShadePixel(s, face, shading, u, v, z, want.coords, want_normals, want_color, options, light,
                 &a);
      if (want_coords) buffers.object_coords.ptr<cv::Vec3f>(y)[x] = a.point_in_obj;
      if (want_normals) buffers.normals.ptr<cv::Vec3f>(y)[x] = a.normal_in_cam;
      if (want_color) buffers.color.ptr<cv::Vec3b>(y)[x] = a.color;
    }
  }
}

}  // namespace

RenderBuffers Render(const std::vector<RenderItem>& items, const PinholeCamera& camera,
                     unsigned outputs, const RenderOptions& options) {
  if (const std::string error = options.Validate(); !error.empty()) {
    throw OptionsError("RenderOptions: " + error);
  }
  if (const std::string error = camera.Validate(); !error.empty()) {
    throw OptionsError("render camera: " + error);
  }
  if (camera.width > kMaxImageSide || camera.height > kMaxImageSide) {
    throw OptionsError("render camera: image sides must be at most 65536 pixels");
  }
  const int width = camera.width, height = camera.height;
  const size_t num_pixels = static_cast<size_t>(width) * height;
  WantedOutputs want;
  want.depth = (outputs & kRenderDepth) != 0;
  want.mask = (outputs & kRenderMask) != 0;
  want.coords = (outputs & kRenderObjectCoords) != 0;
  want.face_id = (outputs & kRenderFaceId) != 0;
  want.normals = (outputs & kRenderNormals) != 0;
  want.color = (outputs & kRenderColor) != 0;
  want.one_item = items.size() == 1;

  const ItemsSetup layout = SetUpItems(items, want.color);
  const std::vector<ItemSetup>& setups = layout.setups;
  const int64_t total_faces = layout.total_faces, total_vertices = layout.total_vertices;
  if (total_faces > INT32_MAX) throw OptionsError("Render: more than 2^31 faces");

  Scratch& scratch = ThreadScratch();
  scratch.inv_depth.assign(num_pixels, 0.0f);
  if (scratch.ids.size() < num_pixels) scratch.ids.resize(num_pixels);
  if (scratch.points.size() < static_cast<size_t>(total_vertices)) {
    scratch.points.resize(total_vertices);
    scratch.screen.resize(total_vertices);
  }
  if (scratch.planes.size() < static_cast<size_t>(total_faces)) scratch.planes.resize(total_faces);
  DepthTarget target{scratch.inv_depth.data(), scratch.ids.data(), width, height,
                     options.cull_back_faces};
  const RayToPixels grid(camera);

  for (size_t k = 0; k < items.size(); ++k) {
    const Sim3d& cam_from_obj = items[k].cam_from_obj;
    if (!PoseUsable(cam_from_obj)) continue;  // a diverged hypothesis renders nothing
    RasterizeItem(setups[k], cam_from_obj, camera, options, grid, scratch, target);
  }

  RenderBuffers buffers = AllocateBuffers(height, width, want);
  // Face normals and barycentric planes are computed once per visible face.
  const bool need_shading = want.Shading();
  if (need_shading) {
    if (scratch.face_stamp.size() < static_cast<size_t>(total_faces)) {
      scratch.face_stamp.resize(total_faces, 0);
      scratch.faces.resize(total_faces);
    }
    if (++scratch.stamp == 0) {
      std::fill(scratch.face_stamp.begin(), scratch.face_stamp.end(), 0);
      scratch.stamp = 1;
    }
  }

  // Depth, and the mask of a single item, come straight from the z-buffer in passes the compiler
  // vectorizes: z = 1 / (1/z) in float (within 1e-7 relative of the face's exact plane).
  const float* inv_depth = scratch.inv_depth.data();
  if (want.depth) {
    float* depth = buffers.depth.ptr<float>();
    for (size_t i = 0; i < num_pixels; ++i) {
      const bool covered = inv_depth[i] > 0;
      const float divisor = covered ? inv_depth[i] : 1.0f;
      depth[i] = covered ? 1.0f / divisor : 0.0f;
    }
  }
  if (want.mask && want.one_item) {
    uint8_t* mask = buffers.mask.ptr<uint8_t>();
    const uint8_t id = setups[0].id;
    for (size_t i = 0; i < num_pixels; ++i) mask[i] = inv_depth[i] > 0 ? id : 0;
  }
  if (items.empty() || (!need_shading && !want.face_id && !(want.mask && !want.one_item))) {
    return buffers;
  }
  ResolvePixels(setups, scratch, grid, want, options, width, height, buffers);
  return buffers;
}

std::vector<SurfaceAttributes> ResolveSurface(const RenderItem& item, const PinholeCamera& camera,
                                              const std::vector<SurfacePixel>& pixels,
                                              unsigned outputs, const RenderOptions& options) {
  if (const std::string error = options.Validate(); !error.empty()) {
    throw OptionsError("RenderOptions: " + error);
  }
  if (const std::string error = camera.Validate(); !error.empty()) {
    throw OptionsError("render camera: " + error);
  }
  std::vector<SurfaceAttributes> out(pixels.size());
  if (pixels.empty() || !PoseUsable(item.cam_from_obj)) return out;
  const bool want_coords = (outputs & kRenderObjectCoords) != 0;
  const bool want_normals = (outputs & kRenderNormals) != 0;
  const bool want_color = (outputs & kRenderColor) != 0;
  const ItemsSetup layout = SetUpItems({item}, want_color);
  const ItemSetup& s = layout.setups[0];
  Scratch& scratch = ThreadScratch();
  if (scratch.points.size() < static_cast<size_t>(layout.total_vertices)) {
    scratch.points.resize(layout.total_vertices);
    scratch.screen.resize(layout.total_vertices);
  }
  // The same camera-frame vertices, 1/z plane and face shading as the render's.
  TransformItem(s, item.cam_from_obj, camera, options.z_near_m, scratch);
  const Vec3* points = scratch.points.data();
  const RayToPixels grid(camera);
  const Vec3 light = options.light_dir_in_cam.normalized();
  const Mesh& mesh = *item.mesh;
  for (size_t k = 0; k < pixels.size(); ++k) {
    const SurfacePixel& px = pixels[k];
    if (px.face < 0 || static_cast<size_t>(px.face) >= mesh.faces.size()) {
      throw OptionsError("ResolveSurface: face " + std::to_string(px.face) +
                         " is not a face of the mesh");
    }
    const Eigen::Vector3i& face = mesh.faces[px.face];
    PixelPlane plane;
    if (!InverseDepthPlane(points[face[0]], points[face[1]], points[face[2]], grid, &plane)) {
      continue;
    }
    const double u = px.x + 0.5, v = px.y + 0.5;
    const double z = 1.0 / plane.At(u, v);
    FaceShading shading;
    ComputeFaceShading(points[face[0]], points[face[1]], points[face[2]], grid, &shading);
    ShadePixel(s, face, shading, u, v, z, want_coords, want_normals, want_color, options, light,
               &out[k]);
  }
  return out;
}

RenderBuffers RenderMesh(const Mesh& mesh, const Sim3d& cam_from_obj, const PinholeCamera& camera,
                         unsigned outputs, const RenderOptions& options) {
  RenderItem item;
  item.mesh = &mesh;
  item.cam_from_obj = cam_from_obj;
  item.id = 1;
  return Render({item}, camera, outputs, options);
}

RenderBuffers RenderRoi(const Mesh& mesh, const Sim3d& cam_from_obj, const PinholeCamera& camera,
                        double x0, double y0, double crop_w, double crop_h, int out_w, int out_h,
                        unsigned outputs, const RenderOptions& options) {
  return RenderMesh(mesh, cam_from_obj,
                    camera.CroppedAndScaled(x0, y0, crop_w, crop_h, out_w, out_h), outputs,
                    options);
}

}  // namespace grcpose
