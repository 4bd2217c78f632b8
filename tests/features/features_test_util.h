#pragma once

// Procedural scenes for the features tests (and bench/features).

#include <opencv2/core.hpp>

#include "grcpose/core/rng.h"
#include "grcpose/features/descriptor.h"
#include "grcpose/features/template_bank.h"
#include "grcpose/geometry/camera.h"
#include "grcpose/mesh/mesh.h"
#include "grcpose/mesh/onboarding.h"
#include "testing/testing.h"  // VgaCamera

namespace grcpose::testing {

// An asymmetric box of size (sx, sy, sz) metres centred at the origin: each face a different
// base colour modulated by a face-specific, asymmetric pattern of vertex colours (a gradient
// along one face axis times a checker of face-dependent frequency), on an n x n grid per face.
Mesh MakeTexturedBox(double sx, double sy, double sz, int n = 12);

// OnboardMesh(mesh) with `num_points` surface samples.
OnboardedObject OnboardForTest(const Mesh& mesh, int num_points = 512);

// A smooth random colour texture (bilinear upsampling of random cells of `cell_px` pixels).
cv::Mat RandomTexture(Rng& rng, int width, int height, int cell_px = 8);

// The textured box MakeTexturedBox(0.12, 0.08, 0.06, 24) onboarded with 512 samples, and the
// built-in descriptor (cheap, built once per process).
struct Box {
  Mesh mesh;
  OnboardedObject object;
  BuiltinDescriptorExtractor extractor;
};
const Box& SharedBox();

// SharedBox's template bank with default options (162 views): built once per process (about
// two seconds), so only the tests that need it should ask for it.
struct BoxBank : Box {
  TemplateBank bank;
};
const BoxBank& SharedBoxBank();

}  // namespace grcpose::testing
