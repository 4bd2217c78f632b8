#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "grcpose/features/descriptor.h"
#include "grcpose/refine/fusion.h"
#include "grcpose/refine/refine.h"
#include "grcpose/track/frame_estimator.h"
#include "grcpose/track/mask_predictor.h"
#include "grcpose/track/object_model.h"
#include "grcpose/track/occlusion_hint.h"
#include "grcpose/track/pool_schedule.h"
#include "grcpose/track/relative_motion.h"
#include "grcpose/track/surface_memory.h"
#include "grcpose/track/temporal_filter.h"

namespace grcpose {

// What the refined causal output is (issue 14, paper eqs. 8 / A6).
enum class RefineOutput {
  kRefined,  // the refined pose itself (rotation, translation and scale)
  kFused,    // paper: the parent's translation and scale, rotation fused inside the trust region
};
const char* RefineOutputName(RefineOutput output);

// Dense measurement refinement inside tracking (refine/, paper Algorithm 1 lines 16-18). Every
// stage refines against the current frame: its mask (given, or a reliable prediction), measured
// depth only (proxy depth is not measured depth) and colour when the mesh has appearance; the
// scale is free for a generated mesh with measured depth, fixed otherwise. refine.iterations = 0
// turns every stage off and reproduces the unrefined tracker exactly.
struct TrackRefineOptions {
  // Iterations, weights, thresholds (estimate_scale / closed_surface are set per lane). 20
  // iterations: on synth hard seed 11 better than 10 in every lane, causal and smoothed (issue 14).
  RefineOptions refine = [] {
    RefineOptions r;
    r.iterations = 20;
    return r;
  }();
  // Stage 1: refine the causal MAP of every visible frame (l_temp from the previous output moved
  // by the motion edge when it is valid), then release `output`.
  bool map = true;
  RefineOutput output = RefineOutput::kRefined;
  double min_support_radius_rad = 0.0;  // fusion: below this eta_t the parent is kept
  // The released pose replaces the MAP row in H_prop of the next frame and in the stored bank
  // (so smoothing / Viterbi see it where they choose that row).
  bool feed_back = true;
  // Stage 2: the `candidates` rows of highest emission are refined before the filter, so the
  // posterior chooses among refined poses (0 = off).
  int candidates = 0;
  // Stage 3: the `propagated` leading H_prop candidates are refined against the new frame before
  // they enter the pool (each hypothesis follows the image by its own refinement; 0 = off).
  int propagated = 0;
  bool use_color = true;
  // Frames with proxy depth (DepthKind::kProxy) are refined only when this is set: there the
  // refinement has the silhouette and colour alone with the scale fixed at the proxy-derived
  // estimate, and on synth hard seed 11 (generated mesh + proxy depth) it lowered ADD-S AUC
  // 67.2 -> 61.5 and smoothed AR 20.0 -> 19.1 (causal AR 19.3 -> 19.7).
  bool with_proxy_depth = false;
  // A visible mask is a subset of the silhouette: under occlusion its boundary pulls the
  // silhouette inwards (in RGB only, nothing else holds the depth). The mask enters the
  // refinement of a row only when that row's visible_ratio (mask pixels / rendered silhouette,
  // CandidateResiduals) is at least this (0 = always).
  double min_visible_ratio = 0.0;
  // The refinement mesh: the object mesh clustered to at most this many faces.
  int max_mesh_faces = 20000;
  bool Enabled() const {
    return refine.iterations > 0 && (map || candidates > 0 || propagated > 0);
  }
  std::string Validate() const;
};

// Per-frame record of the refinement stages.
struct RefineDiagnostics {
  bool ran = false;                        // the MAP was refined this frame
  double loss_before = 0, loss_after = 0;  // l_meas at the MAP and at the refined pose
  int iterations = 0, renders = 0;
  bool accepted = false;
  std::string message;            // why the start was returned, when it was
  double support_radius_rad = 0;  // eta_t
  double fusion_confidence = 0;   // iota_t
  double fusion_weight = 0;       // omega_t (RotationFusionWeight)
  double rotation_change_rad = 0, translation_change_m = 0;  // released vs unrefined MAP
  double scale_change = 1;                                   // released scale / MAP scale
  int candidates_refined = 0, candidates_accepted = 0;
  int propagated_refined = 0, propagated_accepted = 0;
};

// Sequence-level GRC-Pose (paper §3.3 "Temporal Bayesian filtering", eq. 5 memory, eq. 7 / A4
// filter): per frame, relative motion dG_{t-1->t}, H_prop from the previous posterior, the
// per-frame estimator, the temporal filter and the posterior-gated surface memory.
struct TrackerOptions {
  FrameEstimatorOptions frame;
  TemporalFilterOptions filter;
  RelativeMotionOptions motion;
  SurfaceMemoryOptions memory;
  int num_propagated = 8;  // previous high-posterior candidates moved into H_prop
  // When the motion edge is invalid, H_prop is moved by the mask-centroid motion
  // (EstimateCentroidMotion: translation only) instead of not at all, and the unmoved MAP is
  // kept as one more candidate. Without it a fast-moving object with too few tracked corners
  // leaves every propagated candidate behind (tens of pixels per frame).
  bool centroid_motion_fallback = true;
  // A motion edge that would move the object by more than this many diameters in one frame is
  // dropped as a wrong fit (0: never): RGB only, edges lifted at a wrong estimate or fitted on
  // a few tracks at an occluder reached metres per frame.
  double max_edge_motion_rel = 1.0;
  // A frame that does not see the object (and the one where it reappears), with no motion edge,
  // moves H_prop by the object's world velocity (the mean step of the last outputs, each at most
  // max_velocity_rel diameters; without measured depth, across the line of sight only) for at
  // most this many frames: a hand-held object keeps moving behind an occluder. 0: it stays
  // where it was last seen.
  int coast_frames = 10;
  double max_velocity_rel = 0.5;
  // Without measured depth, a mask that shrinks inside the silhouette predicted from the last
  // output marks the rest of that silhouette as possibly hidden (FrameInput::occluded, when the
  // caller gave none): emission and refinement do not charge a pose for covering it.
  OcclusionHintOptions occlusion_hint;
  // Loss handling: after this many consecutive frames below lost_confidence, the filter and the
  // memory reset so that re-acquisition starts from the emission alone.
  double lost_confidence = 0.15;
  int frames_to_reset = 3;
  bool use_memory = true;
  // A frame without a mask (FrameInput::mask empty) gets one predicted from the propagated
  // posterior (MaskPredictor); false treats it as "object not visible".
  bool predict_missing_masks = true;
  MaskPredictorOptions mask;
  // A searched mask (MaskSource::kSearched) whose MAP pose has at least this emission
  // confidence re-acquires the object: the next frame's mask follows it as after a reliable one.
  double reacquire_confidence = 0.5;
  // A searched mask is trusted by the refinements as a reliable predicted one is (MaskTrust::
  // kPredicted): its blob passed the colour, size and depth gates of the search. First mask only,
  // causal AR with / without on synth hard 11 / 12 / 13 and medium 7: metric + depth 61.8 / 55.1
  // / 50.6 / 97.5 against 62.1 / 50.8 / 50.6 / 97.4; RGB only 23.7 / 24.2 / 33.2 / 72.4 against
  // 19.9 / 21.3 / 29.7 / 69.1.
  bool trust_searched_masks = true;
  TrackRefineOptions refine;
  // Which pool each frame runs (issue 13): full_pool_every = 1 runs the full pool every frame.
  PoolScheduleOptions pool;
  std::string Validate() const;
};

struct StepResult {
  int frame_index = 0;
  bool has_pose = false;         // false only before the object was ever seen
  Sim3d cam_from_obj;            // causal MAP pose
  double confidence = 0;         // in [0, 1]
  Sim3d framewise_cam_from_obj;  // argmax emission of this frame alone
  double framewise_confidence = 0;
  bool visible = false;
  double effective_support = 0;  // H_eff = exp(H(q_t))
  double posterior_mass = 0;     // q_t(MAP)
  // Posterior mass of the MAP's mode: the candidates within the frame estimator's NMS radius of
  // the MAP (near-duplicates of one pose split q_t(MAP) without making the track ambiguous).
  double mode_mass = 0;
  double map_emission_confidence = 0;  // EmissionConfidence of the MAP row alone
  bool reset = false;                  // the filter was reset this frame
  bool skipped = false;                // no observation was read (SkipFrame): transport only
  MaskSource mask_source = MaskSource::kGiven;
  bool mask_reliable = true;        // false for a searched or unsupported predicted mask
  double mask_support = 1;          // MaskPrediction::support (1 for given masks)
  bool occlusion_hint = false;      // the tracker marked part of the frame as possibly hidden
  cv::Point hint_shift_px{0, 0};    // H_prop moved this far in the image to hold the mask
  bool coasting = false;            // H_prop moved by the object's velocity (object unseen)
  cv::Mat mask;                     // the mask used (CV_8U 0/255); not kept in Finish()'s causal
  bool refine_mask_usable = false;  // the refinement used `mask` (given, or a reliable prediction)
  int num_candidates = 0;
  PoolKind pool = PoolKind::kFull;  // the pool this frame's estimate came from
  bool pool_fallback = false;       // a reduced pool disagreed with its prediction: rerun in full
  FrameDiagnostics diagnostics;
  RelativeMotionReport motion;
  RefineDiagnostics refine;
  Sim3d unrefined_cam_from_obj;  // the MAP row before refinement (= cam_from_obj without it)
  double seconds = 0;
  double ms_descriptors = 0, ms_motion = 0, ms_frame = 0, ms_filter = 0, ms_memory = 0, ms_mask = 0,
         ms_refine = 0;
};

struct SequenceResult {
  std::vector<StepResult> causal;  // as returned by Step()
  std::vector<Sim3d> smoothed;     // forward-backward marginal MAP per frame
  std::vector<double> smoothed_confidence;
  std::vector<Sim3d> viterbi;  // Viterbi path
  std::vector<double> viterbi_confidence;
  std::vector<char> has_pose;  // per frame, as in causal
  // What the posterior adapter (nn/) needs after tracking: the stored bank (poses, emissions,
  // evidence rows, charts, edges), each frame's cam_from_world, the smoothed parent's log
  // marginals per frame and each row's confidence.
  CandidateBank bank;
  std::vector<Sim3d> cam_from_world;
  std::vector<std::vector<double>> smoothed_log_q;
  std::vector<std::vector<double>> row_confidence;
};

class Tracker {
 public:
  // Tracks one object of a shared model (which the tracker keeps alive). Typical options:
  // DeriveTrackerOptions(*model, frame depth kind, TrackerOptions{}).
  Tracker(std::shared_ptr<const ObjectModel> model, const TrackerOptions& options);
  // Lower level: `object`, `bank` and `extractor` must outlive the tracker.
  Tracker(const TrackerOptions& options, const OnboardedObject& object, const TemplateBank& bank,
          const DescriptorExtractor& extractor);

