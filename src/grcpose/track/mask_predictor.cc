#include "grcpose/track/mask_predictor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "grcpose/core/error.h"
#include "grcpose/track/morphology.h"

namespace grcpose {
namespace {

cv::Mat Ellipse(int radius_px) {
  const int r = std::max(1, radius_px);
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1));
}

cv::Rect Padded(const cv::Rect& r, int pad, const cv::Size& size) {
  return cv::Rect(r.x - pad, r.y - pad, r.width + 2 * pad, r.height + 2 * pad) &
         cv::Rect(0, 0, size.width, size.height);
}

// Median measured depth (m) inside `mask` (`scale`: image pixels per mask pixel) and the
// mask's pixel count; depth 0 without measured depth or with fewer than 8 valid pixels.
std::pair<double, int> MedianMeasuredDepth(const FrameInput& frame, const cv::Mat& mask,
                                           int scale) {
  if (frame.depth.empty() || frame.depth_kind != DepthKind::kMeasured) return {0.0, 0};
  std::vector<float> z;
  int count = 0;
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* in = mask.ptr<uint8_t>(y);
    const int yy = std::min(frame.depth.rows - 1, y * scale);
    const float* d = frame.depth.ptr<float>(yy);
    for (int x = 0; x < mask.cols; ++x) {
      if (!in[x]) continue;
      ++count;
      const float v = d[std::min(frame.depth.cols - 1, x * scale)];
      if (v > 0) z.push_back(v);
    }
  }
  if (z.size() < 8) return {0.0, count};
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  return {z[z.size() / 2], count};
}

// Area in square metres of `count` mask pixels (at 1 / `scale` of the frame's resolution) at
// depth `z_m`; 0 when the depth is unknown (0).
double MetricArea(const FrameInput& frame, int count, int scale, double z_m) {
  return static_cast<double>(count) * scale * scale * z_m * z_m /
         (frame.camera.fx * frame.camera.fy);
}

// How the observed colour compares with the rendered surface's, pixel by pixel of `roi`: the L1
// distance of their chromaticities (r, g) / (r + g + b), the smallest over the rendered 3x3
// neighbourhood (a pose a pixel off still matches its texture). Chromaticities are computed
// once; distances only where asked for.
class RenderedChroma {
 public:
  RenderedChroma(const cv::Mat& bgr, const cv::Mat& rendered_bgr, const cv::Mat& rendered_depth,
                 const cv::Rect& roi, int min_brightness)
      : roi_(roi) {
    const cv::Rect padded = cv::Rect(roi.x - 1, roi.y - 1, roi.width + 2, roi.height + 2) &
                            cv::Rect(0, 0, bgr.cols, bgr.rows);
    offset_ = padded.tl();
    observed_ = ChromaticityImage(bgr(padded), cv::Mat(), min_brightness);
    rendered_ = ChromaticityImage(rendered_bgr(padded), rendered_depth(padded), min_brightness);
  }
  // -1 where the observed pixel is too dark or no rendered neighbour has a chromaticity.
  float Distance(int x, int y) const {
    const int px = roi_.x + x - offset_.x, py = roi_.y + y - offset_.y;
    const cv::Vec2f o = observed_.at<cv::Vec2f>(py, px);
    if (o[0] < 0) return -1.0f;
    float best = std::numeric_limits<float>::infinity();
    for (int yy = std::max(0, py - 1); yy <= std::min(rendered_.rows - 1, py + 1); ++yy) {
      for (int xx = std::max(0, px - 1); xx <= std::min(rendered_.cols - 1, px + 1); ++xx) {
        const cv::Vec2f r = rendered_.at<cv::Vec2f>(yy, xx);
        if (r[0] >= 0) best = std::min(best, std::abs(o[0] - r[0]) + std::abs(o[1] - r[1]));
      }
    }
    return std::isfinite(best) ? best : -1.0f;
  }

 private:
  // (-1, -1) where B + G + R is below min_brightness or (when `covered` is given) nothing is.
  static cv::Mat ChromaticityImage(const cv::Mat& bgr, const cv::Mat& covered, int min_brightness) {
    cv::Mat out(bgr.size(), CV_32FC2, cv::Scalar(-1.0f, -1.0f));
    for (int y = 0; y < bgr.rows; ++y) {
      for (int x = 0; x < bgr.cols; ++x) {
        if (!covered.empty() && !(covered.at<float>(y, x) > 0)) continue;
        const cv::Vec3b c = bgr.at<cv::Vec3b>(y, x);
        if (c[0] + c[1] + c[2] < min_brightness) continue;
        out.at<cv::Vec2f>(y, x) = grcpose::Chromaticity(c);
      }
    }
    return out;
  }

