#include "grcpose/track/tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "grcpose/core/error.h"
#include "grcpose/core/parallel.h"
#include "grcpose/mesh/simplify.h"
#include "grcpose/render/rasterizer.h"
#include "grcpose/track/morphology.h"

namespace grcpose {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Indices of the k largest entries, in descending order (ties: lower index first).
std::vector<int> TopIndices(const std::vector<double>& values, int k) {
  std::vector<int> order(values.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return values[a] > values[b]; });
  if (static_cast<int>(order.size()) > k) order.resize(k);
  return order;
}

const ObjectModel& NonNull(const std::shared_ptr<const ObjectModel>& model) {
  if (!model) throw std::invalid_argument("Tracker: the object model is null");
  return *model;
}

}  // namespace

const char* RefineOutputName(RefineOutput output) {
  switch (output) {
    case RefineOutput::kRefined:
      return "refined";
    case RefineOutput::kFused:
      return "fused";
  }
  return "?";
}

std::string TrackRefineOptions::Validate() const {
  if (const std::string e = refine.Validate(); !e.empty()) return "refine: " + e;
  if (!(min_support_radius_rad >= 0 && std::isfinite(min_support_radius_rad))) {
    return "refine: min_support_radius_rad must be a finite number >= 0";
  }
  if (candidates < 0) return "refine: candidates must be >= 0";
  if (propagated < 0) return "refine: propagated must be >= 0";
  if (max_mesh_faces < 4) return "refine: max_mesh_faces must be >= 4";
  if (!(min_visible_ratio >= 0 && min_visible_ratio <= 1)) {
    return "refine: min_visible_ratio must be in [0, 1]";
  }
  return {};
}

std::string TrackerOptions::Validate() const {
  if (const std::string e = frame.Validate(); !e.empty()) return e;
  if (const std::string e = filter.Validate(); !e.empty()) return e;
  if (const std::string e = motion.Validate(); !e.empty()) return e;
  if (num_propagated < 0) return "num_propagated must be >= 0";
  if (!(lost_confidence >= 0 && lost_confidence <= 1)) return "lost_confidence must be in [0, 1]";
  if (frames_to_reset < 1) return "frames_to_reset must be >= 1";
  if (const std::string e = mask.Validate(); !e.empty()) return e;
  if (const std::string e = occlusion_hint.Validate(); !e.empty()) return e;
  if (coast_frames < 0) return "coast_frames must be >= 0";
  if (!(max_edge_motion_rel >= 0)) return "max_edge_motion_rel must be >= 0";
  if (!(max_velocity_rel >= 0 && max_velocity_rel <= 10)) {
    return "max_velocity_rel must be in [0, 10]";
  }
  if (!(reacquire_confidence >= 0 && reacquire_confidence <= 1)) {
    return "reacquire_confidence must be in [0, 1]";
  }
  if (const std::string e = refine.Validate(); !e.empty()) return e;
  if (const std::string e = pool.Validate(); !e.empty()) return e;
  return {};
}

namespace {

// The frame estimator's options: refinement iterations of 0 turn its mode refinement off too.
FrameEstimatorOptions EstimatorOptions(const TrackerOptions& options) {
  FrameEstimatorOptions frame = options.frame;
  if (options.refine.refine.iterations <= 0) frame.refine_modes = 0;
  return frame;
}

// How far the refinements may trust the frame's mask: given, predicted and found reliable (or
// found by the search, when trusted), or not.
MaskTrust MaskTrustOf(const StepResult& result, bool trust_searched) {
  if (result.mask_source == MaskSource::kGiven) return MaskTrust::kGiven;
  const bool trusted = (result.mask_source == MaskSource::kPredicted && result.mask_reliable) ||
                       (result.mask_source == MaskSource::kSearched && trust_searched);
  return trusted ? MaskTrust::kPredicted : MaskTrust::kUntrusted;
}

}  // namespace

Tracker::Tracker(std::shared_ptr<const ObjectModel> model, const TrackerOptions& options)
    : Tracker(options, NonNull(model).object(), model->bank(), model->extractor()) {
  model_ = std::move(model);
}

Tracker::Tracker(const TrackerOptions& options, const OnboardedObject& object,
                 const TemplateBank& bank, const DescriptorExtractor& extractor)
    : options_(options),
      object_(object),
      bank_(bank),
      extractor_(extractor),
      estimator_(EstimatorOptions(options), object, bank),
      filter_(options.filter),
      memory_([&] {
        SurfaceMemoryOptions m = options.memory;
        m.feature_dim = extractor.Dim();
        return m;
      }()),
      mask_predictor_(options.mask) {
  if (const std::string e = options_.Validate(); !e.empty()) throw OptionsError(e);
  // Memory slots: a farthest-point subset of the surface samples (64 canonical slots).
  const int num_slots = std::min<int>(memory_.num_slots(), static_cast<int>(object.samples.size()));
  memory_slots_ = FarthestPointSubsample(object.samples.points, num_slots);
  std::vector<int> slot_of_point(object.samples.size(), -1);
  for (size_t a = 0; a < memory_slots_.size(); ++a)
    slot_of_point[memory_slots_[a]] = static_cast<int>(a);
  if (options_.use_memory) estimator_.SetMemorySlots(slot_of_point);
  memory_.Initialize(0);
  if (options_.refine.refine.iterations > 0) {
    refine_mesh_ = SimplifyForRendering(object.mesh, options_.refine.max_mesh_faces);
    refine_mesh_closed_ = IsClosedOutwardSurface(refine_mesh_);
  }
}

