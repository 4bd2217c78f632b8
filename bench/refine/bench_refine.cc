// Dense measurement refinement on a 640x480 synthetic RGB-D frame, one thread, with accuracy
// counters from the same generators as tests/refine. Target: 10 iterations <= 10 ms per frame.
// Meshes: the 12-face coloured box of the tests and a 15k-face coloured random blob.

#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>

#include "grcpose/refine/refine.h"
#include "grcpose/refine/refine_terms.h"
#include "refine/refine_testing.h"
#include "render/render_test_meshes.h"

namespace grcpose {
namespace {

constexpr double kDeg = M_PI / 180.0;

const Mesh& Box() {
  static const Mesh mesh = testing::MakeColoredBox(Vec3(0.04, 0.06, 0.08));
  return mesh;
}

// A blob of radius ~8 cm coloured by the direction of each vertex.
const Mesh& Blob15k() {
  static const Mesh mesh = [] {
    Rng rng(11, 0, "bench_refine_blob");
    Mesh blob = testing::MakeBlob(rng, 0.08, 100, 76);
    for (const Eigen::Vector3f& v : blob.vertices) {
      const Eigen::Vector3f d = v.normalized();
      blob.vertex_colors.emplace_back(0.5f + 0.45f * d.x(), 0.5f + 0.45f * d.y(),
                                      0.5f + 0.45f * d.z());
    }
    return blob;
  }();
  return mesh;
}

struct Problem {
  PinholeCamera camera = testing::VgaCamera();
  Sim3d truth = testing::ObjectPoseInFront();
  testing::SyntheticFrame frame;
  std::vector<Sim3d> starts;  // 5 deg and 1 cm off

