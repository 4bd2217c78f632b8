#include "grcpose/track/pool_schedule.h"

#include <cmath>

namespace grcpose {

const char* PoolKindName(PoolKind kind) { return kind == PoolKind::kReduced ? "reduced" : "full"; }

std::string PoolScheduleOptions::Validate() const {
  if (full_pool_every < 1) return "full_pool_every must be >= 1";
  if (!(min_mode_mass >= 0 && min_mode_mass <= 1)) return "pool min_mode_mass must be in [0, 1]";
  if (!(min_confidence >= 0 && min_confidence <= 1)) return "pool min_confidence must be in [0, 1]";
  if (!(max_confidence_drop >= 0 && max_confidence_drop <= 1))
    return "pool max_confidence_drop must be in [0, 1]";
  if (!(max_disagreement_rad > 0) || !(max_disagreement_rel > 0))
    return "pool disagreement thresholds must be > 0";
  return {};
}

PoolKind ChoosePool(const PoolScheduleOptions& options, const PoolScheduleState& state,
                    bool edge_valid) {
  if (!options.Enabled() || !state.has_previous || state.last_reset || !state.last_visible)
    return PoolKind::kFull;
  if (!edge_valid || state.frames_since_full + 1 >= options.full_pool_every) return PoolKind::kFull;
  if (!(state.last_mode_mass >= options.min_mode_mass)) return PoolKind::kFull;
  if (!(state.last_confidence >= options.min_confidence)) return PoolKind::kFull;
  if (state.last_confidence < (1.0 - options.max_confidence_drop) * state.previous_confidence)
    return PoolKind::kFull;
  return PoolKind::kReduced;
}

bool ReducedPoolAgrees(const PoolScheduleOptions& options, const Sim3d& predicted_cam_from_obj,
                       const Sim3d& map_cam_from_obj, double diameter, double confidence) {
  if (!predicted_cam_from_obj.AllFinite() || !map_cam_from_obj.AllFinite() || !(diameter > 0))
    return false;
  if (!(confidence >= options.min_confidence)) return false;
  return RotationDistance(predicted_cam_from_obj, map_cam_from_obj) <=
             options.max_disagreement_rad &&
         TranslationDistance(predicted_cam_from_obj, map_cam_from_obj) <=
             options.max_disagreement_rel * diameter;
}

}  // namespace grcpose
