#pragma once

// Mesh simplification by vertex clustering, for render-and-compare at low resolution (the
// emission renders every candidate into a ~96 px region of interest). It is faithful only at
// budgets near the mesh's own size: clustered from 22k to 1.2k faces, a mug's silhouette shrinks
// by 10% (FrameEstimatorOptions::max_render_faces keeps meshes up to 30k faces whole).

#include "grcpose/mesh/mesh.h"

namespace grcpose {

// Vertex clustering on a cubic grid of side `cell` (mesh units) anchored at `grid_origin`: one
// vertex per occupied cell at the mean position (and mean colour) of its members; faces that
// collapse or repeat are dropped, orientation is kept. Texture colour is baked into vertex
// colours first, so the result keeps its appearance without UVs.
Mesh ClusterVertices(const Mesh& mesh, double cell, const Vec3& grid_origin = Vec3::Zero());

// The mesh itself when it has at most `max_faces` faces, else vertex clustering with the largest
// grid cell (found by bisection on the bounding-box extent) whose result still keeps at least
// half of `max_faces` faces, never more than max_faces. Vertex normals are recomputed.
Mesh SimplifyForRendering(const Mesh& mesh, int max_faces);

}  // namespace grcpose
