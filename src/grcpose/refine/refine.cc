#include "grcpose/refine/refine.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>

#include "grcpose/core/error.h"
#include "grcpose/refine/refine_terms.h"
#include "grcpose/refine/viewpoint_model.h"
#include "grcpose/render/rasterizer.h"

namespace grcpose {
namespace {

using refine_detail::Correspondences;
using refine_detail::FrameData;
using refine_detail::Mat7;
using refine_detail::TermEvaluation;

double MillisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace

namespace refine_detail {

std::array<Vec3, 8> BoxCorners(const Mesh& mesh) {
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3f& v : mesh.vertices) {
    if (v.allFinite()) box.extend(v.cast<double>());
  }
  std::array<Vec3, 8> corners;
  for (int k = 0; k < 8; ++k)
    corners[k] = box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(k));
  return corners;
}

// Image box (continuous coordinates) of the projected bounding box; nullopt when a corner is
// behind the camera.
std::optional<cv::Rect2d> ProjectedBox(const std::array<Vec3, 8>& corners_in_obj,
                                       const Sim3d& cam_from_obj, const PinholeCamera& camera) {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (const Vec3& corner : corners_in_obj) {
    const std::optional<Vec2> uv = camera.Project(cam_from_obj * corner);
    if (!uv || !uv->allFinite()) return std::nullopt;
    x0 = std::min(x0, uv->x());
    y0 = std::min(y0, uv->y());
    x1 = std::max(x1, uv->x());
    y1 = std::max(y1, uv->y());
  }
  return cv::Rect2d(x0, y0, x1 - x0, y1 - y0);
}

ActiveTerms FindActiveTerms(const RefineInput& input) {
  const cv::Size size(input.camera.width, input.camera.height);
  ActiveTerms active;
  active.sil = !input.mask.empty() && input.mask.type() == CV_8U && input.mask.size() == size;
  active.depth = !input.depth.empty() && input.depth.type() == CV_32F && input.depth.size() == size;
  // Colour alone does not constrain a pose well enough (it drifts on uniform regions), so it
  // is used only beside a silhouette or depth term.
  active.rgb = (active.sil || active.depth) && !input.bgr.empty() && input.bgr.type() == CV_8UC3 &&
               input.bgr.size() == size && input.mesh->HasAppearance();
  return active;
}

// The SDF / chromaticity region: the projected box at the start grown by 15% of its size and
// 16 px (pose updates are small, and the box of the mesh's bounding box is larger than the
// silhouette), clipped to the image.
cv::Rect RefineRegion(const cv::Rect2d& box, const PinholeCamera& camera) {
  const double margin_x = 0.15 * box.width + 16, margin_y = 0.15 * box.height + 16;
  const cv::Rect grown(static_cast<int>(std::floor(box.x - margin_x)),
                       static_cast<int>(std::floor(box.y - margin_y)),
                       static_cast<int>(std::ceil(box.width + 2 * margin_x)),
                       static_cast<int>(std::ceil(box.height + 2 * margin_y)));
  return grown & cv::Rect(0, 0, camera.width, camera.height);
}

FrameData PrepareFrameOver(const RefineInput& input, const ActiveTerms& active,
                           const cv::Rect& roi) {
  FrameData frame;
  frame.camera = input.camera;
  frame.roi = roi & cv::Rect(0, 0, input.camera.width, input.camera.height);
  if (frame.roi.width < 2 || frame.roi.height < 2) return frame;
  if (active.sil) frame.sdf_px = refine_detail::MaskSignedDistance(input.mask, frame.roi);
  if (active.sil && input.occluded.type() == CV_8U && input.occluded.size() == input.mask.size()) {
    frame.occluded = (input.occluded(frame.roi) > 0) & (input.mask(frame.roi) == 0);
    if (cv::countNonZero(frame.occluded) == 0) frame.occluded.release();
  }
  if (active.depth) frame.depth_m = input.depth;
  if (active.rgb) {
    refine_detail::ChromaticityImages(input.bgr, frame.roi, &frame.chroma_r, &frame.chroma_g);
  }
  return frame;
}

FrameData PrepareFrame(const RefineInput& input, const ActiveTerms& active, const cv::Rect2d& box) {
  return PrepareFrameOver(input, active, RefineRegion(box, input.camera));
}

std::vector<SurfacePixel> ContourPixels(const RenderBuffers& buffers, int max_points) {
  std::vector<SurfacePixel> contour;
  const cv::Mat& mask = buffers.mask;
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* row = mask.ptr<uint8_t>(y);
    for (int x = 0; x < mask.cols; ++x) {
      if (!row[x]) continue;
      const bool boundary = x == 0 || y == 0 || x + 1 == mask.cols || y + 1 == mask.rows ||
                            !row[x - 1] || !row[x + 1] || !mask.ptr<uint8_t>(y - 1)[x] ||
                            !mask.ptr<uint8_t>(y + 1)[x];
      if (boundary) contour.push_back({x, y, buffers.face_id.ptr<int32_t>(y)[x]});
    }
  }
  std::vector<SurfacePixel> kept;
  const double stride = std::max(1.0, static_cast<double>(contour.size()) / max_points);
  for (double k = 0; k < static_cast<double>(contour.size()); k += stride) {
    kept.push_back(contour[static_cast<size_t>(k)]);
  }
  return kept;
}

