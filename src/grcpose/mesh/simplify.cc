#include "grcpose/mesh/simplify.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>
#include <unordered_set>

#include "grcpose/mesh/mesh_internal.h"

namespace grcpose {
namespace {

struct CellHash {
  size_t operator()(const std::array<int64_t, 3>& c) const {
    uint64_t h = 1469598103934665603ull;
    for (const int64_t v : c) h = (h ^ static_cast<uint64_t>(v)) * 1099511628211ull;
    return static_cast<size_t>(h);
  }
};

struct FaceHash {
  size_t operator()(const std::array<int, 3>& f) const { return CellHash{}({f[0], f[1], f[2]}); }
};

}  // namespace

namespace mesh_internal {

std::vector<Eigen::Vector3f> VertexColours(const Mesh& mesh) {
  if (mesh.HasColors()) return mesh.vertex_colors;
  if (!mesh.HasTexture()) return {};
  std::vector<Eigen::Vector3f> colours(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    colours[i] = SampleTextureRgb(mesh.texture, mesh.vertex_uvs[i]).cast<float>();
  }
  return colours;
}

}  // namespace mesh_internal

Mesh ClusterVertices(const Mesh& mesh, double cell, const Vec3& grid_origin) {
  const std::vector<Eigen::Vector3f> colours = mesh_internal::VertexColours(mesh);
  const bool has_colour = !colours.empty();
  // Clusters are numbered in order of first appearance, so the output is deterministic.
  std::unordered_map<std::array<int64_t, 3>, int, CellHash> cluster_of_cell;
  std::vector<int> cluster_of_vertex(mesh.vertices.size());
  std::vector<Vec3> position_sum, colour_sum;
  std::vector<int> members;
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3 p = mesh.vertices[i].cast<double>();
    const Vec3 q = (p - grid_origin) / cell;
    const std::array<int64_t, 3> key = {static_cast<int64_t>(std::floor(q.x())),
                                        static_cast<int64_t>(std::floor(q.y())),
                                        static_cast<int64_t>(std::floor(q.z()))};
    const auto [it, inserted] = cluster_of_cell.try_emplace(key, static_cast<int>(members.size()));
    if (inserted) {
      position_sum.emplace_back(Vec3::Zero());
      colour_sum.emplace_back(Vec3::Zero());
      members.push_back(0);
    }
    const int c = it->second;
    cluster_of_vertex[i] = c;
    position_sum[c] += p;
    if (has_colour) colour_sum[c] += colours[i].cast<double>();
    ++members[c];
  }

  // Surviving faces in input order; vertices renumbered in order of first use.
  Mesh out;
  std::vector<int> new_index(members.size(), -1);
  std::unordered_set<std::array<int, 3>, FaceHash> seen;
  for (const Eigen::Vector3i& f : mesh.faces) {
    std::array<int, 3> g = {cluster_of_vertex[f[0]], cluster_of_vertex[f[1]],
                            cluster_of_vertex[f[2]]};
    if (g[0] == g[1] || g[1] == g[2] || g[0] == g[2]) continue;
    // The cyclic rotation with the smallest index first identifies a face with its orientation.
    std::rotate(g.begin(), std::min_element(g.begin(), g.end()), g.end());
    if (!seen.insert(g).second) continue;
    Eigen::Vector3i face;
    for (int k = 0; k < 3; ++k) {
      int& v = new_index[g[k]];
      if (v < 0) {
        v = static_cast<int>(out.vertices.size());
        out.vertices.push_back((position_sum[g[k]] / members[g[k]]).cast<float>());
        if (has_colour)
          out.vertex_colors.push_back((colour_sum[g[k]] / members[g[k]]).cast<float>());
      }
      face[k] = v;
    }
    out.faces.push_back(face);
  }
  return out;
}

Mesh SimplifyForRendering(const Mesh& mesh, int max_faces) {
  if (static_cast<int>(mesh.faces.size()) <= max_faces || mesh.vertices.empty()) return mesh;
  Mesh simplified = DecimateByEdgeCollapse(mesh, max_faces);
  return simplified.faces.empty() ? mesh : simplified;
}

}  // namespace grcpose