  // The frame as RefinePose's input (without depth: RGB only).
  RefineInput Input(const Mesh& mesh, bool with_depth = true) const {
    RefineInput input;
    input.camera = camera;
    input.mask = frame.mask;
    input.depth = with_depth ? frame.depth : cv::Mat();
    input.bgr = frame.bgr;
    input.mesh = &mesh;
    return input;
  }
};

// Starts `angle_deg` and `shift_mm` off the truth (16 of them, cycled).
Problem MakeProblem(const Mesh& mesh, double angle_deg = 5, double shift_mm = 10) {
  Problem problem;
  problem.frame = testing::RenderSyntheticFrame(mesh, problem.truth, problem.camera);
  Rng rng(5, 0, "bench_refine_starts");
  for (int k = 0; k < 16; ++k) {
    problem.starts.push_back(
        testing::PerturbPose(rng, problem.truth, angle_deg * kDeg, 1e-3 * shift_mm));
  }
  return problem;
}

// args: iterations, with depth (1) or RGB-only (0), optionally the start's angle (deg) and
// shift (mm), 5 and 10 by default. success_rate: within 2 deg and 5 mm of the truth.
void RefineFrame(benchmark::State& state, const Mesh& mesh) {
  const Problem problem =
      state.range(2) > 0 ? MakeProblem(mesh, state.range(2), state.range(3)) : MakeProblem(mesh);
  const RefineInput input = problem.Input(mesh, state.range(1) != 0);
  RefineOptions options;
  options.iterations = static_cast<int>(state.range(0));
  options.closed_surface = IsClosedOutwardSurface(mesh);
  double rot_err = 0, trans_err = 0, start_rot = 0, start_trans = 0, accepted = 0, success = 0;
  double ms_prepare = 0, ms_render = 0, ms_solve = 0;
  RefineTerms terms;
  size_t frames = 0;
  for (auto _ : state) {
    const Sim3d& start = problem.starts[frames % problem.starts.size()];
    const RefineResult result = RefinePose(input, start, options);
    benchmark::DoNotOptimize(result.cam_from_obj);
    rot_err += RotationDistance(result.cam_from_obj, problem.truth) / kDeg;
    trans_err += 1e3 * TranslationDistance(result.cam_from_obj, problem.truth);
    start_rot += RotationDistance(start, problem.truth) / kDeg;
    start_trans += 1e3 * TranslationDistance(start, problem.truth);
    accepted += result.accepted;
    success += RotationDistance(result.cam_from_obj, problem.truth) <= 2 * kDeg &&
               TranslationDistance(result.cam_from_obj, problem.truth) <= 0.005;
    ms_prepare += result.ms_prepare;
    ms_render += result.ms_render;
    ms_solve += result.ms_solve;
    terms.sil += result.terms_after.sil;
    terms.depth += result.terms_after.depth;
    terms.p2pl += result.terms_after.p2pl;
    terms.rgb += result.terms_after.rgb;
    ++frames;
  }
  const double n = static_cast<double>(std::max<size_t>(frames, 1));
  state.counters["rot_err_deg"] = rot_err / n;
  state.counters["trans_err_mm"] = trans_err / n;
  state.counters["start_rot_deg"] = start_rot / n;
  state.counters["start_trans_mm"] = start_trans / n;
  state.counters["closed"] = options.closed_surface;
  state.counters["accepted_rate"] = accepted / n;
  state.counters["success_rate"] = success / n;
  state.counters["ms_prepare"] = ms_prepare / n;
  state.counters["ms_render"] = ms_render / n;
  state.counters["ms_solve"] = ms_solve / n;
  state.counters["l_sil"] = terms.sil / n;
  state.counters["l_depth"] = terms.depth / n;
  state.counters["l_p2pl"] = terms.p2pl / n;
  state.counters["l_rgb"] = terms.rgb / n;
}

void BM_RefineBox(benchmark::State& state) { RefineFrame(state, Box()); }
void BM_RefineBlob15k(benchmark::State& state) { RefineFrame(state, Blob15k()); }
BENCHMARK(BM_RefineBox)
    ->ArgsProduct({{10, 20, 40, 100}, {1}, {0}, {0}})
    ->Args({10, 0, 0, 0})
    ->ArgsProduct({{20, 40}, {1}, {15, 30}, {30}})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RefineBlob15k)
    ->ArgsProduct({{10, 20, 40, 100}, {1}, {0}, {0}})
    ->Args({10, 0, 0, 0})
    ->ArgsProduct({{20, 40}, {1}, {15, 30}, {30}})
    ->Unit(benchmark::kMillisecond);

// One evaluation (value, gradient and Hessian) of each term on one correspondence set: the
// per-term cost of an LM step, in microseconds.
void BM_TermEvaluations(benchmark::State& state) {
  const Mesh& mesh = Blob15k();
  const Problem problem = MakeProblem(mesh);
  const RefineInput input = problem.Input(mesh);
  const RefineOptions options;
  const refine_detail::ActiveTerms active = refine_detail::FindActiveTerms(input);
  const refine_detail::SetBuilder builder{&input, &options, &active,
                                          refine_detail::BoxCorners(mesh)};
  const Sim3d& start = problem.starts[0];
  const refine_detail::FrameData frame = refine_detail::PrepareFrame(
      input, active, *refine_detail::ProjectedBox(builder.corners_in_obj, start, input.camera));
  const refine_detail::Correspondences set =
      *refine_detail::BuildCorrespondences(builder, frame, start);
  const refine_detail::TermScales scales;
  double us[4] = {0, 0, 0, 0};
  const auto time = [](auto&& f) {
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(f());
    return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  };
  for (auto _ : state) {
    us[0] +=
        time([&] { return refine_detail::EvaluateSilhouette(frame, set, start, scales, true); });
    us[1] += time([&] { return refine_detail::EvaluateDepth(frame, set, start, scales, true); });
    us[2] +=
        time([&] { return refine_detail::EvaluatePointToPlane(frame, set, start, scales, true); });
    us[3] += time([&] { return refine_detail::EvaluateColor(frame, set, start, scales, true); });
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["us_sil"] = us[0] / n;
  state.counters["us_depth"] = us[1] / n;
  state.counters["us_p2pl"] = us[2] / n;
  state.counters["us_rgb"] = us[3] / n;
  state.counters["contour_points"] = static_cast<double>(set.contour.size());
  state.counters["depth_points"] = set.num_depth;
  state.counters["color_points"] = set.num_color;
}
BENCHMARK(BM_TermEvaluations)->Unit(benchmark::kMicrosecond);

// The per-call preparation: signed distance of the mask and chromaticity over the ROI.
void BM_PrepareFrame(benchmark::State& state) {
  const Mesh& mesh = Blob15k();
  const Problem problem = MakeProblem(mesh);
  const RefineInput input = problem.Input(mesh);
  refine_detail::ActiveTerms active = refine_detail::FindActiveTerms(input);
  active.sil = state.range(0) == 0;
  active.rgb = state.range(0) == 1;
  const cv::Rect2d box = *refine_detail::ProjectedBox(refine_detail::BoxCorners(mesh),
                                                      problem.starts[0], input.camera);
  cv::Rect roi;
  for (auto _ : state) {
    const refine_detail::FrameData frame = refine_detail::PrepareFrame(input, active, box);
    roi = frame.roi;
    benchmark::DoNotOptimize(frame.sdf_px.data);
  }
  state.counters["roi_px"] = roi.area();
}
BENCHMARK(BM_PrepareFrame)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace grcpose
