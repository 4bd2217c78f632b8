#include "grcpose/track/occlusion_hint.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "grcpose/track/morphology.h"

namespace grcpose {
namespace {

constexpr int kSearchStep = 4;  // the placement search runs at a quarter of the resolution

// The image shift of `grown` (its bounding box `box`), at most `radius` px per axis, that puts
// the largest part of `observed` (area `mask_area`) inside it, the smallest such shift among
// near-ties (within 2%); nullopt when no shift reaches `min_inside`.
std::optional<cv::Point> BestPlacement(const cv::Mat& observed, const cv::Mat& grown,
                                       const cv::Rect& box, int radius, int mask_area,
                                       double min_inside) {
  const cv::Rect image_rect(0, 0, observed.cols, observed.rows);
  const cv::Rect search(box.x - radius, box.y - radius, box.width + 2 * radius,
                        box.height + 2 * radius);
  cv::Mat region = cv::Mat::zeros(search.size(), CV_8U);
  const cv::Rect inside_image = search & image_rect;
  observed(inside_image).copyTo(region(inside_image - search.tl()));
  const cv::Size small_region(std::max(1, search.width / kSearchStep),
                              std::max(1, search.height / kSearchStep));
  const cv::Size small_box(std::max(1, box.width / kSearchStep),
                           std::max(1, box.height / kSearchStep));
  cv::Mat region_f, template_f;
  cv::resize(region, region_f, small_region, 0, 0, cv::INTER_AREA);
  cv::resize(grown(box), template_f, small_box, 0, 0, cv::INTER_AREA);
  region_f.convertTo(region_f, CV_32F, 1.0 / 255);
  template_f.convertTo(template_f, CV_32F, 1.0 / 255);
  if (template_f.cols > region_f.cols || template_f.rows > region_f.rows) return std::nullopt;
  cv::Mat overlap;
  cv::matchTemplate(region_f, template_f, overlap, cv::TM_CCORR);
  double best = 0;
  cv::minMaxLoc(overlap, nullptr, &best);
  const double small_area = static_cast<double>(mask_area) / (kSearchStep * kSearchStep);
  if (best < min_inside * small_area) return std::nullopt;
  const int centre_x = radius / kSearchStep, centre_y = radius / kSearchStep;
  std::optional<cv::Point> chosen;
  double chosen_norm = 0;
  for (int y = 0; y < overlap.rows; ++y) {
    const float* row = overlap.ptr<float>(y);
    for (int x = 0; x < overlap.cols; ++x) {
      if (row[x] < 0.98 * best) continue;
      const double norm = std::hypot(x - centre_x, y - centre_y);
      if (!chosen || norm < chosen_norm) {
        chosen = cv::Point((x - centre_x) * kSearchStep, (y - centre_y) * kSearchStep);
        chosen_norm = norm;
      }
    }
  }
  return chosen;
}

}  // namespace

std::string OcclusionHintOptions::Validate() const {
  if (!(max_area_ratio > 0 && max_area_ratio <= 1)) {
    return "occlusion_hint.max_area_ratio must be in (0, 1]";
  }
  if (!(min_inside >= 0 && min_inside <= 1)) return "occlusion_hint.min_inside must be in [0, 1]";
  if (!(grow_rel >= 0 && grow_rel <= 1)) return "occlusion_hint.grow_rel must be in [0, 1]";
  if (!(min_confidence >= 0 && min_confidence <= 1)) {
    return "occlusion_hint.min_confidence must be in [0, 1]";
  }
  if (!(search_radius_rel >= 0 && search_radius_rel <= 2)) {
    return "occlusion_hint.search_radius_rel must be in [0, 2]";
  }
  return {};
}

OcclusionHintMask OcclusionHint(const cv::Mat& mask, const cv::Mat& predicted_silhouette,
                                const OcclusionHintOptions& options, int frames_unseen) {
  if (!options.enabled || mask.empty() || predicted_silhouette.size() != mask.size()) return {};
  const cv::Mat observed = mask > 0;
  const cv::Mat predicted = predicted_silhouette > 0;
  const int mask_area = cv::countNonZero(observed);
  const int predicted_area = cv::countNonZero(predicted);
  if (mask_area == 0 || predicted_area == 0) return {};
  if (mask_area >= options.max_area_ratio * predicted_area) return {};
  const cv::Rect box = cv::boundingRect(predicted);
  const int radius = static_cast<int>(options.grow_rel * std::max(box.width, box.height) + 0.5);
  cv::Mat grown = DilateByEllipse(predicted, radius);
  cv::Point shift_px(0, 0);
  const int inside = cv::countNonZero(observed & grown);
  if (inside < options.min_inside * mask_area) {
    if (frames_unseen <= 0) return {};
    const int search_radius = static_cast<int>(
        options.search_radius_rel * std::min(frames_unseen, 4) * std::max(box.width, box.height));
    const cv::Rect grown_box = cv::boundingRect(grown);
    const std::optional<cv::Point> shift =
        BestPlacement(observed, grown, grown_box, search_radius, mask_area, options.min_inside);
    if (!shift) return {};
    const cv::Matx23d warp(1, 0, shift->x, 0, 1, shift->y);
    cv::Mat moved;
    cv::warpAffine(grown, moved, warp, grown.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    if (cv::countNonZero(observed & moved) < options.min_inside * mask_area) return {};
    grown = moved;
    shift_px = *shift;
  }
  return {grown & ~observed, shift_px};
}

}  // namespace grcpose