void AppendGridPixels(const RenderBuffers& buffers, int max_points,
                      std::vector<SurfacePixel>* pixels) {
  const int covered = cv::countNonZero(buffers.mask);
  const int stride = std::max(1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(covered) /
                                                                      std::max(1, max_points)))));
  for (int y = stride / 2; y < buffers.mask.rows; y += stride) {
    for (int x = stride / 2; x < buffers.mask.cols; x += stride) {
      if (buffers.mask.at<uint8_t>(y, x))
        pixels->push_back({x, y, buffers.face_id.at<int32_t>(y, x)});
    }
  }
}

namespace {

// Fills the measurement of one surface point at `cam_from_obj` (the pose of the render).
void Associate(const FrameData& frame, const Sim3d& cam_from_obj, const RefineOptions& options,
               refine_detail::SurfacePoint* sp) {
  const Vec3 p = cam_from_obj * sp->point_in_obj;
  const std::optional<Vec2> uv = frame.camera.Project(p);
  if (!uv) return;
  refine_detail::BilinearSample s;
  if (!frame.depth_m.empty() &&
      refine_detail::SampleBilinear(frame.depth_m, cv::Point(0, 0), *uv, true, &s) &&
      std::abs(s.value - p.z()) <= options.gate_depth_m) {
    sp->has_depth = true;
    sp->measured_in_cam = frame.camera.Unproject(*uv, s.value);
  }
  if (sp->has_color &&
      !refine_detail::SampleBilinear(frame.chroma_r, frame.roi.tl(), *uv, false, &s)) {
    sp->has_color = false;
  }
}

// Adds the surface point (object frame, with its mesh colour) to `set` when a measurement is
// associated with it at cam_from_obj (depth nearby, or colour under it).
void AddSurfacePoint(const SetBuilder& builder, const FrameData& frame, const Sim3d& cam_from_obj,
                     const Vec3& point_in_obj, const Vec3& normal_in_obj, const cv::Vec3b& bgr,
                     Correspondences* set) {
  refine_detail::SurfacePoint sp;
  sp.point_in_obj = point_in_obj;
  sp.normal_in_obj = normal_in_obj;
  if (builder.active->rgb) {
    sp.has_color = true;
    sp.model_chroma = refine_detail::Chromaticity(bgr[0], bgr[1], bgr[2]);
  }
  Associate(frame, cam_from_obj, *builder.options, &sp);
  if (!sp.has_depth && !sp.has_color) return;
  set->num_depth += sp.has_depth;
  set->num_color += sp.has_color;
  set->surface.push_back(sp);
}

// The correspondence set of the sparse view nearest cam_from_obj: no render.
std::optional<Correspondences> SetFromView(const SetBuilder& builder, const FrameData& frame,
                                           const Sim3d& cam_from_obj) {
  const SparseViewpointModel& views = *builder.input->views;
  const SparseView& view = views.ViewFor(cam_from_obj);
  Correspondences set;
  if (!frame.sdf_px.empty()) {
    // The view's contour points lie half a view pixel inside its silhouette: that half pixel in
    // frame pixels at the object's depth.
    const double z = (cam_from_obj * views.centre_in_obj()).z();
    if (!(z > 0)) return std::nullopt;
    const double target_px = -0.5 * view.pixel_size_obj * cam_from_obj.scale * frame.camera.fx / z;
    for (const Vec3& p : view.contour_in_obj) set.contour.push_back({p, target_px});
  }
  for (size_t k = 0; k < view.surface_in_obj.size(); ++k) {
    AddSurfacePoint(builder, frame, cam_from_obj, view.surface_in_obj[k],
                    view.surface_normal_in_obj[k], view.surface_bgr[k], &set);
  }
  if (set.contour.empty() && set.surface.empty()) return std::nullopt;
  return set;
}

}  // namespace