RefineResult Tracker::RefineAgainst(const FrameInput& frame, const cv::Mat& mask, bool mask_usable,
                                    const Sim3d& start,
                                    const std::optional<Sim3d>& temporal) const {
  if (options_.refine.refine.iterations <= 0 || refine_mesh_.faces.empty() ||
      (frame.depth_kind == DepthKind::kProxy && !options_.refine.with_proxy_depth)) {
    RefineResult unchanged;
    unchanged.cam_from_obj = start;
    unchanged.message = "refinement is off (for this lane)";
    return unchanged;
  }
  RefineInput in;
  in.camera = frame.camera;
  if (mask_usable) {
    in.mask = mask;
    in.occluded = frame.occluded;
  }
  const bool measured = frame.depth_kind == DepthKind::kMeasured && !frame.depth.empty();
  if (measured) in.depth = frame.depth;
  if (options_.refine.use_color) in.bgr = frame.bgr;
  in.mesh = &refine_mesh_;
  in.cam_from_obj_temporal = temporal;
  RefineOptions ro = options_.refine.refine;
  ro.estimate_scale = !options_.frame.metric_scale && measured;
  ro.closed_surface = refine_mesh_closed_;
  return RefinePose(in, start, ro);
}

void Tracker::ResetPosterior() {
  filter_.Reset();
  memory_.Reset();
  prev_candidates_.clear();
  prev_log_q_.clear();
  low_confidence_frames_ = 0;
  pool_state_ = PoolScheduleState{};
}

void Tracker::SetNumThreads(int num_threads) {
  options_.frame.num_threads = std::max(1, num_threads);
  estimator_.SetNumThreads(options_.frame.num_threads);
}

void Tracker::Reset() {
  ResetPosterior();
  previous_ = Previous{};
  last_seen_map_confidence_ = 0;
  frames_unseen_ = 0;
  last_seen_world_translation_.reset();
  world_velocity_.setZero();
}

std::vector<Sim3d> Tracker::Propagate(const Sim3d& world_motion,
                                      const Sim3d& cam_from_world) const {
  std::vector<Sim3d> cam_from_obj;
  if (prev_candidates_.empty() || prev_log_q_.size() != prev_candidates_.size())
    return cam_from_obj;
  for (const int i : TopIndices(prev_log_q_, options_.num_propagated)) {
    cam_from_obj.push_back(cam_from_world * (world_motion * prev_candidates_[i].world_from_obj));
  }
  return cam_from_obj;
}

std::vector<PoseCandidate> Tracker::PropagatedCandidates(const std::vector<Sim3d>& cam_from_obj,
                                                         const Sim3d& cam_from_world) {
  std::vector<PoseCandidate> candidates;
  for (const Sim3d& p : cam_from_obj) {
    PoseCandidate c;
    c.cam_from_obj = p;
    c.world_from_obj = cam_from_world.Inverse() * p;
    c.source = CandidateSource::kPropagated;
    candidates.push_back(c);
  }
  return candidates;
}

void Tracker::TransportMemory(int num_candidates) {
  if (filter_.LastTransportOpen() && memory_.num_candidates() > 0 &&
      filter_.LastTransportWeights().cols() == memory_.num_candidates()) {
    memory_.Transport(filter_.LastTransportWeights(), num_candidates);
  } else {
    memory_.Initialize(num_candidates);
  }
}

RelativeMotionInput Tracker::MotionInput(const FrameInput& frame, const cv::Mat& gray,
                                         const cv::Mat& cur_mask) const {
  RelativeMotionInput in;
  in.prev_image = previous_.gray;
  in.cur_image = gray;
  in.prev_mask = previous_.mask;
  in.cur_mask = cur_mask;
  in.prev_camera = previous_.camera;
  in.cur_camera = frame.camera;
  in.prev_cam_from_world = previous_.cam_from_world;
  in.cur_cam_from_world = frame.cam_from_world;
  in.prev_depth = previous_.depth;
  in.cur_depth = frame.depth;
  in.prev_lift_depth = previous_.lift_depth;
  in.object_diameter_m = object_.diameter_m * scale_estimate_.value_or(1.0);
  in.frame_index = static_cast<uint64_t>(frame.frame_index);
  return in;
}

RelativeMotionReport Tracker::EstimateMotion(const FrameInput& frame, const cv::Mat& gray,
                                             const cv::Mat& cur_mask,
                                             bool cur_mask_is_region) const {
  if (!previous_.valid) return {};
  RelativeMotionInput input = MotionInput(frame, gray, cur_mask);
  input.cur_mask_is_region = cur_mask_is_region;
  RelativeMotionReport report = EstimateRelativeMotion(input, options_.motion);
  if (!report.edge.Valid() || !last_pose_ || options_.max_edge_motion_rel <= 0) return report;
  // An edge that moves the object by more than max_edge_motion_rel diameters in one frame is a
  // wrong fit (tracks on an occluder, a lift at a wrong estimate), not a motion.
  const double moved_rel =
      MotionDisplacementRel(report.Motion(), previous_.cam_from_world.Inverse() * *last_pose_,
                            object_.diameter_m * last_pose_->scale);
  if (moved_rel > options_.max_edge_motion_rel) {
    report.message = "implausible motion: the object would move " + std::to_string(moved_rel) +
                     " diameters in one frame";
    report.edge = MotionEdge{};
  }
  return report;
}

cv::Mat Tracker::MotionRegion(const FrameInput& frame) const {
  if (!last_pose_ || !previous_.valid) return cv::Mat::zeros(frame.bgr.size(), CV_8U);
  const Sim3d unmoved = frame.cam_from_world * previous_.cam_from_world.Inverse() * *last_pose_;
  cv::Mat region = RenderMesh(estimator_.render_mesh(), unmoved, frame.camera, kRenderMask).mask;
  if (cv::countNonZero(region) == 0) return region;
  const cv::Rect box = cv::boundingRect(region);
  const int radius = std::max(8, static_cast<int>(0.25 * std::max(box.width, box.height)));
  return DilateByEllipse(region, radius);
}

