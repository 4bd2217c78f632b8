#pragma once

#include <memory>
#include <vector>

#include "grcpose/track/tracker.h"

namespace grcpose {

// Several objects of one video stepped together: one Tracker per object model (a model may be
// given more than once, e.g. two identical parts). The frame is read and validated once and
// the objects are stepped in parallel; what depends on the object (its mask-centred descriptor
// crop, candidates, filter) is per object. Results equal those of separate trackers.
class MultiTracker {
 public:
  // Tracker options per model: DeriveTrackerOptions(model, depth, base).
  MultiTracker(std::vector<std::shared_ptr<const ObjectModel>> models, DepthKind depth,
               const TrackerOptions& base, int num_threads = 1);

  // `frame.mask` is ignored; masks[i] is object i's mask (empty: predicted by its tracker).
  // Throws InputError for a malformed frame (no tracker has moved then).
  std::vector<StepResult> Step(const FrameInput& frame, const std::vector<cv::Mat>& masks);
  // A frame whose inputs could not be read, for every object.
  std::vector<StepResult> SkipFrame(int frame_index);
  std::vector<SequenceResult> Finish() const;
  void Reset();

  size_t size() const { return trackers_.size(); }
  const ObjectModel& model(size_t i) const { return *models_[i]; }

 private:
  std::vector<std::shared_ptr<const ObjectModel>> models_;
  std::vector<std::unique_ptr<Tracker>> trackers_;
  int num_threads_;
};

}  // namespace grcpose
