#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace grcpose {

// Occlusion from the track, for frames without measured depth (which shows occluders by
// itself). When the observed mask shrinks inside the silhouette the track predicts for the
// frame, an occluder covering part of the object is far more likely than the object receding
// or turning by that much between two frames; the part of the predicted silhouette the mask
// lacks is then marked as possibly hidden (FrameInput::occluded), so that a pose covering it is
// not charged for it. Without the hint a partial mask is fitted best by a smaller, farther or
// turned object: RGB only, the track drifts away in depth under occlusion.
struct OcclusionHintOptions {
  bool enabled = true;
  // The mask's area is below this fraction of the predicted silhouette's ...
  double max_area_ratio = 0.85;
  // ... and at least this fraction of the mask lies inside the (grown) silhouette.
  double min_inside = 0.8;
  // The silhouette is grown by this fraction of its bounding box's longer side (motion error).
  double grow_rel = 0.05;
  // The prediction is trusted only when the previous frame's MAP had at least this emission
  // confidence.
  double min_confidence = 0.5;
  // After frames without the object, when its motion is unknown, the silhouette may be moved
  // in the image by up to this fraction of its bounding box's longer side per unseen frame (at
  // most 4) to hold the mask.
  double search_radius_rel = 0.5;
  std::string Validate() const;  // empty when valid
};

// The possibly hidden pixels (CV_8U 0/255: the grown predicted silhouette outside the mask), or
// an empty Mat when the mask does not look occluded. `mask` and `predicted_silhouette` are
// CV_8U of the same size, nonzero = object. `frames_unseen`: how many frames before this one
// did not see the object; from one on, a silhouette that does not hold the mask where it is
// predicted is moved to the nearest place where it does (the smallest image shift among those
// that hold the most of it), at most search_radius_rel of its size per unseen frame (up to 4).
cv::Mat OcclusionHint(const cv::Mat& mask, const cv::Mat& predicted_silhouette,
                      const OcclusionHintOptions& options = {}, int frames_unseen = 0);

}  // namespace grcpose
