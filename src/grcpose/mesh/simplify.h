#pragma once

// Mesh simplification for render-and-compare at low resolution (the emission renders every
// candidate into a 64 px region of interest): quadric-error edge collapse, which keeps the
// silhouette to a fraction of a pixel there, and vertex clustering (the synthetic generator's
// "generated mesh" degradation; clustered from 22k to 1.2k faces, a mug's silhouette shrinks by
// 10%, so it is not used for rendering).

#include "grcpose/mesh/mesh.h"

namespace grcpose {

// Vertex clustering on a cubic grid of side `cell` (mesh units) anchored at `grid_origin`: one
// vertex per occupied cell at the mean position (and mean colour) of its members; faces that
// collapse or repeat are dropped, orientation is kept. Texture colour is baked into vertex
// colours first, so the result keeps its appearance without UVs.
Mesh ClusterVertices(const Mesh& mesh, double cell, const Vec3& grid_origin = Vec3::Zero());

// Colour-aware quadric-error edge collapse (Garland and Heckbert 1998, quadrics over position
// and colour) down to at most `max_faces` faces where it can: vertices at equal positions are
// welded first; each collapse moves to the least-error point of the edge in position and
// colour (or its best end or midpoint), keeps the surface manifold (link condition) and turns no
// face over; open boundary edges are held by planes perpendicular to their face. Texture colour
// is baked into vertex colours first, UVs dropped; vertex normals are recomputed. A colour
// difference of 1 weighs as 5% of the mesh's extent, so colour patterns on flat faces survive.
// Deterministic (ties by vertex index). Faces with an index out of range are ignored; a mesh of
// tiny closed parts may keep more than max_faces faces; one with a non-finite vertex gives an
// empty mesh.
Mesh DecimateByEdgeCollapse(const Mesh& mesh, int max_faces);

// The mesh itself when it has at most `max_faces` faces, else DecimateByEdgeCollapse (the mesh
// itself if that leaves no face).
Mesh SimplifyForRendering(const Mesh& mesh, int max_faces);

}  // namespace grcpose
