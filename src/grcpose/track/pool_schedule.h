#pragma once

#include <string>

#include "grcpose/geometry/sim3.h"

namespace grcpose {

// A cost that follows difficulty (issue 13): which candidate pool a frame runs.
//   full:    H_retr + H_2D3D + H_3D3D + H_prop -> NMS -> top K -> matcher / solver / emission
//   reduced: H_prop only (the previous posterior's leading candidates moved by dG), matched,
//            solved and scored like the full pool, then refined: a model-based tracker's frame,
//            with the posterior and the motion edge still in place.
// The reduced pool runs only while the track is easy: the posterior is concentrated on one mode
// (the mass within the NMS radius of the MAP, StepResult::mode_mass; H_eff itself counts the
// near-duplicates of one pose as separate hypotheses and stays far above 1 on a track that is not
// ambiguous), its MAP row's emission confidence is high and did not drop, the motion edge of this
// frame is valid and the last full pool is at most full_pool_every - 1 frames back. A reduced frame
// whose MAP disagrees with its own prediction (the previous output moved by dG) or whose confidence
// is low is run again with the full pool.
enum class PoolKind { kFull, kReduced };
const char* PoolKindName(PoolKind kind);

struct PoolScheduleOptions {
  // A full pool at least every this many frames; 1 runs the full pool on every frame. 10: on synth
  // hard seed 11 (generated mesh + depth, causal) AR 53.0 against 52.9 with the full pool on every
  // frame, 15% of the frames reduced at about 0.4 of a full frame's time each
  // (bench/accuracy/pool_schedule.sh).
  int full_pool_every = 10;
  double min_mode_mass = 0.8;   // the last posterior's mass on the MAP's mode
  double min_confidence = 0.3;  // the last MAP row's emission confidence
  // Confidence may not drop by more than this fraction between the last two frames.
  double max_confidence_drop = 0.2;
  // Disagreement of a reduced frame: its MAP vs the prediction, rotation (rad) and translation
  // (object diameters).
  double max_disagreement_rad = 0.12;
  double max_disagreement_rel = 0.1;
  std::string Validate() const;
  bool Enabled() const { return full_pool_every > 1; }
};

// What the schedule needs to know about the last processed frame.
struct PoolScheduleState {
  bool has_previous = false;  // a frame was tracked since the last reset
  bool last_reset = false;    // the filter was reset on it
  bool last_visible = false;  // the object was visible in it
  int frames_since_full = 0;  // frames since the last full pool (0: the last one was full)
  double last_mode_mass = 0;
  double last_confidence = 0, previous_confidence = 0;  // the last two MAP emission confidences
};

// The pool of the next frame, given whether its motion edge is valid.
PoolKind ChoosePool(const PoolScheduleOptions& options, const PoolScheduleState& state,
                    bool edge_valid);

// Whether a reduced frame's output agrees with its prediction (and is confident enough).
bool ReducedPoolAgrees(const PoolScheduleOptions& options, const Sim3d& predicted_cam_from_obj,
                       const Sim3d& map_cam_from_obj, double diameter, double confidence);

}  // namespace grcpose