  cv::Rect roi_;
  cv::Point offset_;
  cv::Mat observed_, rendered_;  // CV_32FC2 over roi padded by a pixel
};

// Depth range of the rendered surface (0 where nothing is rendered).
std::pair<double, double> RenderedDepthRange(const cv::Mat& rendered_depth) {
  double z_min = std::numeric_limits<double>::infinity(), z_max = 0;
  for (int y = 0; y < rendered_depth.rows; ++y) {
    const float* zr = rendered_depth.ptr<float>(y);
    for (int x = 0; x < rendered_depth.cols; ++x) {
      if (zr[x] > 0) z_min = std::min<double>(z_min, zr[x]), z_max = std::max<double>(z_max, zr[x]);
    }
  }
  return {z_min, z_max};
}

// Depth range (10th to 90th percentile) measured inside `region`: where the object is, from a
// shape prior that follows the image rather than the pose. Empty range without readings.
std::pair<double, double> MeasuredDepthRange(const cv::Mat& depth, const cv::Mat& region) {
  std::vector<float> z;
  for (int y = 0; y < depth.rows; ++y) {
    const float* d = depth.ptr<float>(y);
    const uint8_t* r = region.ptr<uint8_t>(y);
    for (int x = 0; x < depth.cols; ++x) {
      if (r[x] && d[x] > 0) z.push_back(d[x]);
    }
  }
  if (z.size() < 8) return {std::numeric_limits<double>::infinity(), 0.0};
  const size_t lo = z.size() / 10, hi = z.size() - 1 - z.size() / 10;
  std::nth_element(z.begin(), z.begin() + lo, z.end());
  const double z_lo = z[lo];
  std::nth_element(z.begin(), z.begin() + hi, z.end());
  return {z_lo, static_cast<double>(z[hi])};
}

}  // namespace

const char* MaskSourceName(MaskSource source) {
  switch (source) {
    case MaskSource::kGiven:
      return "given";
    case MaskSource::kPredicted:
      return "predicted";
    case MaskSource::kSearched:
      return "searched";
    case MaskSource::kNone:
      return "none";
  }
  return "?";
}

std::string MaskPredictorOptions::Validate() const {
  if (band_px < 1 || band_px > 64) return "mask band_px must be in [1, 64]";
  if (!(depth_tolerance_rel > 0)) return "mask depth_tolerance_rel must be > 0";
  if (histogram_bins < 2 || histogram_bins > 64) return "mask histogram_bins must be in [2, 64]";
  if (!(update_rate >= 0 && update_rate <= 1)) return "mask update_rate must be in [0, 1]";
  if (!(min_support >= 0 && min_support <= 1)) return "mask min_support must be in [0, 1]";
  if (!(min_support_measured_depth >= 0 && min_support_measured_depth <= 1)) {
    return "mask min_support_measured_depth must be in [0, 1]";
  }
  if (min_pixels < 1) return "mask min_pixels must be >= 1";
  if (search_after_frames < 0) return "mask search_after_frames must be >= 0";
  if (!(near_search_radius >= 0)) return "mask near_search_radius must be >= 0";
  if (!(prior_reach_rel >= 0)) return "mask prior_reach_rel must be >= 0";
  if (!(search_max_depth_ratio >= 1)) return "mask search_max_depth_ratio must be >= 1";
  if (!(search_max_metric_ratio >= search_min_area_ratio)) {
    return "mask search_max_metric_ratio must be >= search_min_area_ratio";
  }
  if (!(min_visible_fraction > 0 && min_visible_fraction <= 1)) {
    return "mask min_visible_fraction must be in (0, 1]";
  }
  if (!(search_min_area_ratio > 0 && search_max_area_ratio >= search_min_area_ratio)) {
    return "mask search area ratios must satisfy 0 < min <= max";
  }
  if (!(rendered_colour_match >= 0 && rendered_colour_match <= 2)) {
    return "mask rendered_colour_match must be in [0, 2]";
  }
  if (colour_match_min_brightness < 0 || colour_match_min_brightness > 765) {
    return "mask colour_match_min_brightness must be in [0, 765]";
  }
  return {};
}

