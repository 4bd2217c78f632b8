// Rasterizer speed on the workloads of hypothesis scoring, with accuracy counters from the same
// generators as the tests. Targets (one core): VGA depth+mask of a 15k-face mesh <= 3 ms;
// 64 ROI renders of 128x128 <= 15 ms. "Closed" variants declare the (closed) mesh so, which
// skips its back faces; the others rasterize every face.

#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "grcpose/mesh/simplify.h"
#include "grcpose/render/rasterizer.h"
#include "render/render_test_meshes.h"

namespace grcpose {
namespace {

PinholeCamera VgaCamera() {
  PinholeCamera c;
  c.fx = c.fy = 600;
  c.cx = 320;
  c.cy = 240;
  c.width = 640;
  c.height = 480;
  return c;
}

// A sphere of radius 0.288 m at 1 m projects to a disc of radius 600 * 0.288 / sqrt(1 - 0.288^2)
// = 180 px, a third of the 640x480 image.
constexpr double kRadius = 0.288;

Sim3d ObjectPose() {
  Sim3d pose;
  pose.rotation = So3Exp(Vec3(0.3, 0.5, 0.1));
  pose.translation = Vec3(0, 0, 1.0);
  return pose;
}

const Mesh& Sphere15k() {
  static const Mesh mesh = testing::MakeUvSphere(kRadius, 100, 76);  // 15000 faces
  return mesh;
}

const Mesh& Blob15k() {
  static const Mesh mesh = [] {
    Rng rng(7, 0, "bench_render_blob");
    return testing::MakeBlob(rng, kRadius, 100, 76);
  }();
  return mesh;
}

// closed: as for the crops below, the mesh declared a closed outward surface.
void RenderFull(benchmark::State& state, const Mesh& mesh, unsigned outputs, bool closed = false) {
  const PinholeCamera camera = VgaCamera();
  const Sim3d pose = ObjectPose();
  RenderOptions options;
  options.closed_surfaces = closed && IsClosedOutwardSurface(mesh);
  if (closed && !options.closed_surfaces) {
    state.SkipWithError("the benchmark mesh is not a closed outward surface");
    return;
  }
  int covered = 0;
  for (auto _ : state) {
    RenderBuffers b = RenderMesh(mesh, pose, camera, outputs, options);
    benchmark::DoNotOptimize(b.mask.data);
    covered = cv::countNonZero(b.mask);
  }
  state.counters["faces"] = static_cast<double>(mesh.faces.size());
  state.counters["covered_frac"] = covered / (640.0 * 480.0);
  if (&mesh == &Sphere15k()) {
    const double d = 1.0, cos_a2 = 1.0 - kRadius * kRadius / (d * d);
    const double area = std::numbers::pi * (1 - cos_a2) / cos_a2 * camera.fx * camera.fy;
    state.counters["area_rel_err"] = covered / area - 1.0;
  }
}

void BM_RenderDepthMaskSphere15k(benchmark::State& state) {
  RenderFull(state, Sphere15k(), kRenderDepthMask);
}
void BM_RenderDepthMaskBlob15k(benchmark::State& state) {
  RenderFull(state, Blob15k(), kRenderDepthMask);
}
void BM_RenderAllBlob15k(benchmark::State& state) { RenderFull(state, Blob15k(), kRenderAll); }
void BM_RenderDepthMaskSphere15kClosed(benchmark::State& state) {
  RenderFull(state, Sphere15k(), kRenderDepthMask, true);
}

// 64 hypotheses (rotations within ~10 degrees, translations within 1 cm) rendered as 128x128
// mask-centred crops: the object's projected box enlarged 1.35x (paper constant).
// closed: the mesh is declared a closed outward surface (RenderOptions::closed_surfaces, after
// IsClosedOutwardSurface), so back faces are skipped; otherwise every face is rasterized.
void RenderRois(benchmark::State& state, const Mesh& mesh, bool closed) {
  RenderOptions options;
  options.closed_surfaces = closed && IsClosedOutwardSurface(mesh);
  if (closed && !options.closed_surfaces) {
    state.SkipWithError("the benchmark mesh is not a closed outward surface");
    return;
  }
  const PinholeCamera camera = VgaCamera();
  Rng rng(11, 0, "bench_render_roi");
  std::vector<Sim3d> poses;
  for (int k = 0; k < 64; ++k) {
    Sim3d pose = ObjectPose();
    pose.rotation = So3Exp(Vec3(rng.Normal(), rng.Normal(), rng.Normal()) * 0.1) * pose.rotation;
    pose.translation +=
        Vec3(rng.Uniform(-0.01, 0.01), rng.Uniform(-0.01, 0.01), rng.Uniform(-0.01, 0.01));
    poses.push_back(pose);
  }
  const double half = 1.35 * camera.fx * kRadius / std::sqrt(1 - kRadius * kRadius);
  const double x0 = camera.cx - half, y0 = camera.cy - half;
  int covered = 0;
  for (auto _ : state) {
    covered = 0;
    for (const Sim3d& pose : poses) {
      RenderBuffers b = RenderRoi(mesh, pose, camera, x0, y0, 2 * half, 2 * half, 128, 128,
                                  kRenderDepthMask, options);
      benchmark::DoNotOptimize(b.depth.data);
      covered += cv::countNonZero(b.mask);
    }
  }
  state.counters["renders"] = 64;
  state.counters["covered_frac"] = covered / (64.0 * 128 * 128);
}

void BM_RenderRoi64x128Sphere15k(benchmark::State& state) { RenderRois(state, Sphere15k(), true); }
void BM_RenderRoi64x128Blob15k(benchmark::State& state) { RenderRois(state, Blob15k(), true); }
void BM_RenderRoi64x128Blob15kAllFaces(benchmark::State& state) {
  RenderRois(state, Blob15k(), false);
}
// The emission's mesh (FrameEstimatorOptions::max_emission_faces): the blob edge-collapsed to 3k.
void BM_RenderRoi64x128Blob3kDecimated(benchmark::State& state) {
  static const Mesh decimated = DecimateByEdgeCollapse(Blob15k(), 3000);
  RenderRois(state, decimated, true);
}

// What the emission mesh costs at start-up (once per track).
void BM_DecimateBlob15kTo3k(benchmark::State& state) {
  size_t faces = 0;
  for (auto _ : state) faces = DecimateByEdgeCollapse(Blob15k(), 3000).faces.size();
  state.counters["faces"] = static_cast<double>(faces);
}

BENCHMARK(BM_RenderDepthMaskSphere15k)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderDepthMaskBlob15k)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderAllBlob15k)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderDepthMaskSphere15kClosed)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderRoi64x128Sphere15k)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderRoi64x128Blob15k)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderRoi64x128Blob15kAllFaces)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderRoi64x128Blob3kDecimated)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DecimateBlob15kTo3k)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace grcpose