std::optional<Correspondences> BuildCorrespondences(const SetBuilder& builder,
                                                    const FrameData& frame,
                                                    const Sim3d& cam_from_obj) {
  const RefineOptions& options = *builder.options;
  const std::optional<cv::Rect2d> box =
      ProjectedBox(builder.corners_in_obj, cam_from_obj, frame.camera);
  if (!box || box->width < 1 || box->height < 1) return std::nullopt;
  if (builder.input->views) return SetFromView(builder, frame, cam_from_obj);
  const double pad = 2 + 0.05 * std::max(box->width, box->height);
  const double crop_w = box->width + 2 * pad, crop_h = box->height + 2 * pad;
  const double shrink = std::max(1.0, std::max(crop_w, crop_h) / options.max_render_px);
  const int out_w = std::max(2, static_cast<int>(std::ceil(crop_w / shrink)));
  const int out_h = std::max(2, static_cast<int>(std::ceil(crop_h / shrink)));
  // The render gives the silhouette and the face at each pixel; object coordinates, normals and
  // colour are resolved only at the contour and grid pixels used below.
  RenderOptions render_options;
  render_options.closed_surfaces = options.closed_surface;
  const PinholeCamera roi_camera =
      frame.camera.CroppedAndScaled(box->x - pad, box->y - pad, crop_w, crop_h, out_w, out_h);
  const RenderItem item{builder.input->mesh, cam_from_obj, 1};
  const RenderBuffers buffers =
      Render({item}, roi_camera, kRenderMask | kRenderFaceId, render_options);

  // Contour pixels first (when the silhouette term is active), then the surface grid; their
  // attributes are resolved in one pass.
  std::vector<SurfacePixel> pixels;
  if (!frame.sdf_px.empty()) pixels = ContourPixels(buffers, options.max_contour_points);
  const size_t num_contour = pixels.size();
  AppendGridPixels(buffers, options.max_surface_points, &pixels);
  const unsigned outputs =
      kRenderObjectCoords | kRenderNormals | (builder.active->rgb ? unsigned{kRenderColor} : 0u);
  const std::vector<SurfaceAttributes> at =
      ResolveSurface(item, roi_camera, pixels, outputs, render_options);

  Correspondences set;
  // A render pixel centre lies half a render pixel inside the rendered boundary, i.e. at SDF
  // -0.5 (crop_w / out_w) frame px when the pose is right.
  const double target_px = -0.5 * crop_w / out_w;
  for (size_t k = 0; k < num_contour; ++k) {
    const cv::Vec3f& p = at[k].point_in_obj;
    set.contour.push_back({Vec3(p[0], p[1], p[2]), target_px});
  }
  const Mat3 obj_from_cam_rotation = cam_from_obj.rotation.transpose();
  for (size_t k = num_contour; k < at.size(); ++k) {
    const cv::Vec3f& p = at[k].point_in_obj;
    const cv::Vec3f& n = at[k].normal_in_cam;
    AddSurfacePoint(builder, frame, cam_from_obj, Vec3(p[0], p[1], p[2]),
                    obj_from_cam_rotation * Vec3(n[0], n[1], n[2]), at[k].color, &set);
  }
  if (set.contour.empty() && set.surface.empty()) return std::nullopt;
  return set;
}

}  // namespace refine_detail