int ColourModel::Bin(const cv::Vec3b& c) const {
  const int b = c[0] * bins_ / 256, g = c[1] * bins_ / 256, r = c[2] * bins_ / 256;
  return (b * bins_ + g) * bins_ + r;
}

void ColourModel::Learn(const cv::Mat& bgr, const cv::Mat& mask, int background_band_px,
                        double rate) {
  const cv::Mat fg_mask = mask > 0;
  const int area = cv::countNonZero(fg_mask);
  if (area == 0 || rate <= 0) return;
  const cv::Rect roi = Padded(cv::boundingRect(fg_mask), background_band_px + 1, bgr.size());
  const cv::Mat outer = DilateByEllipse(fg_mask(roi), std::max(1, background_band_px));
  const size_t n = static_cast<size_t>(bins_) * bins_ * bins_;
  std::vector<float> fg(n, 0.f), bg(n, 0.f);
  double fg_sum = 0, bg_sum = 0;
  for (int y = 0; y < roi.height; ++y) {
    const cv::Vec3b* px = bgr.ptr<cv::Vec3b>(roi.y + y) + roi.x;
    const uint8_t* in = fg_mask.ptr<uint8_t>(roi.y + y) + roi.x;
    const uint8_t* near = outer.ptr<uint8_t>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (in[x]) {
        fg[Bin(px[x])] += 1.f;
        fg_sum += 1;
      } else if (near[x]) {
        bg[Bin(px[x])] += 1.f;
        bg_sum += 1;
      }
    }
  }
  // The rest of the image (every second pixel) joins the background at half the weight of
  // the local band, so that a whole-image search is not drawn to background colours.
  std::vector<float> far(n, 0.f);
  double far_sum = 0;
  for (int y = 0; y < bgr.rows; y += 2) {
    const cv::Vec3b* px = bgr.ptr<cv::Vec3b>(y);
    const bool row_in_roi = y >= roi.y && y < roi.y + roi.height;
    for (int x = 0; x < bgr.cols; x += 2) {
      if (row_in_roi && x >= roi.x && x < roi.x + roi.width) continue;
      far[Bin(px[x])] += 1.f;
      far_sum += 1;
    }
  }
  for (size_t i = 0; i < n; ++i) {
    fg[i] = static_cast<float>(fg[i] / fg_sum);
    const double local = bg_sum > 0 ? bg[i] / bg_sum : 0.0,
                 global = far_sum > 0 ? far[i] / far_sum : 0.0;
    bg[i] =
        static_cast<float>(bg_sum > 0 && far_sum > 0 ? (2 * local + global) / 3 : local + global);
  }
  if (fg_.empty() || rate >= 1) {
    fg_ = std::move(fg);
    bg_ = std::move(bg);
    return;
  }
  const float a = static_cast<float>(rate);
  for (size_t i = 0; i < n; ++i) {
    fg_[i] = (1 - a) * fg_[i] + a * fg[i];
    bg_[i] = (1 - a) * bg_[i] + a * bg[i];
  }
}

cv::Mat ColourModel::ForegroundProbability(const cv::Mat& bgr, const cv::Rect& roi) const {
  cv::Mat p(roi.size(), CV_32F, cv::Scalar(0.5));
  if (Empty()) return p;
  constexpr float kFloor = 1e-4f;  // a bin seen on neither side carries no evidence
  for (int y = 0; y < roi.height; ++y) {
    const cv::Vec3b* px = bgr.ptr<cv::Vec3b>(roi.y + y) + roi.x;
    float* out = p.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x) {
      const int b = Bin(px[x]);
      const float f = fg_[b] + kFloor, g = bg_[b] + kFloor;
      out[x] = f / (f + g);
    }
  }
  return p;
}

MaskPredictor::MaskPredictor(const MaskPredictorOptions& options)
    : options_(options), colour_(options.histogram_bins) {
  if (const std::string e = options_.Validate(); !e.empty()) throw OptionsError(e);
}

void MaskPredictor::Observe(const FrameInput& frame, const cv::Mat& mask, bool given) {
  const int area = cv::countNonZero(mask);
  if (area < options_.min_pixels) return;
  const cv::Moments m = cv::moments(mask, true);
  last_centroid_ = cv::Point2d(m.m10 / m.m00, m.m01 / m.m00);
  if (given) reference_area_ = area;
  const auto [z_m, count] = MedianMeasuredDepth(frame, mask, 1);
  if (given && z_m > 0) reference_metric_area_ = MetricArea(frame, count, 1, z_m);
  if (z_m > 0) last_depth_m_ = z_m;
  const double rate = colour_.Empty() ? 1.0 : (given ? 0.3 : options_.update_rate);
  colour_.Learn(frame.bgr, mask, 3 * options_.band_px, rate);
}

