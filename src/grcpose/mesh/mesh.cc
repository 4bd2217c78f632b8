#include "grcpose/mesh/mesh.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <string>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/mesh/mesh_internal.h"

namespace grcpose {
namespace {

std::string LowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

// Shortest text that reads back to the same float.
void AppendFloat(std::string& out, float value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.append(buffer, result.ptr);
}

void AppendInt(std::string& out, int value) {
  char buffer[16];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.append(buffer, result.ptr);
}

int ColorByte(float c) {
  if (!std::isfinite(c)) return 0;
  return static_cast<int>(std::lround(std::clamp(c, 0.0f, 1.0f) * 255.0f));
}

}  // namespace

Mesh LoadMesh(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw InputError(path, "mesh file does not exist");
  if (!std::filesystem::is_regular_file(path, ec)) throw InputError(path, "not a regular file");
  // PLY goes through our own reader (point clouds, exact vertex order); the rest via assimp.
  if (LowerExtension(path) == ".ply") return mesh_internal::ReadPly(path);
  return mesh_internal::LoadWithAssimp(path);
}

void SaveMeshPly(const Mesh& mesh, const std::filesystem::path& path) {
  const size_t n = mesh.vertices.size();
  const bool normals = !mesh.vertex_normals.empty() && mesh.vertex_normals.size() == n;
  const bool colors = !mesh.vertex_colors.empty() && mesh.vertex_colors.size() == n;
  const bool uvs = !mesh.vertex_uvs.empty() && mesh.vertex_uvs.size() == n;
  std::string out;
  out.reserve(64 * n + 32 * mesh.faces.size() + 512);
  out += "ply\nformat ascii 1.0\ncomment written by grcpose\n";
  out += "element vertex " + std::to_string(n) + "\n";
  out += "property float x\nproperty float y\nproperty float z\n";
  if (normals) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  // texture_u/texture_v is the BOP models' spelling; the image itself is not written.
  if (uvs) out += "property float texture_u\nproperty float texture_v\n";
  out += "element face " + std::to_string(mesh.faces.size()) + "\n";
  out += "property list uchar int vertex_indices\nend_header\n";
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& v = mesh.vertices[i];
    AppendFloat(out, v.x());
    out += ' ';
    AppendFloat(out, v.y());
    out += ' ';
    AppendFloat(out, v.z());
    if (normals) {
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        AppendFloat(out, mesh.vertex_normals[i][k]);
      }
    }
    if (colors) {
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        AppendInt(out, ColorByte(mesh.vertex_colors[i][k]));
      }
    }
    if (uvs) {
      out += ' ';
      AppendFloat(out, mesh.vertex_uvs[i].x());
      out += ' ';
      AppendFloat(out, mesh.vertex_uvs[i].y());
    }
    out += '\n';
  }
  for (const Eigen::Vector3i& f : mesh.faces) {
    out += '3';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      AppendInt(out, f[k]);
    }
    out += '\n';
  }
  WriteFileAtomically(path, out);
}

Eigen::AlignedBox3d MeshBoundingBox(const Mesh& mesh) {
  Eigen::AlignedBox3d box;  // empty
  for (const Eigen::Vector3f& v : mesh.vertices) {
    if (v.allFinite()) box.extend(v.cast<double>());
  }
  return box;
}

namespace mesh_internal {

std::vector<uint32_t> PositionIds(const Mesh& mesh) {
  const size_t nv = mesh.vertices.size();
  std::vector<uint32_t> order(nv);
  for (size_t i = 0; i < nv; ++i) order[i] = static_cast<uint32_t>(i);
  const auto position_less = [&](uint32_t a, uint32_t b) {
    const Eigen::Vector3f& p = mesh.vertices[a];
    const Eigen::Vector3f& q = mesh.vertices[b];
    if (p.x() != q.x()) return p.x() < q.x();
    if (p.y() != q.y()) return p.y() < q.y();
    if (p.z() != q.z()) return p.z() < q.z();
    return a < b;
  };
  std::sort(order.begin(), order.end(), position_less);
  std::vector<uint32_t> position_id(nv);
  for (size_t k = 0; k < nv; ++k) {
    const bool same = k > 0 && mesh.vertices[order[k]] == mesh.vertices[order[k - 1]];
    position_id[order[k]] = same ? position_id[order[k - 1]] : order[k];
  }
  return position_id;
}

}  // namespace mesh_internal

