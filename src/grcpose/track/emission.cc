#include "grcpose/track/emission.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "grcpose/render/rasterizer.h"

namespace grcpose {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

// z = (x - median) / max(1.4826 MAD, floor).
std::vector<double> RobustZ(const std::vector<double>& x, double floor) {
  const double med = Median(x);
  std::vector<double> dev(x.size());
  for (size_t i = 0; i < x.size(); ++i) dev[i] = std::abs(x[i] - med);
  const double scale = std::max(1.4826 * Median(dev), floor);
  std::vector<double> z(x.size());
  for (size_t i = 0; i < x.size(); ++i) z[i] = std::clamp((x[i] - med) / scale, -6.0, 6.0);
  return z;
}

}  // namespace

std::string EmissionOptions::Validate() const {
  if (roi_size < 16 || roi_size > 512) return "emission.roi_size must be in [16, 512]";
  if (!(roi_enlarge >= 1.0)) return "emission.roi_enlarge must be >= 1";
  if (floor_f1 <= 0 || floor_depth <= 0 || floor_chroma <= 0 || floor_centre_px <= 0 ||
      floor_support <= 0) {
    return "emission floors must be > 0";
  }
  return {};
}

EmissionScorer::EmissionScorer(const EmissionOptions& options, const Mesh& mesh_in_obj,
                               bool closed_surface)
    : options_(options), mesh_(mesh_in_obj) {
  render_options_.closed_surfaces = closed_surface;
}