MaskPrediction MaskPredictor::Predict(const FrameInput& frame, const cv::Mat& rendered_depth,
                                      double diameter_m, int unsupported_frames,
                                      const cv::Mat& prior, const cv::Mat& rendered_bgr) const {
  MaskPrediction prediction;
  if (!rendered_depth.empty()) {
    prediction = FromRendering(frame, rendered_depth, diameter_m, unsupported_frames > 0, prior,
                               rendered_bgr);
    // Shortly after supported frames the whole-image search does not run yet (it is for an
    // object that stayed lost): a weak prediction is replaced by an object-coloured blob near
    // the last mask (a fast move), else kept (partial occlusion).
    if (prediction.reliable) return prediction;
    if (unsupported_frames < options_.search_after_frames) {
      const cv::Rect box = cv::boundingRect(rendered_depth > 0);
      const double radius = options_.near_search_radius * std::max(box.width, box.height);
      if (radius <= 0 || !last_centroid_) return prediction;
      MaskPrediction near = Search(frame, radius);
      return near.source == MaskSource::kSearched ? near : prediction;
    }
  }
  MaskPrediction searched = Search(frame);
  if (searched.source == MaskSource::kSearched || prediction.mask.empty()) return searched;
  // Nothing found elsewhere: what the rendering kept (possibly nothing: the object is hidden).
  return prediction;
}

// The shape prior's pixels (0/255) within prior_reach_rel silhouette sizes of the silhouette's
// bounding box; empty without a prior.
cv::Mat MaskPredictor::PriorNearSilhouette(const cv::Mat& prior, const cv::Mat& silhouette) const {
  if (prior.empty()) return {};
  const cv::Mat binary = prior > 0;
  if (options_.prior_reach_rel <= 0) return binary;
  const cv::Rect box = cv::boundingRect(silhouette);
  const int pad = static_cast<int>(options_.prior_reach_rel * std::max(box.width, box.height));
  const cv::Rect keep = Padded(box, pad, prior.size());
  cv::Mat near(prior.size(), CV_8U, cv::Scalar(0));
  binary(keep).copyTo(near(keep));
  return near;
}