// The previous frame's mask, when it was given or reliably predicted, moved in the image as the
// predicted pose moves the object's centre from the previous frame (shift, and scale by the
// depth ratio about the mask's centroid): a shape prior that follows the image, not the pose.
cv::Mat Tracker::MovedPreviousMask(const FrameInput& frame, const Sim3d& cam_from_obj) const {
  if (unsupported_mask_frames_ > 0 || !last_pose_ || previous_.mask.empty()) return {};
  const cv::Moments m = cv::moments(previous_.mask, true);
  if (m.m00 < options_.frame.observation.min_mask_pixels) return {};
  const auto before = previous_.camera.Project(last_pose_->translation);
  const auto after = frame.camera.Project(cam_from_obj.translation);
  if (!before || !after) return {};
  const double scale =
      std::clamp(last_pose_->translation.z() / cam_from_obj.translation.z(), 0.5, 2.0);
  const double cx = m.m10 / m.m00, cy = m.m01 / m.m00;
  const Vec2 shift = *after - *before;
  const cv::Matx23d warp(scale, 0, cx + shift.x() - scale * cx, 0, scale,
                         cy + shift.y() - scale * cy);
  cv::Mat moved;
  cv::warpAffine(previous_.mask, moved, warp, frame.bgr.size(), cv::INTER_NEAREST,
                 cv::BORDER_CONSTANT, 0);
  return moved;
}

MaskPrediction Tracker::PredictMask(const FrameInput& frame,
                                    const RelativeMotionReport& motion) const {
  const double diameter = object_.diameter_m * scale_estimate_.value_or(1.0);
  if (!last_pose_ || !previous_.valid) return mask_predictor_.Predict(frame, {}, diameter);
  const Sim3d world_from_obj = previous_.cam_from_world.Inverse() * *last_pose_;
  // Right after a searched mask, an unsupported prediction is searched for again at once.
  const int unsupported =
      last_mask_searched_ && options_.mask.search_after_search
          ? std::max(unsupported_mask_frames_, options_.mask.search_after_frames)
          : unsupported_mask_frames_;
  const bool with_colour = options_.mask.rendered_colour_match > 0 &&
                           frame.depth_kind != DepthKind::kMeasured &&
                           estimator_.render_mesh().HasAppearance();
  auto predict_at = [&](const Sim3d& world_motion) {
    const Sim3d cam_from_obj = frame.cam_from_world * (world_motion * world_from_obj);
    const RenderBuffers rendered = RenderMesh(estimator_.render_mesh(), cam_from_obj, frame.camera,
                                              kRenderDepth | (with_colour ? kRenderColor : 0u));
    return mask_predictor_.Predict(frame, rendered.depth, diameter, unsupported,
                                   MovedPreviousMask(frame, cam_from_obj), rendered.color);
  };
  if (!motion.edge.Valid()) return predict_at(Sim3d::Identity());
  // A motion edge fitted on a poor previous mask can carry the prediction off the object: an
  // unsupported prediction is also tried without the motion, and the better supported is kept.
  MaskPrediction moved = predict_at(motion.Motion());
  if (moved.reliable) return moved;
  MaskPrediction unmoved = predict_at(Sim3d::Identity());
  return unmoved.support > moved.support ? unmoved : moved;
}

bool Tracker::PredictMissingMask(StepFrame& state, StepResult& result) const {
  auto t0 = Clock::now();
  FrameInput& frame = state.frame;
  bool motion_done = false;
  if (frame.mask.empty() && options_.predict_missing_masks) {
    result.motion =
        EstimateMotion(frame, state.gray, MotionRegion(frame), /*cur_mask_is_region=*/true);
    result.ms_motion = MsSince(t0);
    t0 = Clock::now();
    const MaskPrediction prediction = PredictMask(frame, result.motion);
    frame.mask = prediction.mask;
    result.mask_source = prediction.source;
    result.mask_reliable = prediction.reliable;
    result.mask_support = prediction.support;
    motion_done = true;
  } else if (frame.mask.empty()) {
    result.mask_source = MaskSource::kNone;
  }
  result.ms_mask = MsSince(t0);
  return motion_done;
}

Tracker::StepFrame Tracker::ObserveFrame(const FrameInput& input, StepResult& result) const {
  StepFrame state;
  state.frame = input;
  cv::cvtColor(input.bgr, state.gray, cv::COLOR_BGR2GRAY);
  // A frame without a mask gets one predicted from the posterior, after its motion (estimated
  // inside the region where the object can be).
  const bool motion_done = PredictMissingMask(state, result);
  const FrameInput& frame = state.frame;

  auto t0 = Clock::now();
  state.descriptors = extractor_.Extract(frame.bgr, frame.mask, frame.frame_index);
  result.ms_descriptors = MsSince(t0);
  state.mask =
      frame.mask.empty() ? cv::Mat::zeros(state.gray.size(), CV_8U) : cv::Mat(frame.mask > 0);
  state.mask_visible = cv::countNonZero(state.mask) >= options_.frame.observation.min_mask_pixels;

  // Relative motion dG_{t-1 -> t} from scene alignment.
  t0 = Clock::now();
  if (!motion_done) {
    result.motion = EstimateMotion(frame, state.gray, state.mask);
    result.ms_motion = MsSince(t0);
  }
  state.motion = result.motion.edge.Valid() ? result.motion.Motion() : Sim3d::Identity();
  if (!result.motion.edge.Valid() && options_.centroid_motion_fallback && previous_.valid &&
      last_pose_) {
    const std::optional<Sim3d> centroid =
        EstimateCentroidMotion(MotionInput(frame, state.gray, state.mask), *last_pose_,
                               options_.frame.observation.min_mask_pixels);
    if (centroid) {
      state.motion = *centroid;
      state.centroid_motion = true;
    }
  }

  if (!result.motion.edge.Valid() && !state.centroid_motion) {
    if (const std::optional<Sim3d> coast = CoastingMotion(state)) {
      state.motion = *coast;
      result.coasting = true;
    }
  }
  if (frame.occluded.empty()) {
    const OcclusionHintMask hint = PredictOcclusion(state, result.mask_source);
    state.frame.occluded = hint.hidden;
    result.occlusion_hint = !hint.empty();
    // Where the object reappears after unseen frames, H_prop follows the placement that holds
    // its mask; coasting alone may have left it far from it.
    if (!hint.empty() && hint.shift_px != cv::Point(0, 0) && options_.occlusion_hint.move_track) {
      state.motion = ShiftedInImage(frame, state.motion, hint.shift_px);
      result.hint_shift_px = hint.shift_px;
    }
  }

  // The mask enters the refinement when it is given, a reliable prediction or (when trusted) a
  // searched mask of a visible object.
  const bool refine_on = options_.refine.Enabled() && (frame.depth_kind != DepthKind::kProxy ||
                                                       options_.refine.with_proxy_depth);
  state.mask_trust = MaskTrustOf(result, options_.trust_searched_masks);
  state.mask_usable = refine_on && state.mask_visible && state.mask_trust != MaskTrust::kUntrusted;
  state.can_refine = state.mask_usable || (refine_on && frame.depth_kind == DepthKind::kMeasured);
  result.refine_mask_usable = state.mask_usable;
  return state;
}