  // Causal step. Throws InputError("frame <index>", reason) for a malformed frame.
  StepResult Step(const FrameInput& frame);
  // A frame whose inputs could not be read (damaged image, missing depth, invalid K): it counts
  // as a frame without observation. The posterior is transported with identity motion, emission
  // 0 and o_t = 0, as for a fully occluded frame; the next Step() estimates its motion from the
  // last frame that was observed. `cam_from_world` defaults to that frame's.
  StepResult SkipFrame(int frame_index, const std::optional<Sim3d>& cam_from_world = std::nullopt);
  // Offline stages over the stored candidate bank (forward-backward smoothing and Viterbi).
  SequenceResult Finish() const;
  // Explicit reset: forget the posterior, memory and previous frame (e.g. a cut in the video).
  void Reset();
  // Threads for the next frames and decodings (options.frame.num_threads). Results do not
  // depend on it, so a runner may hand a track the cores of tracks that have finished.
  void SetNumThreads(int num_threads);
  // RefinePose of `start` against `frame` with this tracker's refinement options and mesh (the
  // lane's rules: frame.mask only when `mask_usable`, depth only when measured, free scale only
  // for a generated mesh with measured depth), no l_temp. Used by Step() and, since Finish()
  // keeps no images, by callers that re-read a frame to refine a smoothed or Viterbi pose.
  // Returns the start (accepted = false) when refinement is off.
  RefineResult RefineAgainst(const FrameInput& frame, bool mask_usable, const Sim3d& start) const {
    return RefineAgainst(frame, frame.mask, mask_usable, start, std::nullopt);
  }
  const TrackerOptions& options() const { return options_; }