namespace {

using refine_detail::ActiveTerms;
using refine_detail::BoxCorners;
using refine_detail::BuildCorrespondences;
using refine_detail::FindActiveTerms;
using refine_detail::PrepareFrame;
using refine_detail::ProjectedBox;
using refine_detail::SetBuilder;

struct Objective {
  const FrameData* frame;
  const RefineOptions* options;
  refine_detail::TermScales scales;
  refine_detail::PriorScales prior_scales;
  Sim3d start;
  std::optional<Sim3d> temporal;

  // l_meas (and, with priors, L_refine) with per-term values.
  TermEvaluation Evaluate(const Correspondences& set, const Sim3d& pose, bool with_derivatives,
                          bool with_priors, RefineTerms* terms) const {
    const RefineOptions& o = *options;
    const TermEvaluation sil =
        refine_detail::EvaluateSilhouette(*frame, set, pose, scales, with_derivatives);
    const TermEvaluation depth =
        refine_detail::EvaluateDepth(*frame, set, pose, scales, with_derivatives);
    const TermEvaluation p2pl =
        refine_detail::EvaluatePointToPlane(*frame, set, pose, scales, with_derivatives);
    const TermEvaluation rgb =
        refine_detail::EvaluateColor(*frame, set, pose, scales, with_derivatives);
    TermEvaluation total;
    total.Add(sil, o.w_sil);
    total.Add(depth, o.w_depth);
    total.Add(p2pl, o.w_p2pl);
    total.Add(rgb, o.w_rgb);
    RefineTerms t{sil.loss, depth.loss, p2pl.loss, rgb.loss, 0, 0};
    if (with_priors) {
      const TermEvaluation delta = refine_detail::EvaluatePosePrior(pose, start, prior_scales);
      total.Add(delta, o.w_delta);
      t.delta = delta.loss;
      if (temporal) {
        const TermEvaluation temp = refine_detail::EvaluatePosePrior(pose, *temporal, prior_scales);
        total.Add(temp, o.w_temp);
        t.temp = temp.loss;
      }
    }
    if (terms) *terms = t;
    return total;
  }
};

// Levenberg-Marquardt on one correspondence set: up to `steps` steps from *pose, each accepted
// only when L_refine decreases. Returns the steps run; fewer than `steps` once converged (the
// damping exhausted, or a step below 1e-10 rad / 1e-10 m, far below pixel noise).
int RunLm(const Objective& objective, const Correspondences& set, int steps, double* lambda,
          Sim3d* pose) {
  TermEvaluation current = objective.Evaluate(set, *pose, true, true, nullptr);
  const bool fix_scale = !objective.options->estimate_scale;
  constexpr double kMaxLambda = 1e10, kMinStep = 1e-10;
  int run = 0;
  for (; run < steps && *lambda < kMaxLambda; ++run) {
    Mat7 damped = current.hessian;
    for (int k = 0; k < 7; ++k) damped(k, k) += *lambda * std::max(current.hessian(k, k), 1e-9);
    Vec7 gradient = current.gradient;
    if (fix_scale) {
      damped.row(6).setZero();
      damped.col(6).setZero();
      damped(6, 6) = 1;
      gradient(6) = 0;
    }
    const Vec7 step = -damped.ldlt().solve(gradient);
    if (!step.allFinite() || step.norm() < kMinStep) break;
    const Sim3d candidate = refine_detail::PerturbLeft(*pose, step);
    const TermEvaluation next = objective.Evaluate(set, candidate, true, true, nullptr);
    if (next.loss < current.loss) {
      *pose = candidate;
      current = next;
      *lambda = std::max(*lambda * 0.3, 1e-7);
    } else {
      *lambda *= 10;
    }
  }
  return run;
}

RefineTerms Mean(const RefineTerms& a, const RefineTerms& b) {
  return {0.5 * (a.sil + b.sil), 0.5 * (a.depth + b.depth), 0.5 * (a.p2pl + b.p2pl),
          0.5 * (a.rgb + b.rgb), 0.5 * (a.delta + b.delta), 0.5 * (a.temp + b.temp)};
}

// l_meas of `pose` on the sets rendered at the start and at the refined pose (the mean of the
// two; the first alone when there is no final set). Both poses are scored on the same sets,
// and each set favours its own pose, so neither pose gets an advantage from the choice of set.
double AcceptanceLoss(const Objective& objective, const Correspondences& first_set,
                      const std::optional<Correspondences>& final_set, const Sim3d& pose,
                      RefineTerms* terms) {
  const double first = objective.Evaluate(first_set, pose, false, false, terms).loss;
  if (!final_set) return first;
  RefineTerms final_terms;
  const double last = objective.Evaluate(*final_set, pose, false, false, &final_terms).loss;
  *terms = Mean(*terms, final_terms);
  return 0.5 * (first + last);
}

// The accept rule (Algorithm 1, line 17): the refined pose only when l_meas did not increase.
void Accept(const Objective& objective, const Correspondences& first_set,
            const std::optional<Correspondences>& final_set, const Sim3d& pose,
            const std::optional<Sim3d>& temporal, RefineResult* result) {
  const Sim3d& start = objective.start;
  result->num_contour_points = static_cast<int>(first_set.contour.size());
  result->num_depth_points = first_set.num_depth;
  result->num_color_points = first_set.num_color;
  result->loss_before =
      AcceptanceLoss(objective, first_set, final_set, start, &result->terms_before);
  result->loss_after = AcceptanceLoss(objective, first_set, final_set, pose, &result->terms_after);
  if (temporal) {
    result->terms_before.temp =
        refine_detail::EvaluatePosePrior(start, *temporal, objective.prior_scales).loss;
  }
  if (!(result->loss_after <= result->loss_before) || !pose.AllFinite()) {
    result->loss_after = result->loss_before;
    result->terms_after = result->terms_before;
    result->message = "l_meas did not decrease";
    return;
  }
  result->terms_after.delta =
      refine_detail::EvaluatePosePrior(pose, start, objective.prior_scales).loss;
  if (temporal) {
    result->terms_after.temp =
        refine_detail::EvaluatePosePrior(pose, *temporal, objective.prior_scales).loss;
  }
  result->accepted = true;
  result->cam_from_obj = pose;
}

}  // namespace