std::optional<Sim3d> Tracker::CoastingMotion(const StepFrame& state) const {
  if (options_.coast_frames <= 0 || !previous_.valid || !last_pose_ ||
      !last_seen_world_translation_ || frames_unseen_ >= options_.coast_frames ||
      (state.mask_visible && frames_unseen_ == 0)) {
    return std::nullopt;
  }
  Sim3d motion = Sim3d::Identity();
  motion.translation = world_velocity_;
  return motion;
}

void Tracker::UpdateVelocity(const FrameInput& frame, const StepResult& result) {
  if (!result.visible || !result.has_pose) return;
  const Vec3 world_translation = (frame.cam_from_world.Inverse() * result.cam_from_obj).translation;
  if (last_seen_world_translation_ && frames_unseen_ == 0 && !result.reset) {
    Vec3 step = world_translation - *last_seen_world_translation_;
    if (frame.depth_kind != DepthKind::kMeasured) {
      // Without measured depth the distance along the line of sight is the least certain part
      // of a pose (a partial mask reads as a farther object): it is not extrapolated.
      const Sim3d world_from_cam = frame.cam_from_world.Inverse();
      const Vec3 sight = (world_translation - world_from_cam.translation).normalized();
      if (sight.allFinite()) step -= sight * sight.dot(step);
    }
    const double max_step =
        options_.max_velocity_rel * object_.diameter_m * result.cam_from_obj.scale;
    if (step.norm() > max_step) step *= max_step / step.norm();
    world_velocity_ = 0.5 * world_velocity_ + 0.5 * step;
  } else {
    world_velocity_.setZero();
  }
  last_seen_world_translation_ = world_translation;
}

OcclusionHintMask Tracker::PredictOcclusion(const StepFrame& state, MaskSource mask_source) const {
  const FrameInput& frame = state.frame;
  const bool mask_read =
      mask_source == MaskSource::kGiven || options_.occlusion_hint.on_predicted_masks;
  if (!options_.occlusion_hint.enabled || !mask_read || frame.depth_kind == DepthKind::kMeasured ||
      !last_pose_ || !previous_.valid ||
      last_seen_map_confidence_ < options_.occlusion_hint.min_confidence || !state.mask_visible) {
    return {};
  }
  const auto silhouette_at = [&](const Sim3d& world_motion) {
    return RenderMesh(estimator_.render_mesh(), LastPoseMoved(frame, world_motion), frame.camera,
                      kRenderMask)
        .mask;
  };
  cv::Mat silhouette = silhouette_at(state.motion);
  // The centroid motion follows the visible part: the object may as well not have moved.
  if (state.centroid_motion) silhouette |= silhouette_at(Sim3d::Identity());
  // After frames without the object its motion is unknown: the silhouette may move to hold
  // the mask.
  return OcclusionHint(state.mask, silhouette, options_.occlusion_hint, frames_unseen_);
}

// Stage 3: each leading H_prop hypothesis follows the new frame by its own refinement.
void Tracker::RefinePropagated(const StepFrame& state, std::vector<Sim3d>& propagated,
                               StepResult& result) const {
  if (!state.can_refine || options_.refine.propagated <= 0 || propagated.empty()) return;
  const auto t0 = Clock::now();
  const int n = std::min<int>(options_.refine.propagated, static_cast<int>(propagated.size()));
  std::vector<RefineResult> refined(n);
  ParallelFor(n, options_.frame.num_threads, [&](int i) {
    refined[i] =
        RefineAgainst(state.frame, state.mask, state.mask_usable, propagated[i], std::nullopt);
  });
  for (int i = 0; i < n; ++i) {
    ++result.refine.propagated_refined;
    if (!refined[i].accepted || !refined[i].cam_from_obj.AllFinite()) continue;
    ++result.refine.propagated_accepted;
    propagated[i] = refined[i].cam_from_obj;
  }
  result.ms_refine += MsSince(t0);
}

Eigen::MatrixXf Tracker::MemoryRows() const {
  Eigen::MatrixXf memory_rows;
  if (!options_.use_memory || memory_.num_candidates() <= 0 || prev_log_q_.empty()) {
    return memory_rows;
  }
  memory_rows =
      Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(object_.samples.size()), extractor_.Dim());
  for (int h = 0; h < memory_.num_candidates() && h < static_cast<int>(prev_log_q_.size()); ++h) {
    const float q = static_cast<float>(std::exp(prev_log_q_[h]));
    if (q < 1e-4f) continue;
    const auto m = memory_.Memory(h);
    for (size_t a = 0; a < memory_slots_.size(); ++a) {
      memory_rows.row(memory_slots_[a]) += q * m.row(static_cast<Eigen::Index>(a));
    }
  }
  return memory_rows;
}

