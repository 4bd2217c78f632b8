// Colour-aware quadric-error edge collapse (Garland and Heckbert 1998: quadrics over position
// and colour), written for the render meshes of hypothesis scoring. Debian's meshoptimizer (0.18)
// simplifies positions only: on a flat face every vertex collapses for free, and a colour pattern
// painted with vertex colours vanishes (a box's flips then win the emission).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <queue>
#include <vector>

#include "grcpose/mesh/mesh_internal.h"
#include "grcpose/mesh/simplify.h"

namespace grcpose {
namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// Q(v) = v^T A v + 2 b^T v + c over v = (x, y, z, s r, s g, s b): a weighted sum of squared
// distances to the faces' planes in that space (and to the boundary constraint planes in 3D).
struct Quadric {
  Mat6 a = Mat6::Zero();
  Vec6 b = Vec6::Zero();
  double c = 0;

  // The 2D affine plane through p, q, r (in R^6), with weight w; false when degenerate.
  bool AddTriangle(const Vec6& p, const Vec6& q, const Vec6& r, double w) {
    const Vec6 u = q - p;
    if (!(u.norm() > 0)) return false;
    const Vec6 e1 = u.normalized();
    Vec6 v = r - p;
    v -= v.dot(e1) * e1;
    if (!(v.norm() > 1e-12 * u.norm())) return false;
    const Vec6 e2 = v.normalized();
    const double p1 = p.dot(e1), p2 = p.dot(e2);
    a += w * (Mat6::Identity() - e1 * e1.transpose() - e2 * e2.transpose());
    b += w * (p1 * e1 + p2 * e2 - p);
    c += w * (p.squaredNorm() - p1 * p1 - p2 * p2);
    return true;
  }
  // The 3D plane n . x + d = 0 (n unit), colour free.
  void AddPlane3(const Vec3& n, double d, double w) {
    a.topLeftCorner<3, 3>() += w * n * n.transpose();
    b.head<3>() += w * d * n;
    c += w * d * d;
  }
  void Add(const Quadric& o) {
    a += o.a;
    b += o.b;
    c += o.c;
  }
  double Error(const Vec6& v) const { return v.dot(a * v) + 2 * b.dot(v) + c; }
  // The point of least error, when A is well conditioned (it is singular where the
  // neighbourhood is flat and of one colour: every point of that plane is optimal).
  std::optional<Vec6> Minimiser() const {
    const Eigen::FullPivLU<Mat6> lu(a);
    if (lu.rank() < 6) return std::nullopt;
    const Vec6 v = lu.solve(-b);
    if (!v.allFinite()) return std::nullopt;
    return v;
  }
};

// A proposed collapse of edge (a, b) into a at `target`, valid while both vertices keep the
// stamps it was computed with.
struct Collapse {
  double cost;
  int a, b;
  uint32_t stamp_a, stamp_b;
  Vec6 target;
};

struct CheaperFirst {
  bool operator()(const Collapse& x, const Collapse& y) const {
    if (x.cost != y.cost) return x.cost > y.cost;
    if (x.a != y.a) return x.a > y.a;
    return x.b > y.b;
  }
};

// Boundary edges (one face) are held by planes through them, perpendicular to their face, with
// this weight times the squared edge length (face quadrics weigh their area).
constexpr double kBoundaryWeight = 100.0;
// A colour difference of 1 (RGB in [0, 1]) weighs as this fraction of the mesh's extent.
constexpr double kColourScaleOfExtent = 0.05;

class EdgeCollapse {
 public:
  EdgeCollapse(const Mesh& mesh, const std::vector<Eigen::Vector3f>& colours);
  void Run(int max_faces);
  Mesh Result(bool with_colours) const;

