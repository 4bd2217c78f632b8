#pragma once

#include "grcpose/mesh/mesh.h"

namespace grcpose::testing {

// The axis-aligned cube of side 1 centred at the origin, 8 vertices and 12 outward faces.
inline Mesh UnitCube() {
  Mesh mesh;
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back((i & 1) ? 0.5f : -0.5f, (i & 2) ? 0.5f : -0.5f,
                               (i & 4) ? 0.5f : -0.5f);
  }
  mesh.faces = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  return mesh;
}

}  // namespace grcpose::testing
