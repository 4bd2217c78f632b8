#pragma once

// Synthetic RGB-D frames for the refine/ tests and benchmark, rendered with the project's own
// rasterizer.

#include <opencv2/core.hpp>

#include "grcpose/core/rng.h"
#include "grcpose/geometry/camera.h"
#include "grcpose/geometry/sim3.h"
#include "grcpose/mesh/mesh.h"
#include "testing/testing.h"  // VgaCamera

namespace grcpose::testing {

// A box [-h, h] (per axis) with 4 separate vertices per side, outward faces, and a different
// vertex colour at each of its 24 vertices (no symmetry in shape or appearance).
Mesh MakeColoredBox(const Vec3& half_extent);

// The refine tests' object: MakeColoredBox with half extents 4 x 6 x 8 cm, built once.
const Mesh& RefineTestBox();

// A generic view of an object 0.6 m in front of the camera.
Sim3d ObjectPoseInFront();

// The measurement of `mesh` at cam_from_obj: mask (255 = object), depth (m) and colour on a
// mid-grey background.
struct SyntheticFrame {
  cv::Mat mask, depth, bgr;
};
SyntheticFrame RenderSyntheticFrame(const Mesh& mesh, const Sim3d& cam_from_obj,
                                    const PinholeCamera& camera);

// pose moved by a rotation of angle_rad about a random axis (about the object origin) and a
// translation of translation_m in a random direction.
Sim3d PerturbPose(Rng& rng, const Sim3d& cam_from_obj, double angle_rad, double translation_m);

}  // namespace grcpose::testing