 private:
  void Weld(const Mesh& mesh, const std::vector<Eigen::Vector3f>& colours);
  std::vector<std::array<int, 2>> BuildQuadrics();
  void Push(int a, int b);
  std::vector<int> Neighbours(int v) const;
  bool LinkConditionHolds(int a, int b) const;
  bool FlipsNoFace(int a, int b, const Vec3& target) const;
  void Apply(const Collapse& c);
  Vec3 Position(int v) const { return point_[v].head<3>(); }

  double colour_scale_ = 1;
  std::vector<Vec6> point_;  // (x, y, z, s r, s g, s b)
  std::vector<Quadric> quadric_;
  std::vector<uint32_t> stamp_;
  std::vector<char> vertex_alive_;
  std::vector<std::array<int, 3>> faces_;
  std::vector<char> face_alive_;
  std::vector<std::vector<int>> faces_of_vertex_;
  int alive_faces_ = 0;
  std::priority_queue<Collapse, std::vector<Collapse>, CheaperFirst> queue_;
};

EdgeCollapse::EdgeCollapse(const Mesh& mesh, const std::vector<Eigen::Vector3f>& colours) {
  const Eigen::AlignedBox3d box = MeshBoundingBox(mesh);
  colour_scale_ = kColourScaleOfExtent * std::max(box.sizes().maxCoeff(), 1e-12);
  Weld(mesh, colours);
  for (const std::array<int, 2>& e : BuildQuadrics()) Push(e[0], e[1]);
}

// Vertices at identical positions become one (texture seams and per-face vertices split them),
// so that the collapse sees the surface's real connectivity; the first one's colour is kept.
// Welded vertices are numbered in order of first appearance; faces that repeat a welded vertex
// or index outside the vertices are dropped.
void EdgeCollapse::Weld(const Mesh& mesh, const std::vector<Eigen::Vector3f>& colours) {
  const size_t n = mesh.vertices.size();
  const std::vector<uint32_t> representative = mesh_internal::PositionIds(mesh);
  std::vector<int> welded(n, -1);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t r = representative[i];
    if (welded[r] < 0) {
      welded[r] = static_cast<int>(point_.size());
      Vec6 p = Vec6::Zero();
      p.head<3>() = mesh.vertices[r].cast<double>();
      if (!colours.empty()) p.tail<3>() = colour_scale_ * colours[r].cast<double>();
      point_.push_back(p);
    }
    welded[i] = welded[r];
  }
  for (const Eigen::Vector3i& f : mesh.faces) {
    if (static_cast<size_t>(f[0]) >= n || static_cast<size_t>(f[1]) >= n ||
        static_cast<size_t>(f[2]) >= n) {
      continue;
    }
    const std::array<int, 3> g = {welded[f[0]], welded[f[1]], welded[f[2]]};
    if (g[0] == g[1] || g[1] == g[2] || g[0] == g[2]) continue;
    faces_.push_back(g);
  }
  const size_t nv = point_.size();
  quadric_.assign(nv, Quadric{});
  stamp_.assign(nv, 0);
  vertex_alive_.assign(nv, 1);
  face_alive_.assign(faces_.size(), 1);
  alive_faces_ = static_cast<int>(faces_.size());
  faces_of_vertex_.assign(nv, {});
  for (size_t f = 0; f < faces_.size(); ++f) {
    for (const int v : faces_[f]) faces_of_vertex_[v].push_back(static_cast<int>(f));
  }
}