Tracker::StepCandidates Tracker::CandidatesOf(const FrameEstimate& estimate,
                                              const std::vector<Sim3d>& propagated,
                                              const Sim3d& cam_from_world) {
  StepCandidates out;
  out.candidates = estimate.candidates;
  if (!out.candidates.empty()) {
    for (const CandidateResiduals& r : estimate.residuals)
      out.confidences.push_back(EmissionConfidence(r));
    out.observability = std::clamp(estimate.residuals[estimate.best].visible_ratio, 0.05, 1.0);
  } else {
    out.candidates = PropagatedCandidates(propagated, cam_from_world);
    out.confidences.assign(out.candidates.size(), 0.0);
  }
  return out;
}

bool Tracker::RowMaskUsable(const FrameEstimate& estimate, int row) const {
  return row < 0 || row >= static_cast<int>(estimate.residuals.size()) ||
         estimate.residuals[row].visible_ratio >= options_.refine.min_visible_ratio;
}

// Stage 2: the rows of highest emission are refined before the filter.
void Tracker::RefineCandidates(const StepFrame& state, const FrameEstimate& estimate,
                               StepCandidates& h_t, StepResult& result) const {
  if (!state.can_refine || !estimate.visible || options_.refine.candidates <= 0 ||
      h_t.confidences.empty()) {
    return;
  }
  const auto t0 = Clock::now();
  const FrameInput& frame = state.frame;
  std::vector<PoseCandidate>& candidates = h_t.candidates;
  const std::vector<int> rows = TopIndices(h_t.confidences, options_.refine.candidates);
  std::vector<RefineResult> refined(rows.size());
  ParallelFor(static_cast<int>(rows.size()), options_.frame.num_threads, [&](int i) {
    refined[i] =
        RefineAgainst(frame, state.mask, state.mask_usable && RowMaskUsable(estimate, rows[i]),
                      candidates[rows[i]].cam_from_obj, std::nullopt);
  });
  for (size_t i = 0; i < rows.size(); ++i) {
    ++result.refine.candidates_refined;
    if (!refined[i].accepted || !refined[i].cam_from_obj.AllFinite()) continue;
    ++result.refine.candidates_accepted;
    candidates[rows[i]].cam_from_obj = refined[i].cam_from_obj;
    candidates[rows[i]].world_from_obj = frame.cam_from_world.Inverse() * refined[i].cam_from_obj;
  }
  result.ms_refine += MsSince(t0);
}

// Lines 16-18: G^par = the MAP row, G^upd its refinement, released when l_meas did not
// increase as the refined pose (refine.output = refined) or fused inside the trust region
// (eqs. 8 / A6). With feed_back it replaces the MAP row of H_prop and of the stored bank.
void Tracker::RefineMap(const StepFrame& state, const FrameEstimate& estimate,
                        const std::vector<double>& log_q, StepCandidates& h_t, FrameSlice& slice,
                        StepResult& result) const {
  if (!state.can_refine || !estimate.visible || !options_.refine.map || log_q.empty()) return;
  const auto t0 = Clock::now();
  const FrameInput& frame = state.frame;
  std::vector<PoseCandidate>& candidates = h_t.candidates;
  const int map = MapIndex(log_q);
  const Sim3d parent = candidates[map].cam_from_obj;
  std::optional<Sim3d> temporal;
  if (result.motion.edge.Valid() && last_pose_ && previous_.valid) {
    temporal = LastPoseMoved(frame, state.motion);
  }
  const bool map_mask_usable = state.mask_usable && RowMaskUsable(estimate, map);
  result.refine_mask_usable = map_mask_usable;
  RefineResult r;
  if (map_mask_usable || frame.depth_kind == DepthKind::kMeasured) {
    r = RefineAgainst(frame, state.mask, map_mask_usable, parent, temporal);
  } else {
    r.cam_from_obj = parent;
    r.message = "no usable mask (min_visible_ratio) and no measured depth";
  }
  RefineDiagnostics& d = result.refine;
  d.ran = true;
  d.loss_before = r.loss_before;
  d.loss_after = r.loss_after;
  d.iterations = r.iterations;
  d.renders = r.renders;
  d.accepted = r.accepted && r.cam_from_obj.AllFinite();
  d.message = r.message;
  const Sim3d released = ReleaseRefined(candidates, log_q, r.cam_from_obj, d);
  if (options_.refine.feed_back) {
    candidates[map].cam_from_obj = released;
    candidates[map].world_from_obj = frame.cam_from_world.Inverse() * released;
    slice.world_from_obj[map] = candidates[map].world_from_obj;
  }
  result.cam_from_obj = released;
  result.ms_refine += MsSince(t0);
}