void EmissionScorer::SetFrame(const FrameInput& frame, const Observation& obs,
                              double metric_diameter_m) {
  camera_ = obs.camera;
  diameter_m_ = metric_diameter_m;
  mask_centroid_ = obs.mask_centroid;
  const cv::Rect box = obs.mask_bbox;
  side_ = std::max(8.0, options_.roi_enlarge * std::max(box.width, box.height));
  x0_ = box.x + 0.5 * box.width - 0.5 * side_;
  y0_ = box.y + 0.5 * box.height - 0.5 * side_;
  const int n = options_.roi_size;
  roi_camera_ = camera_.CroppedAndScaled(x0_, y0_, side_, side_, n, n);

  // Resample observed mask, depth and colour into the ROI (pixel-centre mapping).
  const double s = side_ / n;
  cv::Mat map_x(n, n, CV_32F), map_y(n, n, CV_32F);
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      map_x.at<float>(y, x) = static_cast<float>(x0_ + (x + 0.5) * s - 0.5);
      map_y.at<float>(y, x) = static_cast<float>(y0_ + (y + 0.5) * s - 0.5);
    }
  }
  cv::Mat mask_roi;
  cv::remap(obs.mask, mask_roi, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  roi_mask_ = mask_roi > 0;
  roi_mask_ /= 255;
  roi_mask_area_ = cv::countNonZero(roi_mask_);
  roi_occluded_.release();
  use_centre_ = true;
  if (!frame.occluded.empty()) {
    cv::Mat occluded_roi;
    cv::remap(frame.occluded, occluded_roi, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
              0);
    roi_occluded_ = (occluded_roi > 0) & (roi_mask_ == 0);
    roi_occluded_ /= 255;
    // An occluder next to the mask shifts its centroid: the centre term is not evidence then.
    cv::Mat grown;
    cv::dilate(roi_mask_, grown, cv::Mat());
    const int touching = cv::countNonZero(grown & roi_occluded_);
    if (touching > 0) use_centre_ = false;
    if (cv::countNonZero(roi_occluded_) == 0) roi_occluded_.release();
  }
  use_depth_ = frame.depth_kind == DepthKind::kMeasured && !frame.depth.empty();
  if (use_depth_) {
    cv::remap(frame.depth, roi_depth_, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  } else {
    roi_depth_.release();
  }
  use_colour_ = mesh_.HasAppearance();
  if (use_colour_) {
    cv::Mat bgr_roi;
    cv::remap(frame.bgr, bgr_roi, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
              cv::Scalar(0, 0, 0));
    roi_chroma_.create(n, n, CV_32FC2);
    for (int y = 0; y < n; ++y) {
      for (int x = 0; x < n; ++x) {
        roi_chroma_.at<cv::Vec2f>(y, x) = Chromaticity(bgr_roi.at<cv::Vec3b>(y, x));
      }
    }
  }
}

CandidateResiduals EmissionScorer::Score(const Sim3d& cam_from_obj, double support) const {
  CandidateResiduals r;
  r.support = support;
  if (const auto centre = camera_.Project(cam_from_obj.translation)) {
    r.centre_px = (*centre - mask_centroid_).norm();
  } else {
    r.centre_px = 1000.0;
  }
  const unsigned outputs = kRenderDepth | kRenderMask | (use_colour_ ? kRenderColor : 0u);
  const RenderBuffers buffers =
      Render({RenderItem{&mesh_, cam_from_obj, 1}}, roi_camera_, outputs, render_options_);
  const int n = options_.roi_size;
  int rendered = 0, overlap = 0, occluded = 0, depth_count = 0, chroma_count = 0;
  double depth_sum = 0, chroma_sum = 0;
  const double clip = options_.depth_clip_rel * diameter_m_;
  const double margin = options_.occlusion_margin_rel * diameter_m_;
  for (int y = 0; y < n; ++y) {
    const float* rz = buffers.depth.ptr<float>(y);
    const uint8_t* om = roi_mask_.ptr<uint8_t>(y);
    const float* oz = use_depth_ ? roi_depth_.ptr<float>(y) : nullptr;
    const uint8_t* hidden = roi_occluded_.empty() ? nullptr : roi_occluded_.ptr<uint8_t>(y);
    for (int x = 0; x < n; ++x) {
      if (rz[x] <= 0) continue;
      const bool observed = om[x] != 0;
      if (!observed && ((oz != nullptr && oz[x] > 0 && oz[x] < rz[x] - margin) ||
                        (hidden != nullptr && hidden[x] != 0))) {
        ++occluded;  // something is in front of the rendered surface: not evidence against it
        continue;
      }
      ++rendered;
      if (!observed) continue;
      ++overlap;
      if (oz != nullptr && oz[x] > 0) {
        depth_sum += std::min(std::abs(static_cast<double>(rz[x]) - oz[x]), clip);
        ++depth_count;
      }
      if (use_colour_) {
        const cv::Vec2f r = Chromaticity(buffers.color.at<cv::Vec3b>(y, x));
        const cv::Vec2f o = roi_chroma_.at<cv::Vec2f>(y, x);
        chroma_sum += std::abs(r[0] - o[0]) + std::abs(r[1] - o[1]);
        ++chroma_count;
      }
    }
  }
  r.mask_f1 = rendered + roi_mask_area_ > 0 ? 2.0 * overlap / (rendered + roi_mask_area_) : 0.0;
  r.visible_ratio =
      std::clamp(static_cast<double>(roi_mask_area_) / std::max(1, rendered + occluded), 0.0, 1.0);
  r.overlap_fraction = roi_mask_area_ > 0 ? static_cast<double>(overlap) / roi_mask_area_ : 0.0;
  if (use_depth_) {
    r.depth_used = true;
    // Observed pixels without rendered support count as clipped residuals.
    const int missing = std::max(0, roi_mask_area_ - overlap);
    const double total = depth_sum + missing * clip;
    const int count = depth_count + missing;
    r.depth_residual = count > 0 ? total / count / diameter_m_ : options_.depth_clip_rel;
  }
  if (chroma_count > 0)
    r.chroma_residual = chroma_sum / chroma_count;
  else if (use_colour_)
    r.chroma_residual = 0.5;
  return r;
}

std::vector<double> EmissionScorer::Combine(
    const std::vector<CandidateResiduals>& residuals) const {
  const size_t k = residuals.size();
  std::vector<double> f1(k), depth(k), chroma(k), centre(k), support(k);
  for (size_t h = 0; h < k; ++h) {
    f1[h] = residuals[h].mask_f1;
    depth[h] = residuals[h].depth_residual;
    chroma[h] = residuals[h].chroma_residual;
    centre[h] = residuals[h].centre_px;
    support[h] = residuals[h].support;
  }
  const auto z_f1 = RobustZ(f1, options_.floor_f1);
  const auto z_depth = RobustZ(depth, options_.floor_depth);
  const auto z_chroma = RobustZ(chroma, options_.floor_chroma);
  const auto z_centre = RobustZ(centre, options_.floor_centre_px);
  const auto z_support = RobustZ(support, options_.floor_support);
  std::vector<double> e(k);
  for (size_t h = 0; h < k; ++h) {
    e[h] = options_.w_f1 * z_f1[h] + options_.w_support * z_support[h];
    if (use_centre_) e[h] -= options_.w_centre * z_centre[h];
    if (use_depth_) e[h] -= options_.w_depth * z_depth[h];
    if (use_colour_) e[h] -= options_.w_chroma * z_chroma[h];
  }
  return e;
}

double EmissionConfidence(const CandidateResiduals& r) {
  double c = std::clamp((r.mask_f1 - 0.3) / 0.6, 0.0, 1.0);
  if (r.depth_used) c *= std::exp(-r.depth_residual / 0.05);
  return std::clamp(c, 0.0, 1.0);
}

}  // namespace grcpose