// The rendered silhouette S of the predicted pose, decided pixel by pixel inside its dilation
// (by a sixth of its size, a third when `widen`; at least band_px). Depth, where measured, rejects
// pixels off the rendered surface (occluders in front, background behind) and, outside S, pixels
// off the object's depth range. Colour P(fg | c) keeps the core of S unless clearly background
// (>= 0.2), the band along its boundary when object-like (>= 0.5), and pixels outside S when
// clearly object-coloured (>= 0.65; >= 0.35 with depth agreeing). Without measured depth, a
// pixel of S whose colour matches the rendered colour (`rendered_bgr`) is kept too.
MaskPrediction MaskPredictor::FromRendering(const FrameInput& frame, const cv::Mat& rendered_depth,
                                            double diameter_m, bool widen, const cv::Mat& prior,
                                            const cv::Mat& rendered_bgr) const {
  MaskPrediction out;
  out.source = MaskSource::kPredicted;
  out.mask = cv::Mat::zeros(frame.bgr.size(), CV_8U);
  const cv::Mat silhouette = rendered_depth > 0;
  const int area = cv::countNonZero(silhouette);
  if (area < options_.min_pixels) return out;
  const cv::Mat near_prior = PriorNearSilhouette(prior, silhouette);
  const bool use_prior = !near_prior.empty() && cv::countNonZero(near_prior) >= options_.min_pixels;
  const cv::Mat shape = use_prior ? near_prior : silhouette;
  const cv::Rect shape_box = cv::boundingRect(shape);
  const cv::Rect box = shape_box | cv::boundingRect(silhouette);
  const int band = options_.band_px;
  // The mask may reach beyond the shape by a sixth of the object's size (it follows the image,
  // not only the predicted pose), a third when the pose is stale.
  const int size_px = std::max(shape_box.width, shape_box.height);
  const int reach = std::max(band, widen ? size_px / 3 : size_px / 6);
  const cv::Rect roi = Padded(box, reach + 1, frame.bgr.size());
  cv::Mat inner;
  cv::erode(shape(roi), inner, Ellipse(band));
  const cv::Mat outer = DilateByEllipse(shape(roi), std::max(1, reach));
  const cv::Mat p = colour_.ForegroundProbability(frame.bgr, roi);
  // Without measured depth, the observed colour is compared with the rendered surface's where
  // no depth is read.
  const bool compare_colour = options_.rendered_colour_match > 0 && !rendered_bgr.empty() &&
                              frame.depth_kind != DepthKind::kMeasured && !colour_.Empty();
  const std::optional<RenderedChroma> chroma =
      compare_colour
          ? std::optional<RenderedChroma>(std::in_place, frame.bgr, rendered_bgr, rendered_depth,
                                          roi, options_.colour_match_min_brightness)
          : std::nullopt;
  const bool has_depth = !frame.depth.empty();
  const double tol = std::max(0.01, options_.depth_tolerance_rel * diameter_m);
  const auto [z_min, z_max] =
      use_prior && has_depth
          ? MeasuredDepthRange(frame.depth(roi), cv::countNonZero(inner) >= 8 ? inner : shape(roi))
          : RenderedDepthRange(rendered_depth(roi));
  int depth_checked = 0, depth_agree = 0, occluded = 0, kept = 0;
  double colour_evidence = 0, occluded_colour = 0;
  for (int y = 0; y < roi.height; ++y) {
    const float* zr = rendered_depth.ptr<float>(roi.y + y) + roi.x;
    const float* zm = has_depth ? frame.depth.ptr<float>(roi.y + y) + roi.x : nullptr;
    const uint8_t* in = inner.ptr<uint8_t>(y);
    const uint8_t* near = outer.ptr<uint8_t>(y);
    const uint8_t* in_shape = shape.ptr<uint8_t>(roi.y + y) + roi.x;
    const float* prob = p.ptr<float>(y);
    uint8_t* dst = out.mask.ptr<uint8_t>(roi.y + y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      const bool on_surface = zr[x] > 0;
      const bool measured = zm != nullptr && zm[x] > 0;
      const bool in_range = measured && zm[x] >= z_min - tol && zm[x] <= z_max + tol;
      bool depth_ok = true, agree = false;
      if (measured && on_surface) {
        agree = std::abs(zm[x] - zr[x]) <= tol;
        ++depth_checked;
        depth_agree += agree;
        // In front and not object-coloured: an occluder (object colour in front means the
        // pose is behind the object, which is no occlusion).
        if (zm[x] < zr[x] - tol && prob[x] < 0.5f) {
          ++occluded;
          occluded_colour += std::max(0.f, 2 * prob[x] - 1);
        }
        depth_ok = agree || (use_prior && in_range);
      } else if (measured) {
        depth_ok = in_range;
      }
      if (on_surface) colour_evidence += std::max(0.f, 2 * prob[x] - 1);
      if (!near[x]) continue;
      const float need = in[x] || agree              ? 0.2f
                         : in_shape[x] || on_surface ? 0.5f
                                                     : (measured && depth_ok ? 0.35f : 0.65f);
      // The rendered surface's own colour seen there: the object, whatever the colour model
      // (learned from earlier masks) makes of that colour.
      bool fg = depth_ok && (colour_.Empty() ? in_shape[x] != 0 : prob[x] >= need);
      if (!fg && depth_ok && chroma && on_surface && !measured) {
        const float d = chroma->Distance(x, y);
        fg = d >= 0 && d <= options_.rendered_colour_match;
      }
      if (fg) {
        dst[x] = 255;
        ++kept;
      }
    }
  }
  cv::morphologyEx(out.mask(roi), out.mask(roi), cv::MORPH_OPEN, Ellipse(1));
  // Support: how clearly object-coloured the silhouette is (colours the model has never seen,
  // P = 0.5, count as none) and, where depth is measured, the fraction of it on the rendered
  // surface, discounted when the colour disagrees (a pose drifted onto a supporting surface
  // agrees with its depth).
  // Pixels of the silhouette behind an occluder (measured depth in front of it) are neither
  // support nor evidence against it, as long as at least min_visible_fraction of it is seen.
  const int seen = depth_checked - occluded;
  const bool occlusion_aware =
      has_depth && occluded > 0 && seen >= options_.min_visible_fraction * depth_checked;
  const double colour_support =
      colour_.Empty()   ? 0.0
      : occlusion_aware ? (colour_evidence - occluded_colour) / std::max(1, area - occluded)
                        : colour_evidence / area;
  const bool depth_support = has_depth && depth_checked > area / 4;
  out.support = depth_support
                    ? static_cast<double>(depth_agree) / (occlusion_aware ? seen : depth_checked) *
                          (colour_.Empty() ? 1.0 : std::min(1.0, colour_support / 0.5))
                    : colour_support;
  const double min_support = depth_support && frame.depth_kind == DepthKind::kMeasured
                                 ? options_.min_support_measured_depth
                                 : options_.min_support;
  out.reliable = out.support >= min_support && kept >= options_.min_pixels;
  if (!out.reliable && out.support < 0.5 * min_support) out.mask.setTo(0);
  return out;
}