// The Outlet of line 17: eta_t over the posterior's candidates, iota_t from its mass and
// entropy; the refined pose or its trust-region fusion with the MAP row (d.accepted), else
// the MAP row.
Sim3d Tracker::ReleaseRefined(const std::vector<PoseCandidate>& candidates,
                              const std::vector<double>& log_q, const Sim3d& refined,
                              RefineDiagnostics& d) const {
  const int map = MapIndex(log_q);
  const Sim3d parent = candidates[map].cam_from_obj;
  std::vector<Mat3> rotations;
  std::vector<double> weights;
  for (size_t h = 0; h < candidates.size(); ++h) {
    rotations.push_back(candidates[h].cam_from_obj.rotation);
    weights.push_back(std::exp(log_q[h]));
  }
  d.support_radius_rad = SupportRadius(rotations, weights, parent.rotation);
  const double log_k = std::log(static_cast<double>(candidates.size()));
  const double entropy = std::log(std::max(1.0, EffectiveSupport(log_q)));
  d.fusion_confidence = FusionConfidence(std::exp(log_q[map]), log_k > 0 ? entropy / log_k : 0.0);
  FusionOptions fusion;
  fusion.confidence = d.fusion_confidence;
  fusion.min_support_radius_rad = options_.refine.min_support_radius_rad;
  Sim3d released = parent;
  if (d.accepted) {
    d.fusion_weight =
        RotationFusionWeight(parent.rotation, refined.rotation, d.support_radius_rad, fusion);
    released = options_.refine.output == RefineOutput::kFused
                   ? FuseRotationTrustRegion(parent, refined, d.support_radius_rad, fusion)
                   : refined;
  }
  if (!released.AllFinite()) released = parent;
  d.rotation_change_rad = RotationDistance(released, parent);
  d.translation_change_m = TranslationDistance(released, parent);
  d.scale_change = parent.scale > 0 ? released.scale / parent.scale : 1.0;
  return released;
}

// Posterior-gated surface memory (eq. 5). Each candidate's memory row is updated from its own
// tokens only, so the result does not depend on the number of workers.
void Tracker::UpdateMemory(const FrameEstimate& estimate, const StepCandidates& h_t,
                           const std::vector<double>& log_q) {
  if (!options_.use_memory || log_q.empty()) return;
  const int k = static_cast<int>(h_t.candidates.size());
  TransportMemory(k);
  const int rows = std::min(k, static_cast<int>(estimate.correspondences.size()));
  ParallelFor(rows, options_.frame.num_threads, [&](int h) {
    const SoftCorrespondences& corr = estimate.correspondences[h];
    if (corr.token_slot.empty()) return;
    const SlotObservation obs = AggregateSlotObservation(corr.token_descriptors, corr.token_weight,
                                                         corr.token_slot, memory_.num_slots());
    memory_.Update(h, obs, h_t.observability, false);
  });
}

// Line 16: h_t^* = argmax q_t; the released pose, its confidence, and the posterior the next
// frame propagates.
void Tracker::ReleaseMap(const FrameEstimate& estimate, const StepCandidates& h_t,
                         const std::vector<double>& log_q, StepResult& result) {
  if (!log_q.empty()) {
    const int map = MapIndex(log_q);
    result.has_pose = true;
    if (!result.refine.ran) result.cam_from_obj = h_t.candidates[map].cam_from_obj;
    result.posterior_mass = std::exp(log_q[map]);
    result.effective_support = EffectiveSupport(log_q);
    result.mode_mass = ModeMass(h_t.candidates, log_q, map);
    result.map_emission_confidence = h_t.confidences[map];
    // Confidence: the MAP row's absolute agreement, tempered by how concentrated the posterior is.
    result.confidence = h_t.confidences[map] * std::sqrt(result.posterior_mass);
    if (!estimate.visible) result.confidence = std::min(0.05, 0.5 * last_confidence_);
    if (estimate.best >= 0) {
      result.framewise_cam_from_obj = estimate.candidates[estimate.best].cam_from_obj;
      result.framewise_confidence = estimate.confidence;
    } else {
      result.framewise_cam_from_obj = result.cam_from_obj;
      result.framewise_confidence = result.confidence;
    }
    if (!options_.frame.metric_scale) scale_estimate_ = result.cam_from_obj.scale;
    last_pose_ = result.cam_from_obj;
    prev_candidates_ = h_t.candidates;
    prev_log_q_ = log_q;
  } else if (last_pose_) {
    // Never seen in this stretch: keep the last pose with low confidence.
    result.has_pose = true;
    result.cam_from_obj = *last_pose_;
    result.framewise_cam_from_obj = *last_pose_;
    result.confidence = result.framewise_confidence = std::min(0.05, 0.5 * last_confidence_);
  }
  last_confidence_ = result.confidence;
}

// Loss handling: a run of low-confidence visible frames resets the posterior and memory.
void Tracker::HandleLoss(bool visible, StepResult& result) {
  if (visible && result.confidence < options_.lost_confidence) {
    if (++low_confidence_frames_ >= options_.frames_to_reset) {
      ResetPosterior();
      result.reset = true;
    }
  } else {
    low_confidence_frames_ = 0;
  }
}

// The colour model learns from given masks and from reliable predictions of visible frames.
void Tracker::LearnMaskColours(const StepFrame& state, const StepResult& result) {
  // A searched mask counts as supported once the pose estimated from it explains it well: the
  // object is re-acquired and the next frame's mask follows it (the searched mask moved).
  const bool reacquired = result.mask_source == MaskSource::kSearched &&
                          result.map_emission_confidence >= options_.reacquire_confidence;
  unsupported_mask_frames_ =
      result.visible && (result.mask_reliable || reacquired) ? 0 : unsupported_mask_frames_ + 1;
  last_mask_searched_ = result.mask_source == MaskSource::kSearched && result.visible;
  if (options_.predict_missing_masks &&
      (result.mask_source == MaskSource::kGiven ||
       (result.mask_source == MaskSource::kPredicted && result.mask_reliable && result.visible))) {
    mask_predictor_.Observe(state.frame, state.mask, result.mask_source == MaskSource::kGiven);
  }
}

// Keep only what the next frame's motion estimate needs.
void Tracker::KeepPrevious(const StepFrame& state, const StepResult& result) {
  const FrameInput& frame = state.frame;
  previous_.gray = state.gray;
  previous_.mask = state.mask;
  // A copy: the caller's depth may be a view of memory it frees after the step (Python arrays).
  previous_.depth = frame.depth.clone();
  previous_.camera = frame.camera;
  previous_.cam_from_world = frame.cam_from_world;
  previous_.lift_depth.release();
  if (frame.depth.empty() && result.has_pose) {
    previous_.lift_depth =
        RenderMesh(object_.mesh, result.cam_from_obj, frame.camera, kRenderDepth).depth;
  }
  previous_.valid = true;
}

