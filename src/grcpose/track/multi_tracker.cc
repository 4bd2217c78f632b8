#include "grcpose/track/multi_tracker.h"

#include <stdexcept>

#include "grcpose/core/error.h"
#include "grcpose/core/parallel.h"

namespace grcpose {

MultiTracker::MultiTracker(std::vector<std::shared_ptr<const ObjectModel>> models, DepthKind depth,
                           const TrackerOptions& base, int num_threads)
    : models_(std::move(models)), num_threads_(std::max(1, num_threads)) {
  for (const auto& model : models_) {
    if (!model) throw std::invalid_argument("MultiTracker: an object model is null");
    trackers_.push_back(
        std::make_unique<Tracker>(model, DeriveTrackerOptions(*model, depth, base)));
  }
}

std::vector<StepResult> MultiTracker::Step(const FrameInput& frame,
                                           const std::vector<cv::Mat>& masks) {
  if (masks.size() != trackers_.size()) {
    throw std::invalid_argument("MultiTracker::Step: one mask per object expected");
  }
  // Validate every object's input before any tracker moves.
  std::vector<FrameInput> inputs(trackers_.size(), frame);
  for (size_t i = 0; i < inputs.size(); ++i) {
    inputs[i].mask = masks[i];
    if (const std::string e = ValidateFrame(inputs[i]); !e.empty()) {
      throw InputError("frame " + std::to_string(frame.frame_index), e);
    }
  }
  std::vector<StepResult> results(trackers_.size());
  ParallelFor(static_cast<int>(trackers_.size()), num_threads_,
              [&](int i) { results[i] = trackers_[i]->Step(inputs[i]); });
  return results;
}

std::vector<StepResult> MultiTracker::SkipFrame(int frame_index) {
  std::vector<StepResult> results;
  for (auto& tracker : trackers_) results.push_back(tracker->SkipFrame(frame_index));
  return results;
}

std::vector<SequenceResult> MultiTracker::Finish() const {
  std::vector<SequenceResult> results(trackers_.size());
  ParallelFor(static_cast<int>(trackers_.size()), num_threads_,
              [&](int i) { results[i] = trackers_[i]->Finish(); });
  return results;
}

void MultiTracker::Reset() {
  for (auto& tracker : trackers_) tracker->Reset();
}

}  // namespace grcpose