// Re-acquisition: the most object-coloured blob of plausible size in the whole image
// (at half resolution), when the colour model is known.
MaskPrediction MaskPredictor::Search(const FrameInput& frame, double max_distance_px) const {
  const cv::Mat& bgr = frame.bgr;
  MaskPrediction out;
  out.mask = cv::Mat::zeros(bgr.size(), CV_8U);
  if (colour_.Empty()) return out;
  cv::Mat small;
  cv::resize(bgr, small, cv::Size(bgr.cols / 2, bgr.rows / 2), 0, 0, cv::INTER_AREA);
  const cv::Mat p = colour_.ForegroundProbability(small, cv::Rect(0, 0, small.cols, small.rows));
  cv::Mat candidate = p >= 0.7f;
  cv::morphologyEx(candidate, candidate, cv::MORPH_OPEN, Ellipse(1));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(candidate, labels, stats, centroids, 8, CV_32S);
  std::vector<double> p_sum(n, 0.0);
  for (int y = 0; y < labels.rows; ++y) {
    const int* label = labels.ptr<int>(y);
    const float* prob = p.ptr<float>(y);
    for (int x = 0; x < labels.cols; ++x) p_sum[label[x]] += prob[x];
  }
  const double reference = reference_area_ > 0 ? reference_area_ / 4.0 : 0.0;
  int best = -1;
  double best_score = 0;
  for (int c = 1; c < n; ++c) {
    const double a = stats.at<int>(c, cv::CC_STAT_AREA);
    if (4 * a < options_.min_pixels) continue;
    if (reference > 0 && (a < options_.search_min_area_ratio * reference ||
                          a > options_.search_max_area_ratio * reference)) {
      continue;
    }
    // How object-coloured the blob is, less a penalty for an implausible size and for the
    // distance from where the object was last seen. With measured depth, a blob whose size in
    // metres does not fit the object's (a look-alike further away or nearer) is rejected.
    const double mean_p = p_sum[c] / a;
    if (mean_p < 0.85) continue;
    const cv::Point2d centre(2 * centroids.at<double>(c, 0), 2 * centroids.at<double>(c, 1));
    if (max_distance_px > 0 && cv::norm(centre - *last_centroid_) > max_distance_px) continue;
    if (last_depth_m_ > 0) {  // set whenever reference_metric_area_ is
      const auto [z_m, count] = MedianMeasuredDepth(frame, labels == c, 2);
      const double metric = MetricArea(frame, count, 2, z_m);
      if (reference_metric_area_ > 0 && metric > 0 &&
          (metric < options_.search_min_area_ratio * reference_metric_area_ ||
           metric > options_.search_max_metric_ratio * reference_metric_area_)) {
        continue;
      }
      // Nor does an object jump in depth while it is lost.
      if (z_m > 0 &&
          std::abs(std::log(z_m / last_depth_m_)) > std::log(options_.search_max_depth_ratio)) {
        continue;
      }
    }
    double score = mean_p - (reference > 0 ? 0.05 * std::abs(std::log(a / reference)) : 0.0);
    if (last_centroid_) {
      score -= 0.1 * cv::norm(centre - *last_centroid_) / std::hypot(bgr.cols, bgr.rows);
    }
    if (best < 0 || score > best_score) {
      best = c;
      best_score = score;
    }
  }
  if (best < 0) return out;
  cv::Mat blob = labels == best;
  cv::resize(blob, out.mask, bgr.size(), 0, 0, cv::INTER_NEAREST);
  out.source = MaskSource::kSearched;
  out.support = cv::mean(p, blob)[0];
  return out;
}

}  // namespace grcpose
