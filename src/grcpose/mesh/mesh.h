#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "grcpose/core/rng.h"
#include "grcpose/geometry/sim3.h"

namespace grcpose {

// A triangle mesh in its own frame and units (metres for metric CAD; arbitrary for generated
// meshes until onboarding). Optional per-vertex attributes are either empty or have one entry
// per vertex.
struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> faces;           // vertex indices, counter-clockwise = outward
  std::vector<Eigen::Vector3f> vertex_normals;  // unit, optional
  std::vector<Eigen::Vector3f> vertex_colors;   // RGB in [0, 1], optional
  std::vector<Eigen::Vector2f> vertex_uvs;      // texture coordinates (v up, as OBJ/glTF), optional
  cv::Mat texture;                              // CV_8UC3, BGR (OpenCV order), optional

  bool HasColors() const { return !vertex_colors.empty(); }
  bool HasTexture() const { return !texture.empty() && vertex_uvs.size() == vertices.size(); }
  // Colour of vertex attributes or texture is available.
  bool HasAppearance() const { return HasColors() || HasTexture(); }
};

// Loads PLY (ASCII and binary), OBJ (+MTL texture), GLB and glTF through assimp, keeping vertex
// colours, UVs and the base-colour texture image where present. Throws InputError naming the
// path when the file is missing, unreadable or holds no vertices. Does not clean (CleanMesh).
Mesh LoadMesh(const std::filesystem::path& path);

// Writes an ASCII PLY with vertices, faces and, where present, vertex colours (uint8 RGB)
// and normals. Atomic (temporary + rename).
void SaveMeshPly(const Mesh& mesh, const std::filesystem::path& path);

struct MeshCleaningReport {
  int dropped_nonfinite_vertices = 0;
  int dropped_out_of_range_faces = 0;   // an index < 0 or >= vertex count, or touching a dropped vertex
  int dropped_degenerate_faces = 0;     // repeated index or zero area
  int dropped_unreferenced_vertices = 0;
  bool built_convex_hull = false;       // there were no usable faces (a point cloud)
  std::string Summary() const;          // one line, for logs
  bool Changed() const;
};

// Drops non-finite vertices, out-of-range and degenerate faces and unreferenced vertices
// (attributes follow their vertices); when no usable face remains, replaces the faces by the
// convex hull of the vertices (qhull). Throws InputError(path) if fewer than 4 finite,
// non-coplanar vertices remain. `path` only names the source in errors.
MeshCleaningReport CleanMesh(Mesh& mesh, const std::filesystem::path& path = {});

// Convex hull of points as an outward-oriented triangle mesh (qhull); empty on degenerate input.
Mesh ConvexHullMesh(const std::vector<Eigen::Vector3f>& points);

// Exact diameter: the largest distance between two finite vertices, in the mesh's units. Dual-
// tree branch and bound over a kd-tree with box and cone bounds (the endpoints are hull
// vertices, but qhull is slower than the search itself on round meshes); ~50 ms for 100k
// vertices of any shape.
double MeshDiameter(const Mesh& mesh);
Eigen::AlignedBox3d MeshBoundingBox(const Mesh& mesh);
// True when the faces form a closed, consistently and outwardly oriented surface: with vertices
// identified by position (texture seams duplicate vertices), every edge is shared by exactly two
// faces that traverse it in opposite directions, no face repeats a position, and the signed
// volume is positive (counter-clockwise seen from outside). From a camera outside such a surface
// every back face is hidden, which the rasterizer exploits (RenderOptions).
bool IsClosedOutwardSurface(const Mesh& mesh);
// Per-vertex normals from area-weighted face normals (fills mesh.vertex_normals).
void ComputeVertexNormals(Mesh& mesh);
// Applies x' = s R x + t to vertices (and rotates normals).
void TransformMesh(Mesh& mesh, const Sim3d& b_from_a);

// Object surface samples x_i (N_o points) with outward normals and colours (RGB [0,1]; grey
// 0.5 when the mesh has no appearance).
struct SurfaceSamples {
  std::vector<Vec3> points;
  std::vector<Vec3> normals;
  std::vector<Vec3> colors;
  size_t size() const { return points.size(); }
};
// Area-weighted random sampling of `oversample * num_points` surface points, then farthest-point
// subsampling to num_points (deterministic given rng).
SurfaceSamples SampleSurface(const Mesh& mesh, int num_points, Rng& rng, int oversample = 10);
// Farthest-point subsampling: indices of `count` points, starting from the point farthest from
// the centroid.
std::vector<int> FarthestPointSubsample(const std::vector<Vec3>& points, int count);

}  // namespace grcpose
