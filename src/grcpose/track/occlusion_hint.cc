#include "grcpose/track/occlusion_hint.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

namespace grcpose {

std::string OcclusionHintOptions::Validate() const {
  if (!(max_area_ratio > 0 && max_area_ratio <= 1)) {
    return "occlusion_hint.max_area_ratio must be in (0, 1]";
  }
  if (!(min_inside >= 0 && min_inside <= 1)) return "occlusion_hint.min_inside must be in [0, 1]";
  if (!(grow_rel >= 0 && grow_rel <= 1)) return "occlusion_hint.grow_rel must be in [0, 1]";
  if (!(min_confidence >= 0 && min_confidence <= 1)) {
    return "occlusion_hint.min_confidence must be in [0, 1]";
  }
  return {};
}

cv::Mat OcclusionHint(const cv::Mat& mask, const cv::Mat& predicted_silhouette,
                      const OcclusionHintOptions& options) {
  if (!options.enabled || mask.empty() || predicted_silhouette.size() != mask.size()) return {};
  const cv::Mat observed = mask > 0;
  const cv::Mat predicted = predicted_silhouette > 0;
  const int mask_area = cv::countNonZero(observed);
  const int predicted_area = cv::countNonZero(predicted);
  if (mask_area == 0 || predicted_area == 0) return {};
  if (mask_area >= options.max_area_ratio * predicted_area) return {};
  const cv::Rect box = cv::boundingRect(predicted);
  const int radius = static_cast<int>(options.grow_rel * std::max(box.width, box.height) + 0.5);
  cv::Mat grown = predicted;
  if (radius > 0) {
    cv::dilate(
        predicted, grown,
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1)));
  }
  const int inside = cv::countNonZero(observed & grown);
  if (inside < options.min_inside * mask_area) return {};
  cv::Mat hidden = grown & ~observed;
  return hidden;
}

}  // namespace grcpose