std::string RefineOptions::Validate() const {
  if (iterations < 0) return "iterations must be >= 0";
  if (steps_per_render < 1) return "steps_per_render must be >= 1";
  for (const double w : {w_sil, w_depth, w_p2pl, w_rgb, w_delta, w_temp}) {
    if (!std::isfinite(w) || w < 0) return "term weights must be finite and >= 0";
  }
  for (const double d :
       {huber_depth_m, huber_p2pl_m, huber_rgb, huber_sil_px, gate_depth_m, gate_sil_px,
        prior_rotation_rad, prior_translation_fraction, prior_log_scale}) {
    if (!std::isfinite(d) || d <= 0) return "Huber thresholds, gates and prior scales must be > 0";
  }
  if (max_surface_points < 1 || max_contour_points < 1) return "point budgets must be >= 1";
  if (max_render_px < 8) return "max_render_px must be >= 8";
  return {};
}

PreparedRefineFrame PrepareRefineFrame(const RefineInput& input,
                                       const std::vector<Sim3d>& starts_cam_from_obj) {
  if (!input.mesh || input.mesh->vertices.empty() || !input.camera.Validate().empty()) return {};
  const ActiveTerms active = FindActiveTerms(input);
  if (!active.Any()) return {};
  const std::array<Vec3, 8> corners = BoxCorners(*input.mesh);
  cv::Rect all;
  double separate_px = 0;
  for (const Sim3d& start : starts_cam_from_obj) {
    if (!start.AllFinite() || !(start.scale > 0)) continue;
    const std::optional<cv::Rect2d> box = ProjectedBox(corners, start, input.camera);
    if (!box) continue;
    const cv::Rect region = refine_detail::RefineRegion(*box, input.camera);
    if (region.width < 2 || region.height < 2) continue;
    all = all.area() == 0 ? region : (all | region);
    separate_px += region.area();
  }
  if (all.area() == 0 || all.area() > separate_px) return {};
  return {std::make_shared<const FrameData>(refine_detail::PrepareFrameOver(input, active, all))};
}