Sim3d Tracker::LastPoseMoved(const FrameInput& frame, const Sim3d& world_motion) const {
  return frame.cam_from_world * (world_motion * (previous_.cam_from_world.Inverse() * *last_pose_));
}

Sim3d Tracker::ShiftedInImage(const FrameInput& frame, const Sim3d& world_motion,
                              const cv::Point& shift_px) const {
  const Vec3 centre_in_cam = LastPoseMoved(frame, world_motion).translation;
  const std::optional<Vec2> uv = frame.camera.Project(centre_in_cam);
  if (!uv) return world_motion;
  const Vec3 moved_in_cam =
      frame.camera.Unproject(*uv + Vec2(shift_px.x, shift_px.y), centre_in_cam.z());
  const Sim3d world_from_cam = frame.cam_from_world.Inverse();
  Sim3d shifted = world_motion;
  shifted.translation += world_from_cam * moved_in_cam - world_from_cam * centre_in_cam;
  return shifted;
}

FrameEstimate Tracker::EstimateFrame(const StepFrame& state, const std::vector<Sim3d>& propagated,
                                     StepResult& result) const {
  const auto t0 = Clock::now();
  const FrameInput& frame = state.frame;
  const Eigen::MatrixXf memory = MemoryRows();
  result.pool = propagated.empty() || !last_pose_ || !previous_.valid
                    ? PoolKind::kFull
                    : ChoosePool(options_.pool, pool_state_, result.motion.edge.Valid());
  // Mode refinement against a given, reliably predicted or searched mask only (measured on medium 7
  // / hard 11 with the first mask only: AR 86.2 / 49.3; every predicted mask: 84.9 / 45.2; given
  // masks only: 87.7 / 43.8).
  FrameEstimate estimate = estimator_.Estimate(
      frame, state.descriptors, propagated, scale_estimate_, memory, result.pool, state.mask_trust);
  if (result.pool == PoolKind::kReduced) {
    // The prediction: the last output moved by dG.
    const Sim3d predicted = LastPoseMoved(frame, state.motion);
    const bool agrees =
        estimate.visible && estimate.best >= 0 &&
        ReducedPoolAgrees(options_.pool, predicted, estimate.candidates[estimate.best].cam_from_obj,
                          object_.diameter_m * predicted.scale, estimate.confidence);
    if (!agrees) {
      result.pool = PoolKind::kFull;
      result.pool_fallback = true;
      estimate = estimator_.Estimate(frame, state.descriptors, propagated, scale_estimate_, memory,
                                     PoolKind::kFull, state.mask_trust);
    }
  }
  result.ms_frame = MsSince(t0);
  return estimate;
}

double Tracker::ModeMass(const std::vector<PoseCandidate>& candidates,
                         const std::vector<double>& log_q, int map) const {
  const Sim3d& at = candidates[map].cam_from_obj;
  const double radius_m = options_.frame.nms_translation_rel * object_.diameter_m * at.scale;
  double mass = 0;
  for (size_t h = 0; h < candidates.size(); ++h) {
    const Sim3d& p = candidates[h].cam_from_obj;
    if (RotationDistance(p, at) <= options_.frame.nms_rotation_rad &&
        TranslationDistance(p, at) <= radius_m) {
      mass += std::exp(log_q[h]);
    }
  }
  return std::min(mass, 1.0);
}

void Tracker::UpdatePoolState(const StepResult& result) {
  PoolScheduleState& s = pool_state_;
  s.has_previous = true;
  s.last_reset = result.reset;
  s.last_visible = result.visible;
  s.frames_since_full = result.pool == PoolKind::kFull ? 0 : s.frames_since_full + 1;
  s.last_mode_mass = result.mode_mass;
  s.previous_confidence = s.last_confidence;
  s.last_confidence = result.map_emission_confidence;
}

// One causal step, as Algorithm 1 for frame t (line numbers there), with the refinement
// stages 3, 2 and 1 of section 3.4 where they act.
StepResult Tracker::Step(const FrameInput& input) {
  const auto t_start = Clock::now();
  if (const std::string e = ValidateFrame(input); !e.empty()) {
    throw InputError("frame " + std::to_string(input.frame_index), e);
  }
  StepResult result;
  result.frame_index = input.frame_index;
  // Line 1: I_t, M_t (predicted when missing), f^s_t, and dG_{t-1 -> t}.
  const StepFrame state = ObserveFrame(input, result);
  const FrameInput& frame = state.frame;
  const double diameter_prev = object_.diameter_m * scale_estimate_.value_or(1.0);
  // Line 9: H_prop, the previous high-posterior candidates moved by dG.
  std::vector<Sim3d> propagated = Propagate(state.motion, frame.cam_from_world);
  if (state.centroid_motion && !propagated.empty()) {
    // The centroid shift may come from an occluder covering part of the object, not from motion.
    propagated.push_back(Propagate(Sim3d::Identity(), frame.cam_from_world).front());
  }
  RefinePropagated(state, propagated, result);
  // Lines 4-10: H_retr, H_2D3D, H_3D3D, the pool, matcher, solver and emission e_t(h).
  const FrameEstimate estimate = EstimateFrame(state, propagated, result);
  result.diagnostics = estimate.diagnostics;
  result.visible = estimate.visible;
  StepCandidates h_t = CandidatesOf(estimate, propagated, frame.cam_from_world);
  result.num_candidates = static_cast<int>(h_t.candidates.size());
  RefineCandidates(state, estimate, h_t, result);
  // Line 14: log q_t, the temporal Bayesian filter (eq. 7 / A4).
  auto t0 = Clock::now();
  const double diameter =
      estimate.metric_diameter_m > 0 ? estimate.metric_diameter_m : diameter_prev;
  FrameSlice slice =
      MakeFrameSlice(h_t.candidates, result.motion.edge, h_t.observability, diameter);
  const std::vector<double> log_q = filter_.Step(slice);
  result.ms_filter = MsSince(t0);
  // Lines 16-18: the MAP row, refined and released.
  if (!log_q.empty()) result.unrefined_cam_from_obj = h_t.candidates[MapIndex(log_q)].cam_from_obj;
  RefineMap(state, estimate, log_q, h_t, slice, result);
  t0 = Clock::now();
  UpdateMemory(estimate, h_t, log_q);
  result.ms_memory = MsSince(t0);
  // Line 10: Store, the frame's slice of the candidate bank for Finish().
  bank_rows_.Add(slice);
  frame_cam_from_world_.push_back(frame.cam_from_world);
  frame_confidences_.push_back(h_t.confidences);
  ReleaseMap(estimate, h_t, log_q, result);
  HandleLoss(estimate.visible, result);
  UpdatePoolState(result);
  if (result.visible) last_seen_map_confidence_ = result.map_emission_confidence;
  UpdateVelocity(frame, result);
  frames_unseen_ = result.visible ? 0 : frames_unseen_ + 1;
  LearnMaskColours(state, result);
  KeepPrevious(state, result);
  result.seconds = std::chrono::duration<double>(Clock::now() - t_start).count();
  steps_.push_back(result);
  result.mask = state.mask;  // returned, not kept: Finish() needs no images
  return result;
}