 private:
  struct Previous {
    cv::Mat gray, mask, depth, lift_depth;
    PinholeCamera camera;
    Sim3d cam_from_world;
    bool valid = false;
  };

  // What Step() holds of the current frame once its mask, descriptors and motion are known.
  struct StepFrame {
    FrameInput frame;  // the input, with the predicted mask when none was given
    cv::Mat gray;
    cv::Mat mask;               // 0/255, zeros when there is none
    bool mask_visible = false;  // `mask` has at least min_mask_pixels pixels
    DenseDescriptors descriptors;
    Sim3d motion;                  // dG_{t-1 -> t}; when the edge is invalid, the centroid motion
                                   // (TrackerOptions::centroid_motion_fallback), the coasting
                                   // velocity (coast_frames) or identity
    bool centroid_motion = false;  // `motion` is the centroid fallback
    MaskTrust mask_trust = MaskTrust::kUntrusted;  // how far the refinements may trust `mask`
    bool mask_usable = false;                      // the mask enters the refinements
    bool can_refine = false;
  };
  // H_t of the frame: the estimate's rows (or, object invisible, the propagated candidates),
  // their EmissionConfidence and o_t.
  struct StepCandidates {
    std::vector<PoseCandidate> candidates;
    std::vector<double> confidences;
    double observability = 0;
  };