RefineResult RefinePose(const RefineInput& input, const Sim3d& start_cam_from_obj,
                        const RefineOptions& options, const PreparedRefineFrame& prepared) {
  if (const std::string error = options.Validate(); !error.empty()) {
    throw OptionsError("RefineOptions: " + error);
  }
  RefineResult result;
  result.cam_from_obj = start_cam_from_obj;
  const auto fail = [&](const char* why) {
    result.message = why;
    return result;
  };
  if (options.iterations == 0) return fail("0 iterations");
  if (!input.mesh || input.mesh->vertices.empty() || input.mesh->faces.empty()) {
    return fail("no mesh");
  }
  if (!input.camera.Validate().empty()) return fail("invalid camera");
  if (!start_cam_from_obj.AllFinite() || !(start_cam_from_obj.scale > 0)) {
    return fail("non-finite start pose");
  }
  const ActiveTerms active = FindActiveTerms(input);
  if (!active.Any()) return fail("no measurement term (no mask, no depth)");

  auto clock = std::chrono::steady_clock::now();
  const SetBuilder builder{&input, &options, &active, BoxCorners(*input.mesh)};
  const std::optional<cv::Rect2d> box =
      ProjectedBox(builder.corners_in_obj, start_cam_from_obj, input.camera);
  if (!box) return fail("object behind the camera");
  const cv::Rect region = refine_detail::RefineRegion(*box, input.camera);
  const bool shared = prepared.data && region.width >= 2 && region.height >= 2 &&
                      (prepared.data->roi & region) == region;
  std::optional<FrameData> own;
  if (!shared) own = refine_detail::PrepareFrameOver(input, active, region);
  const FrameData& frame = shared ? *prepared.data : *own;
  result.ms_prepare = MillisecondsSince(clock);

  Objective objective{&frame, &options, {}, {}, start_cam_from_obj, input.cam_from_obj_temporal};
  objective.scales.huber_sil_px = options.huber_sil_px;
  objective.scales.gate_sil_px = options.gate_sil_px;
  objective.scales.huber_depth_m = options.huber_depth_m;
  objective.scales.huber_p2pl_m = options.huber_p2pl_m;
  objective.scales.gate_depth_m = options.gate_depth_m;
  objective.scales.huber_rgb = options.huber_rgb;
  const double diagonal =
      (builder.corners_in_obj[0] - builder.corners_in_obj[7]).norm() * start_cam_from_obj.scale;
  objective.prior_scales = {options.prior_rotation_rad,
                            std::max(1e-9, options.prior_translation_fraction * diagonal),
                            options.prior_log_scale};

  Sim3d pose = start_cam_from_obj;
  std::optional<Correspondences> first_set;
  double lambda = 1e-3;
  while (result.iterations < options.iterations) {
    clock = std::chrono::steady_clock::now();
    const std::optional<Correspondences> set = BuildCorrespondences(builder, frame, pose);
    result.ms_render += MillisecondsSince(clock);
    ++result.renders;
    if (!set) break;
    if (!first_set) first_set = set;
    clock = std::chrono::steady_clock::now();
    const int steps = std::min(options.steps_per_render, options.iterations - result.iterations);
    const int run = RunLm(objective, *set, steps, &lambda, &pose);
    result.ms_solve += MillisecondsSince(clock);
    result.iterations += run;
    if (run < steps) break;  // damping exhausted: converged
  }
  if (!first_set) return fail("no correspondences at the start pose");
  std::optional<Correspondences> final_set;
  if (pose.AllFinite()) {
    clock = std::chrono::steady_clock::now();
    final_set = BuildCorrespondences(builder, frame, pose);
    result.ms_render += MillisecondsSince(clock);
    ++result.renders;
  }

  Accept(objective, *first_set, final_set, pose, input.cam_from_obj_temporal, &result);
  return result;
}

}  // namespace grcpose
