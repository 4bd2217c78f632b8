#pragma once

// Helpers shared by the mesh module's translation units; not part of the public API.

#include <cstdint>
#include <filesystem>
#include <string_view>
#include <vector>

#include "grcpose/mesh/mesh.h"

namespace grcpose::mesh_internal {

// Reads PLY (ascii, binary_little_endian, binary_big_endian) with our own parser, so that
// vertex-only PLY point clouds, vertex order and unreferenced vertices survive (assimp's PLY
// importer drops point clouds and re-indexes vertices). Polygons are fan-triangulated.
// Allocations are bounded by the file: element counts are checked against the body size first;
// a remaining std::bad_alloc becomes an InputError.
Mesh ReadPly(const std::filesystem::path& path);
// The same parser on bytes in memory (the fuzz target's entry); path names the file in errors
// and locates a relative "comment TextureFile".
Mesh ParsePly(std::string_view data, const std::filesystem::path& path);

// OBJ, glTF, GLB and everything else assimp reads; sub-meshes merged with node transforms.
Mesh LoadWithAssimp(const std::filesystem::path& path);

// Loads an image as CV_8UC3 BGR; empty when the file does not exist. Throws InputError naming
// the image when it exists but cannot be decoded.
cv::Mat ReadTextureImage(const std::filesystem::path& image_path);
// Decodes PNG/JPEG/... bytes as CV_8UC3 BGR after the declared-size check
// (core/image_header.h); InputError naming path when they cannot be decoded.
cv::Mat DecodeTextureBytes(std::string_view bytes, const std::filesystem::path& path);

// Bilinear texture lookup at uv (v up, as OBJ/glTF after assimp): RGB in [0, 1]. uv outside
// [0, 1) wraps (repeat), neighbours clamp at the image border. Accepts 8-bit 1, 3 or 4 channels
// (BGR order).
Vec3 SampleTextureRgb(const cv::Mat& texture, const Eigen::Vector2f& uv);
// Position identity: for each vertex, the smallest index of a vertex with the same coordinates
// (texture seams and per-face vertices split one surface point into several). The vertices must
// be finite.
std::vector<uint32_t> PositionIds(const Mesh& mesh);
// Vertex colours (RGB in [0, 1]): the mesh's own, else its texture sampled at each vertex's uv,
// else none (empty).
std::vector<Eigen::Vector3f> VertexColours(const Mesh& mesh);

// Outward-oriented convex-hull triangles indexing `points` (qhull, triangulated output).
// Empty when the points do not span 3D (fewer than 4 non-coplanar points) or qhull fails.
// hull_vertex_ids, when given, receives the indices of the hull's vertices.
std::vector<Eigen::Vector3i> ConvexHullTriangles(const std::vector<Vec3>& points,
                                                 std::vector<int>* hull_vertex_ids = nullptr);

// Exact diameter of a point set (largest pairwise distance) by dual-tree branch and bound.
double PointSetDiameter(const std::vector<Vec3>& points);

}  // namespace grcpose::mesh_internal