bool IsClosedOutwardSurface(const Mesh& mesh) {
  const size_t nv = mesh.vertices.size();
  if (mesh.faces.empty() || nv > UINT32_MAX) return false;
  for (const Eigen::Vector3f& v : mesh.vertices) {
    if (!v.allFinite()) return false;
  }
  const std::vector<uint32_t> position_id = mesh_internal::PositionIds(mesh);
  std::vector<uint64_t> directed_edges;
  directed_edges.reserve(3 * mesh.faces.size());
  double six_volume = 0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    uint32_t id[3];
    for (int k = 0; k < 3; ++k) {
      if (f[k] < 0 || static_cast<size_t>(f[k]) >= nv) return false;
      id[k] = position_id[f[k]];
    }
    if (id[0] == id[1] || id[1] == id[2] || id[2] == id[0]) return false;
    for (int k = 0; k < 3; ++k) {
      directed_edges.push_back(uint64_t{id[k]} << 32 | id[(k + 1) % 3]);
    }
    const Vec3 a = mesh.vertices[f[0]].cast<double>();
    const Vec3 b = mesh.vertices[f[1]].cast<double>();
    const Vec3 c = mesh.vertices[f[2]].cast<double>();
    six_volume += a.dot(b.cross(c));
  }
  std::sort(directed_edges.begin(), directed_edges.end());
  for (size_t k = 0; k < directed_edges.size(); ++k) {
    const uint64_t edge = directed_edges[k];
    if (k + 1 < directed_edges.size() && directed_edges[k + 1] == edge) return false;
    const uint64_t reverse = edge << 32 | edge >> 32;
    if (!std::binary_search(directed_edges.begin(), directed_edges.end(), reverse)) return false;
  }
  return std::isfinite(six_volume) && six_volume > 0;
}

void ComputeVertexNormals(Mesh& mesh) {
  const int n = static_cast<int>(mesh.vertices.size());
  std::vector<Vec3> sums(n, Vec3::Zero());
  for (const Eigen::Vector3i& f : mesh.faces) {
    if ((f.array() < 0).any() || (f.array() >= n).any()) continue;
    const Vec3 a = mesh.vertices[f[0]].cast<double>();
    const Vec3 b = mesh.vertices[f[1]].cast<double>();
    const Vec3 c = mesh.vertices[f[2]].cast<double>();
    // |(b-a) x (c-a)| is twice the face area: summing the raw cross products weights by area.
    const Vec3 weighted = (b - a).cross(c - a);
    if (!weighted.allFinite()) continue;
    for (int k = 0; k < 3; ++k) sums[f[k]] += weighted;
  }
  const Eigen::AlignedBox3d box = MeshBoundingBox(mesh);
  const Vec3 centre = box.isEmpty() ? Vec3(Vec3::Zero()) : Vec3(box.center());
  mesh.vertex_normals.resize(n);
  for (int i = 0; i < n; ++i) {
    Vec3 normal = sums[i];
    if (!(normal.norm() > 0.0)) {
      // Isolated vertex or cancelling faces: point away from the box centre as a fallback.
      normal = mesh.vertices[i].cast<double>() - centre;
      if (!(normal.norm() > 0.0) || !normal.allFinite()) normal = Vec3::UnitZ();
    }
    mesh.vertex_normals[i] = normal.normalized().cast<float>();
  }
}

void TransformMesh(Mesh& mesh, const Sim3d& b_from_a) {
  for (Eigen::Vector3f& v : mesh.vertices) v = (b_from_a * v.cast<double>()).cast<float>();
  // A similarity with positive scale keeps normals' directions up to the rotation.
  for (Eigen::Vector3f& normal : mesh.vertex_normals) {
    normal = (b_from_a.rotation * normal.cast<double>()).cast<float>();
  }
}

}  // namespace grcpose