  // The stages of Step(), in order.
  StepFrame ObserveFrame(const FrameInput& input, StepResult& result) const;
  // Without measured depth: the possibly hidden part of the silhouette predicted from the last
  // output (OcclusionHint), empty when none (or when the tracker predicted the mask itself and
  // OcclusionHintOptions::on_predicted_masks is off).
  OcclusionHintMask PredictOcclusion(const StepFrame& state, MaskSource mask_source) const;
  // `world_motion` followed by the translation that moves the predicted object (the last output
  // moved by `world_motion`) by `shift_px` in this frame's image, at its predicted depth.
  Sim3d ShiftedInImage(const FrameInput& frame, const Sim3d& world_motion,
                       const cv::Point& shift_px) const;
  // The world motion of a frame without a motion edge while the object is unseen (coast_frames).
  std::optional<Sim3d> CoastingMotion(const StepFrame& state) const;
  void UpdateVelocity(const FrameInput& frame, const StepResult& result);
  // For a frame without a mask (predict_missing_masks): its motion, then a predicted mask.
  // Returns whether the motion was estimated.
  bool PredictMissingMask(StepFrame& state, StepResult& result) const;
  void RefinePropagated(const StepFrame& state, std::vector<Sim3d>& propagated,
                        StepResult& result) const;
  // The surface memory of the previous posterior as N_o x C rows (empty when unused).
  Eigen::MatrixXf MemoryRows() const;
  // FrameEstimator::Estimate on the pool the schedule chooses; a reduced pool whose best row
  // disagrees with the last output moved by dG is run again in full.
  FrameEstimate EstimateFrame(const StepFrame& state, const std::vector<Sim3d>& propagated,
                              StepResult& result) const;
  void UpdatePoolState(const StepResult& result);
  double ModeMass(const std::vector<PoseCandidate>& candidates, const std::vector<double>& log_q,
                  int map) const;
  static StepCandidates CandidatesOf(const FrameEstimate& estimate,
                                     const std::vector<Sim3d>& propagated,
                                     const Sim3d& cam_from_world);
  void RefineCandidates(const StepFrame& state, const FrameEstimate& estimate, StepCandidates& h_t,
                        StepResult& result) const;
  void RefineMap(const StepFrame& state, const FrameEstimate& estimate,
                 const std::vector<double>& log_q, StepCandidates& h_t, FrameSlice& slice,
                 StepResult& result) const;
  Sim3d ReleaseRefined(const std::vector<PoseCandidate>& candidates,
                       const std::vector<double>& log_q, const Sim3d& refined,
                       RefineDiagnostics& d) const;
  void UpdateMemory(const FrameEstimate& estimate, const StepCandidates& h_t,
                    const std::vector<double>& log_q);
  void ReleaseMap(const FrameEstimate& estimate, const StepCandidates& h_t,
                  const std::vector<double>& log_q, StepResult& result);
  void HandleLoss(bool visible, StepResult& result);
  void LearnMaskColours(const StepFrame& state, const StepResult& result);
  void KeepPrevious(const StepFrame& state, const StepResult& result);
  // A row's silhouette term needs a mask that is not much smaller than its silhouette.
  bool RowMaskUsable(const FrameEstimate& estimate, int row) const;
  // Forgets the posterior, the memory and the loss count (Reset() and a loss reset).
  void ResetPosterior();

