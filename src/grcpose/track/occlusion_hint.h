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
  // The tracker moves H_prop (the propagated hypotheses) with the placement found, so that
  // where the object reappears after unseen frames the track's own hypothesis is where the mask
  // is (coasting alone may leave it far off). RGB only, causal AR on hard 11 / 12 / 13 / 14 /
  // medium 7: 43.5 / 45.4 / 50.9 / 52.5 / 76.3 -> 43.0 / 45.1 / 52.7 / 53.5 / 76.3; with the
  // first mask only, hard 11 16.9 -> 22.4.
  bool move_track = true;
  // The tracker reads a mask it predicted itself (MaskSource::kPredicted, kSearched) this way
  // too. Such a mask is cut from the track's own silhouette, yet it lacks what an occluder
  // covers: off, hard 11 RGB only with the first mask only falls from 22.4 to 13.9.
  bool on_predicted_masks = true;
  std::string Validate() const;  // empty when valid
};

struct OcclusionHintMask {
  // The possibly hidden pixels (CV_8U 0/255: the grown predicted silhouette outside the mask),
  // empty when the mask does not look occluded.
  cv::Mat hidden;
  // How far (px) the predicted silhouette was moved to hold the mask (after unseen frames).
  cv::Point shift_px{0, 0};
  bool empty() const { return hidden.empty(); }
};

// The hint for `mask` against the silhouette the track predicts. `mask` and `predicted_silhouette`
// are CV_8U of the same size, nonzero = object. `frames_unseen`: how many frames before this one
// did not see the object; from one on, a silhouette that does not hold the mask where it is
// predicted is moved to the nearest place where it does (the smallest image shift among those
// that hold the most of it), at most search_radius_rel of its size per unseen frame (up to 4).
OcclusionHintMask OcclusionHint(const cv::Mat& mask, const cv::Mat& predicted_silhouette,
                                const OcclusionHintOptions& options = {}, int frames_unseen = 0);

}  // namespace grcpose