StepResult Tracker::SkipFrame(int frame_index, const std::optional<Sim3d>& cam_from_world) {
  const auto t_start = Clock::now();
  StepResult result;
  result.frame_index = frame_index;
  result.skipped = true;
  result.mask_source = MaskSource::kNone;
  result.mask_reliable = false;
  result.mask_support = 0;
  const Sim3d frame_cam_from_world =
      cam_from_world.value_or(previous_.valid ? previous_.cam_from_world : Sim3d::Identity());
  const std::vector<PoseCandidate> candidates = PropagatedCandidates(
      Propagate(Sim3d::Identity(), frame_cam_from_world), frame_cam_from_world);
  const std::vector<double> confidences(candidates.size(), 0.0);
  const double diameter = object_.diameter_m * scale_estimate_.value_or(1.0);
  FrameSlice slice = MakeFrameSlice(candidates, MotionEdge{}, 0.0, diameter);
  const std::vector<double> log_q = filter_.Step(slice);
  if (options_.use_memory && !log_q.empty()) TransportMemory(static_cast<int>(candidates.size()));
  bank_rows_.Add(slice);
  frame_cam_from_world_.push_back(frame_cam_from_world);
  frame_confidences_.push_back(confidences);
  result.num_candidates = static_cast<int>(candidates.size());
  if (!log_q.empty()) {
    const int map = MapIndex(log_q);
    result.cam_from_obj = candidates[map].cam_from_obj;
    result.posterior_mass = std::exp(log_q[map]);
    result.effective_support = EffectiveSupport(log_q);
    prev_candidates_ = candidates;
    prev_log_q_ = log_q;
  } else if (last_pose_) {
    result.cam_from_obj = *last_pose_;
  }
  result.has_pose = !log_q.empty() || last_pose_.has_value();
  result.framewise_cam_from_obj = result.cam_from_obj;
  result.confidence = result.framewise_confidence = std::min(0.05, 0.5 * last_confidence_);
  last_confidence_ = result.confidence;
  UpdatePoolState(result);  // not visible: the next frame runs the full pool
  result.seconds = std::chrono::duration<double>(Clock::now() - t_start).count();
  steps_.push_back(result);
  return result;
}

SequenceResult Tracker::Finish() const {
  SequenceResult out;
  out.causal = steps_;
  const size_t t_count = bank_rows_.size();
  out.smoothed.resize(t_count);
  out.viterbi.resize(t_count);
  out.smoothed_confidence.assign(t_count, 0.0);
  out.viterbi_confidence.assign(t_count, 0.0);
  out.has_pose.assign(t_count, 0);
  if (t_count == 0) return out;
  const std::vector<std::vector<double>> marginals = ForwardBackward(bank_rows_, options_.filter);
  const std::vector<int> path = Viterbi(bank_rows_, options_.filter);
  out.bank = bank_rows_;
  out.cam_from_world = frame_cam_from_world_;
  out.smoothed_log_q = marginals;
  out.row_confidence = frame_confidences_;
  for (size_t t = 0; t < t_count; ++t) {
    const FrameSlice& slice = bank_rows_[t];
    out.has_pose[t] = steps_[t].has_pose;
    if (slice.size() == 0 || marginals[t].empty()) {
      out.smoothed[t] = out.viterbi[t] = steps_[t].cam_from_obj;
      out.smoothed_confidence[t] = out.viterbi_confidence[t] = steps_[t].confidence;
      continue;
    }
    const int map = MapIndex(marginals[t]);
    out.smoothed[t] = frame_cam_from_world_[t] * slice.world_from_obj[map];
    const double scale_conf = steps_[t].visible ? 1.0 : 0.05;
    out.smoothed_confidence[t] =
        std::min(scale_conf, frame_confidences_[t][map] * std::sqrt(std::exp(marginals[t][map])));
    const int v = path[t] >= 0 && path[t] < static_cast<int>(slice.size()) ? path[t] : map;
    out.viterbi[t] = frame_cam_from_world_[t] * slice.world_from_obj[v];
    out.viterbi_confidence[t] = std::min(scale_conf, frame_confidences_[t][v]);
  }
  return out;
}

}  // namespace grcpose