// Face quadrics (weighted by area) and boundary constraints into the vertex quadrics; returns
// the undirected edges, each once.
std::vector<std::array<int, 2>> EdgeCollapse::BuildQuadrics() {
  std::vector<std::array<int, 3>> edges;  // (min, max, face); an edge met once is a boundary
  for (size_t f = 0; f < faces_.size(); ++f) {
    const std::array<int, 3>& g = faces_[f];
    const double area =
        0.5 * (Position(g[1]) - Position(g[0])).cross(Position(g[2]) - Position(g[0])).norm();
    Quadric q;
    if (area > 0 && q.AddTriangle(point_[g[0]], point_[g[1]], point_[g[2]], area)) {
      for (const int v : g) quadric_[v].Add(q);
    }
    for (int k = 0; k < 3; ++k) {
      const int a = g[k], b = g[(k + 1) % 3];
      edges.push_back({std::min(a, b), std::max(a, b), static_cast<int>(f)});
    }
  }
  std::sort(edges.begin(), edges.end());
  std::vector<std::array<int, 2>> unique_edges;
  for (size_t k = 0; k < edges.size();) {
    size_t end = k;
    while (end < edges.size() && edges[end][0] == edges[k][0] && edges[end][1] == edges[k][1])
      ++end;
    if (end - k == 1) {
      const int a = edges[k][0], b = edges[k][1];
      const std::array<int, 3>& g = faces_[edges[k][2]];
      const Vec3 face_n = (Position(g[1]) - Position(g[0])).cross(Position(g[2]) - Position(g[0]));
      const Vec3 e = Position(b) - Position(a);
      const Vec3 n = e.cross(face_n);
      if (n.norm() > 0) {
        const Vec3 unit = n.normalized();
        const double d = -unit.dot(Position(a));
        const double weight = kBoundaryWeight * e.squaredNorm();
        quadric_[a].AddPlane3(unit, d, weight);
        quadric_[b].AddPlane3(unit, d, weight);
      }
    }
    unique_edges.push_back({edges[k][0], edges[k][1]});
    k = end;
  }
  return unique_edges;
}

// The collapse of edge (a, b) at its least-error point: the quadric's minimiser when it is well
// defined and near the edge, else the best of the two ends and the midpoint.
void EdgeCollapse::Push(int a, int b) {
  if (a > b) std::swap(a, b);
  Quadric q = quadric_[a];
  q.Add(quadric_[b]);
  const Vec6 pa = point_[a], pb = point_[b], mid = 0.5 * (pa + pb);
  Collapse c{q.Error(pa), a, b, stamp_[a], stamp_[b], pa};
  auto consider = [&](const Vec6& p) {
    const double e = q.Error(p);
    if (e < c.cost) {
      c.cost = e;
      c.target = p;
    }
  };
  consider(pb);
  consider(mid);
  const double length2 = (pb - pa).head<3>().squaredNorm();
  if (const std::optional<Vec6> v = q.Minimiser();
      v && (v->head<3>() - mid.head<3>()).squaredNorm() <= 4 * length2) {
    consider(*v);
  }
  c.cost = std::max(c.cost, 0.0);
  queue_.push(c);
}