  // The top num_propagated previous candidates moved by a world-frame motion, in the camera.
  std::vector<Sim3d> Propagate(const Sim3d& world_motion, const Sim3d& cam_from_world) const;
  static std::vector<PoseCandidate> PropagatedCandidates(const std::vector<Sim3d>& cam_from_obj,
                                                         const Sim3d& cam_from_world);
  // The memory follows the filter's transport (or starts fresh when the transport is closed).
  void TransportMemory(int num_candidates);
  // dG_{t-1 -> t} from the previous frame to this one, inside `cur_mask`.
  RelativeMotionInput MotionInput(const FrameInput& frame, const cv::Mat& gray,
                                  const cv::Mat& cur_mask) const;
  // (`cur_mask_is_region`: RelativeMotionInput::cur_mask_is_region.)
  RelativeMotionReport EstimateMotion(const FrameInput& frame, const cv::Mat& gray,
                                      const cv::Mat& cur_mask,
                                      bool cur_mask_is_region = false) const;
  // For a frame without a mask, where the object can be: the last pose's silhouette dilated by
  // a quarter of its size (empty when there is no pose yet). Motion is estimated inside it.
  cv::Mat MotionRegion(const FrameInput& frame) const;
  // The last output moved by a world-frame motion into this frame's camera (needs last_pose_
  // and previous_): the prediction of the reduced pool and l_temp's target.
  Sim3d LastPoseMoved(const FrameInput& frame, const Sim3d& world_motion) const;
  // The silhouette of the last MAP pose moved by `motion`, checked against the image.
  MaskPrediction PredictMask(const FrameInput& frame, const RelativeMotionReport& motion) const;
  cv::Mat MovedPreviousMask(const FrameInput& frame, const Sim3d& cam_from_obj) const;
  // RefinePose of `start` against this frame (mask only when `mask_usable`).
  RefineResult RefineAgainst(const FrameInput& frame, const cv::Mat& mask, bool mask_usable,
                             const Sim3d& start, const std::optional<Sim3d>& temporal) const;

  std::shared_ptr<const ObjectModel> model_;  // null with the lower-level constructor
  TrackerOptions options_;
  const OnboardedObject& object_;
  const TemplateBank& bank_;
  const DescriptorExtractor& extractor_;
  FrameEstimator estimator_;
  TemporalFilter filter_;
  SurfaceMemory memory_;
  std::vector<int> memory_slots_;
  Previous previous_;
  MaskPredictor mask_predictor_;
  Mesh refine_mesh_;  // SimplifyForRendering(object.mesh, refine.max_mesh_faces), when refining
  bool refine_mesh_closed_ = false;
  // EmissionConfidence of the MAP of the last frame that saw the object (OcclusionHint's gate).
  double last_seen_map_confidence_ = 0;
  int frames_unseen_ = 0;  // consecutive frames before this one that did not see the object
  // The object's world translation at the last frame that saw it, and its world velocity (m per
  // frame, an exponential mean of the steps between consecutive seen frames).
  std::optional<Vec3> last_seen_world_translation_;
  Vec3 world_velocity_ = Vec3::Zero();
  int unsupported_mask_frames_ = 0;  // consecutive frames not visible with a reliable mask
  bool last_mask_searched_ = false;  // the last frame's mask came from the colour search
  // Posterior of the previous frame (for H_prop) and the last output.
  std::vector<PoseCandidate> prev_candidates_;
  std::vector<double> prev_log_q_;
  std::optional<Sim3d> last_pose_;
  double last_confidence_ = 0;
  std::optional<double> scale_estimate_;
  int low_confidence_frames_ = 0;
  PoolScheduleState pool_state_;
  // Stored bank for Finish(): T x K rows, no images.
  CandidateBank bank_rows_;
  std::vector<Sim3d> frame_cam_from_world_;
  std::vector<std::vector<double>> frame_confidences_;
  std::vector<StepResult> steps_;
};

}  // namespace grcpose