std::vector<int> EdgeCollapse::Neighbours(int v) const {
  std::vector<int> out;
  for (const int f : faces_of_vertex_[v]) {
    for (const int u : faces_[f]) {
      if (u != v) out.push_back(u);
    }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

// The collapse keeps a manifold when the vertices adjacent to both a and b are exactly the
// apexes of the faces on the edge (one on a boundary, two inside); a tetrahedron-like pocket
// (at most 2 other neighbours in all) would fold onto itself.
bool EdgeCollapse::LinkConditionHolds(int a, int b) const {
  const std::vector<int> na = Neighbours(a), nb = Neighbours(b);
  std::vector<int> common;
  std::set_intersection(na.begin(), na.end(), nb.begin(), nb.end(), std::back_inserter(common));
  int apexes = 0;
  for (const int f : faces_of_vertex_[a]) {
    const std::array<int, 3>& g = faces_[f];
    if (g[0] == b || g[1] == b || g[2] == b) ++apexes;
  }
  if (apexes == 0) return false;
  const size_t others = na.size() + nb.size() - common.size() - 2;
  return static_cast<int>(common.size()) == apexes && others >= 3;
}

// No face around a or b that survives the collapse may turn over (or become degenerate).
bool EdgeCollapse::FlipsNoFace(int a, int b, const Vec3& target) const {
  for (const int v : {a, b}) {
    for (const int f : faces_of_vertex_[v]) {
      const std::array<int, 3>& g = faces_[f];
      const bool has_a = g[0] == a || g[1] == a || g[2] == a;
      const bool has_b = g[0] == b || g[1] == b || g[2] == b;
      if (has_a && has_b) continue;
      std::array<Vec3, 3> p;
      for (int k = 0; k < 3; ++k) p[k] = Position(g[k]);
      const Vec3 before = (p[1] - p[0]).cross(p[2] - p[0]);
      for (int k = 0; k < 3; ++k) {
        if (g[k] == v) p[k] = target;
      }
      const Vec3 after = (p[1] - p[0]).cross(p[2] - p[0]);
      if (!(after.dot(before) > 0.2 * after.norm() * before.norm())) return false;
    }
  }
  return true;
}

// b merges into a at the target; the edge's faces disappear; a's edges are proposed again.
void EdgeCollapse::Apply(const Collapse& c) {
  const int a = c.a, b = c.b;
  for (const int f : faces_of_vertex_[b]) {
    std::array<int, 3>& g = faces_[f];
    if (g[0] == a || g[1] == a || g[2] == a) {
      face_alive_[f] = 0;
      --alive_faces_;
      for (const int v : g) {
        if (v == b) continue;
        std::vector<int>& list = faces_of_vertex_[v];
        list.erase(std::remove(list.begin(), list.end(), f), list.end());
      }
    } else {
      for (int& v : g) {
        if (v == b) v = a;
      }
      faces_of_vertex_[a].push_back(f);
    }
  }
  faces_of_vertex_[b].clear();
  std::sort(faces_of_vertex_[a].begin(), faces_of_vertex_[a].end());
  point_[a] = c.target;
  quadric_[a].Add(quadric_[b]);
  vertex_alive_[b] = 0;
  ++stamp_[a];
  for (const int n : Neighbours(a)) Push(a, n);
}

void EdgeCollapse::Run(int max_faces) {
  while (alive_faces_ > max_faces && !queue_.empty()) {
    const Collapse c = queue_.top();
    queue_.pop();
    if (!vertex_alive_[c.a] || !vertex_alive_[c.b] || stamp_[c.a] != c.stamp_a ||
        stamp_[c.b] != c.stamp_b) {
      continue;
    }
    if (!LinkConditionHolds(c.a, c.b) || !FlipsNoFace(c.a, c.b, c.target.head<3>())) continue;
    Apply(c);
  }
}

Mesh EdgeCollapse::Result(bool with_colours) const {
  Mesh out;
  std::vector<int> index(point_.size(), -1);
  for (size_t f = 0; f < faces_.size(); ++f) {
    if (!face_alive_[f]) continue;
    Eigen::Vector3i face;
    for (int k = 0; k < 3; ++k) {
      const int w = faces_[f][k];
      int& v = index[w];
      if (v < 0) {
        v = static_cast<int>(out.vertices.size());
        out.vertices.push_back(point_[w].head<3>().cast<float>());
        if (with_colours) {
          const Vec3 rgb = (point_[w].tail<3>() / colour_scale_).cwiseMax(0.0).cwiseMin(1.0);
          out.vertex_colors.push_back(rgb.cast<float>());
        }
      }
      face[k] = v;
    }
    out.faces.push_back(face);
  }
  return out;
}

}  // namespace

Mesh DecimateByEdgeCollapse(const Mesh& mesh, int max_faces) {
  if (mesh.vertices.empty() || mesh.faces.empty()) return {};
  for (const Eigen::Vector3f& v : mesh.vertices) {
    if (!v.allFinite()) return {};
  }
  const std::vector<Eigen::Vector3f> colours = mesh_internal::VertexColours(mesh);
  EdgeCollapse collapse(mesh, colours);
  collapse.Run(std::max(1, max_faces));
  Mesh out = collapse.Result(!colours.empty());
  if (!out.faces.empty()) ComputeVertexNormals(out);
  return out;
}

}  // namespace grcpose
