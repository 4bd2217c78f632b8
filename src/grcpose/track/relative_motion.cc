#include "grcpose/track/relative_motion.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <optional>
#include <vector>

#include "grcpose/core/error.h"
#include "grcpose/core/rng.h"
#include "grcpose/solvers/pnp.h"
#include "grcpose/solvers/sim3_ransac.h"
#include "grcpose/track/morphology.h"

namespace grcpose {
namespace {

cv::Mat ToGrey(const cv::Mat& image, const char* name) {
  if (image.empty()) throw InputError("RelativeMotionInput", std::string(name) + " is empty");
  if (image.type() == CV_8UC1) return image;
  if (image.type() == CV_8UC3) {
    cv::Mat grey;
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    return grey;
  }
  throw InputError("RelativeMotionInput", std::string(name) + " must be CV_8U or CV_8UC3");
}

void CheckAux(const cv::Mat& m, int type, const cv::Size& size, const char* name) {
  if (m.empty()) return;
  if (m.type() != type) {
    throw InputError("RelativeMotionInput", std::string(name) + " has the wrong type");
  }
  if (m.size() != size) {
    throw InputError("RelativeMotionInput", std::string(name) + " size differs from the image");
  }
}

void CheckCamera(const PinholeCamera& camera, const cv::Size& size, const char* name) {
  if (const std::string error = camera.Validate(); !error.empty()) {
    throw InputError("RelativeMotionInput", std::string(name) + ": " + error);
  }
  if (camera.width != size.width || camera.height != size.height) {
    throw InputError("RelativeMotionInput", std::string(name) + " size differs from the image");
  }
}

cv::Mat DilatedMask(const cv::Mat& mask, const cv::Size& size, int radius) {
  if (mask.empty()) return cv::Mat(size, CV_8U, cv::Scalar(255));
  return DilateByEllipse(mask, radius);
}

bool ValidDepth(float z) { return std::isfinite(z) && z > 0.0f; }

// Depth at continuous image point uv (pixel centres at x + 0.5), bilinear between the four
// surrounding pixel centres. nullopt unless the 3x3 pixels around uv all have readings that
// agree within max(jump_m, jump_fraction z): corners on silhouettes and depth edges mix
// foreground and background (and their flow follows the occluding contour, not the surface),
// so they are dropped rather than lifted to a wrong 3D point.
std::optional<double> SampleDepth(const cv::Mat& depth, const Vec2& uv, double jump_m,
                                  double jump_fraction) {
  const int px = static_cast<int>(std::floor(uv.x()));
  const int py = static_cast<int>(std::floor(uv.y()));
  if (px < 1 || py < 1 || px + 1 >= depth.cols || py + 1 >= depth.rows) return std::nullopt;
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const float z = depth.at<float>(py + dy, px + dx);
      if (!ValidDepth(z)) return std::nullopt;
      lo = std::min(lo, z);
      hi = std::max(hi, z);
    }
  }
  if (hi - lo > std::max(jump_m, jump_fraction * lo)) return std::nullopt;
  // The 2x2 centres around uv lie inside that 3x3 block.
  const double gx = uv.x() - 0.5, gy = uv.y() - 0.5;
  const int x0 = static_cast<int>(std::floor(gx)), y0 = static_cast<int>(std::floor(gy));
  const double ax = gx - x0, ay = gy - y0;
  const float z00 = depth.at<float>(y0, x0), z01 = depth.at<float>(y0, x0 + 1);
  const float z10 = depth.at<float>(y0 + 1, x0), z11 = depth.at<float>(y0 + 1, x0 + 1);
  return (1 - ay) * ((1 - ax) * z00 + ax * z01) + ay * ((1 - ax) * z10 + ax * z11);
}

// A corner of the previous frame that has depth: continuous image coordinates (pixel centres at
// +0.5) and its lifted world point y_{t-1}.
struct Corner {
  Vec2 uv;
  Vec3 world;
};

// Pyramidal LK restricted to a region of interest: the union of both (dilated) object regions
// grown by the LK window and the pyramid's reach, so that every track that can end inside the
// current region sees the same pixels as on the full image, at a fraction of the cost (the
// object covers a small part of a 640x480 frame). Outside the raw masks both images are set to
// one constant: otherwise a static textured background dominates the coarse pyramid levels,
// where the LK window covers the whole object, and pulls large object motions towards zero
// flow (the failure on an object moved in front of a fixed camera). The silhouette then moves
// with the object at every level.
struct FlowContext {
  cv::Point offset;                 // ROI origin in the full image (pixels)
  cv::Rect detect_box;              // previous region's box in ROI coordinates
  cv::Mat prev_roi, cur_roi;        // masked grey ROI images
  cv::Mat prev_region, cur_region;  // dilated masks in the ROI
  // Points whose whole LK window lies inside the raw mask (empty: no masks, all interior).
  // Windows across the silhouette see the constant fill, whose edge is the mask's edge: a mask
  // off by a pixel or two biases those tracks by a similar amount.
  cv::Mat prev_interior, cur_interior;
  std::vector<cv::Mat> prev_pyramid, cur_pyramid;
  int levels = 0;                // pyramid levels above the base actually built
  cv::Point2f mask_shift{0, 0};  // centroid(cur mask) - centroid(prev mask), pixels
};

std::optional<cv::Point2d> MaskCentroid(const cv::Mat& binary) {
  const cv::Moments m = cv::moments(binary, /*binaryImage=*/true);
  if (!(m.m00 > 0)) return std::nullopt;
  return cv::Point2d(m.m10 / m.m00, m.m01 / m.m00);
}

// Returns false when a region is empty (object invisible in one of the frames).
// `mask_images`: the images are set to one grey outside their masks (else only the regions
// bound the corners and the tracks).
bool PrepareFlow(const cv::Mat& prev_grey, const cv::Mat& cur_grey, const cv::Mat& prev_mask,
                 const cv::Mat& cur_mask, bool mask_images, const RelativeMotionOptions& options,
                 FlowContext& ctx) {
  const cv::Size size = prev_grey.size();
  const cv::Mat prev_region = DilatedMask(prev_mask, size, options.mask_dilation_px);
  const cv::Mat cur_region = DilatedMask(cur_mask, size, options.mask_dilation_px);
  const cv::Rect prev_box = cv::boundingRect(prev_region);
  const cv::Rect cur_box = cv::boundingRect(cur_region);
  if (prev_box.empty() || cur_box.empty()) return false;
  // Outside both boxes the masked images are one constant, and so is their reflected border
  // at every pyramid level: half a window of margin makes the ROI flow identical to the
  // full-image flow.
  const int margin = options.lk_window_px / 2 + 2;
  cv::Rect roi = prev_box | cur_box;
  roi.x -= margin;
  roi.y -= margin;
  roi.width += 2 * margin;
  roi.height += 2 * margin;
  roi &= cv::Rect(0, 0, size.width, size.height);
  ctx.offset = roi.tl();
  ctx.detect_box = (prev_box - roi.tl()) & cv::Rect(0, 0, roi.width, roi.height);
  ctx.prev_region = prev_region(roi);
  ctx.cur_region = cur_region(roi);
  ctx.prev_roi = prev_grey(roi).clone();
  ctx.cur_roi = cur_grey(roi).clone();
  if (!prev_mask.empty() && !cur_mask.empty()) {
    const cv::Mat prev_in = prev_mask(roi) != 0, cur_in = cur_mask(roi) != 0;
    if (mask_images) {
      const double fill = cv::mean(ctx.prev_roi, prev_in)[0];
      ctx.prev_roi.setTo(cv::Scalar(fill), ~prev_in);
      ctx.cur_roi.setTo(cv::Scalar(fill), ~cur_in);
    }
    const cv::Mat window_kernel = cv::getStructuringElement(
        cv::MORPH_RECT, cv::Size(options.lk_window_px, options.lk_window_px));
    cv::erode(prev_in, ctx.prev_interior, window_kernel, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT,
              cv::Scalar(0));
    cv::erode(cur_in, ctx.cur_interior, window_kernel, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT,
              cv::Scalar(0));
    const std::optional<cv::Point2d> c0 = MaskCentroid(prev_in), c1 = MaskCentroid(cur_in);
    if (c0 && c1) ctx.mask_shift = cv::Point2f(*c1 - *c0);
  }
  const cv::Size window(options.lk_window_px, options.lk_window_px);
  ctx.levels =
      cv::buildOpticalFlowPyramid(ctx.prev_roi, ctx.prev_pyramid, window, options.lk_max_level);
  ctx.levels = std::min(ctx.levels, cv::buildOpticalFlowPyramid(ctx.cur_roi, ctx.cur_pyramid,
                                                                window, options.lk_max_level));
  return true;
}

int RefineWindow(const RelativeMotionOptions& options) {
  return options.refine_lk_window_px > 0
             ? std::min(options.refine_lk_window_px, options.lk_window_px)
             : options.lk_window_px;
}

// Tracks that survived one LK pass.
struct Tracked {
  std::vector<int> index;      // into the corners
  std::vector<Vec2> cur_uv;    // continuous full-image coordinates
  std::vector<char> interior;  // LK windows inside both masks
};

bool Inside(const cv::Mat& binary, const cv::Point2f& p) {
  if (binary.empty()) return true;
  const cv::Point cell(static_cast<int>(std::floor(p.x + 0.5f)),
                       static_cast<int>(std::floor(p.y + 0.5f)));
  return cv::Rect(0, 0, binary.cols, binary.rows).contains(cell) &&
         binary.at<unsigned char>(cell) != 0;
}

// Tracks `from` (ROI OpenCV coordinates, pixel centres at integers; corner `index[k]`) starting
// at `guess` with `max_level` pyramid levels, then back from the result starting at the mirrored
// guess; keeps track k iff both converge, |back - from| < max_forward_backward_px and the end
// point lies in the current region.
Tracked TrackPoints(const FlowContext& ctx, const std::vector<cv::Point2f>& from,
                    const std::vector<cv::Point2f>& guess, const std::vector<int>& index,
                    int max_level, int window_px, const RelativeMotionOptions& options) {
  Tracked out;
  if (from.empty()) return out;
  const cv::Size window(window_px, window_px);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                  options.lk_max_iterations, options.lk_epsilon);
  std::vector<cv::Point2f> forward = guess, backward(from.size());
  std::vector<unsigned char> status_fw, status_bw;
  std::vector<float> error_fw, error_bw;
  const int level = std::min(max_level, ctx.levels);
  cv::calcOpticalFlowPyrLK(ctx.prev_pyramid, ctx.cur_pyramid, from, forward, status_fw, error_fw,
                           window, level, criteria, cv::OPTFLOW_USE_INITIAL_FLOW);
  // The backward pass starts where the forward guess's error mirrors: from + (forward - guess).
  for (size_t k = 0; k < from.size(); ++k) backward[k] = from[k] + (forward[k] - guess[k]);
  cv::calcOpticalFlowPyrLK(ctx.cur_pyramid, ctx.prev_pyramid, forward, backward, status_bw,
                           error_bw, window, level, criteria, cv::OPTFLOW_USE_INITIAL_FLOW);
  for (size_t k = 0; k < from.size(); ++k) {
    if (!status_fw[k] || !status_bw[k]) continue;
    const cv::Point2f d = backward[k] - from[k];
    if (!(std::hypot(d.x, d.y) < options.max_forward_backward_px)) continue;
    if (!Inside(ctx.cur_region, forward[k])) continue;
    out.index.push_back(index[k]);
    // OpenCV puts pixel centres at integers; grcpose at x + 0.5 (geometry/camera.h).
    out.cur_uv.emplace_back(forward[k].x + ctx.offset.x + 0.5, forward[k].y + ctx.offset.y + 0.5);
    out.interior.push_back(Inside(ctx.prev_interior, from[k]) &&
                           Inside(ctx.cur_interior, forward[k]));
  }
  return out;
}

double Quality(double inlier_ratio, int num_inliers, const RelativeMotionOptions& options) {
  const double support = std::min(1.0, num_inliers / options.full_quality_inliers);
  return std::clamp(inlier_ratio * support, 0.0, 1.0);
}

void MarkInvalid(RelativeMotionReport& report, const std::string& why) {
  report.edge = MotionEdge{};  // identity, quality 0 < kMinQuality: transport gate closed
  report.method = MotionMethod::kNone;
  report.message = why;
}

// One robust fit of dG on tracked corners: 3D-3D Kabsch when both depths are measured and
// enough tracks have current depth, else (or if that fails) PnP of the lifted previous points.
// Fills the report's fit fields; returns false (report marked invalid) when no fit succeeds.
bool FitMotion(const RelativeMotionInput& input, const RelativeMotionOptions& options,
               const std::vector<Corner>& corners, const Tracked& all, Rng& rng,
               RelativeMotionReport& report) {
  report.num_tracks = static_cast<int>(all.index.size());
  report.num_interior = static_cast<int>(std::count(all.interior.begin(), all.interior.end(), 1));
  // Prefer the tracks whose LK windows stay off the silhouettes when there are enough of them.
  const bool interior_only =
      options.min_interior_tracks > 0 && report.num_interior >= options.min_interior_tracks;
  std::vector<int> tracked;
  std::vector<Vec2> cur_uv;
  for (size_t j = 0; j < all.index.size(); ++j) {
    if (interior_only && !all.interior[j]) continue;
    tracked.push_back(all.index[j]);
    cur_uv.push_back(all.cur_uv[j]);
  }
  report.num_lifted = static_cast<int>(tracked.size());
  if (report.num_lifted < options.min_inliers) {
    MarkInvalid(report, "too few forward-backward consistent tracks");
    return false;
  }
  if (!input.prev_depth.empty() && !input.cur_depth.empty()) {
    const Sim3d cur_world_from_cam = input.cur_cam_from_world.Inverse();
    std::vector<Vec3> src, tgt;
    for (size_t j = 0; j < tracked.size(); ++j) {
      const std::optional<double> z1 =
          SampleDepth(input.cur_depth, cur_uv[j], options.depth_discontinuity_m,
                      options.depth_discontinuity_fraction);
      if (!z1.has_value()) continue;
      src.push_back(corners[tracked[j]].world);
      tgt.push_back(cur_world_from_cam * input.cur_camera.Unproject(cur_uv[j], *z1));
    }
    if (static_cast<int>(src.size()) >= options.min_inliers) {
      Sim3RansacOptions kabsch;
      kabsch.max_iterations = options.kabsch_iterations;
      kabsch.inlier_threshold_m =
          std::max(options.kabsch_threshold_m,
                   input.object_diameter_m > 0
                       ? options.kabsch_threshold_diameter_fraction * input.object_diameter_m
                       : 0.0);
      kabsch.min_inliers = options.min_inliers;
      kabsch.estimate_scale = false;
      // y_t = dG y_{t-1}: tgt_from_src is the world-frame object motion directly.
      const Sim3RansacReport fit = EstimateSim3Ransac(src, tgt, {}, kabsch, rng);
      if (fit.success && fit.tgt_from_src.AllFinite()) {
        report.method = MotionMethod::kKabsch3d3d;
        report.num_lifted = static_cast<int>(src.size());
        report.num_inliers = fit.num_inliers;
        report.inlier_ratio = fit.inlier_ratio;
        report.residual = fit.rmse_m;
        report.edge.rotation = fit.tgt_from_src.rotation;
        report.edge.translation = fit.tgt_from_src.translation;
        report.edge.quality = Quality(fit.inlier_ratio, fit.num_inliers, options);
        report.message.clear();
        if (report.edge.Valid()) return true;
        MarkInvalid(report, "3D-3D alignment below minimum quality");
        return false;
      }
    }
    // Fall through to PnP with the previous depth only.
    report.num_lifted = static_cast<int>(tracked.size());
  }

  std::vector<Vec3> prev_points;
  prev_points.reserve(tracked.size());
  for (const int k : tracked) prev_points.push_back(corners[k].world);
  PnpRansacOptions pnp;
  pnp.max_reprojection_px = options.pnp_threshold_px;
  pnp.max_iterations = options.pnp_iterations;
  pnp.min_inliers = options.min_inliers;
  pnp.min_matches = std::max(pnp.min_inliers, 8);
  // The lifted previous world points y_{t-1} play the object; PnP returns
  // cam_t_from_points with u_t ~ pi(cam_t_from_points y_{t-1}). Since the current pixels see
  // dG y_{t-1} through cam_from_world_t: cam_t_from_points = cam_from_world_t * dG, so
  // dG = world_from_cam_t * cam_t_from_points. Its scale is that of cam_from_world_t.
  const PnpReport fit = SolvePnpRansac(prev_points, cur_uv, input.cur_camera,
                                       input.cur_cam_from_world.scale, pnp, rng);
  if (!fit.success || !fit.cam_from_obj.AllFinite()) {
    report.num_inliers = fit.num_inliers;
    MarkInvalid(report, "PnP on tracked points failed");
    return false;
  }
  const Sim3d motion = input.cur_cam_from_world.Inverse() * fit.cam_from_obj;
  report.method = MotionMethod::kPnp3d2d;
  report.num_inliers = fit.num_inliers;
  report.inlier_ratio = fit.inlier_ratio;
  report.residual = fit.rms_reprojection_px;
  report.edge.rotation = motion.rotation;
  report.edge.translation = motion.translation;
  report.edge.quality = Quality(fit.inlier_ratio, fit.num_inliers, options);
  report.edge.lifted_from_estimate = input.prev_depth.empty();
  report.message.clear();
  if (report.edge.Valid()) return true;
  MarkInvalid(report, "PnP alignment below minimum quality");
  return false;
}

}  // namespace

const char* MotionMethodName(MotionMethod method) {
  switch (method) {
    case MotionMethod::kNone:
      return "none";
    case MotionMethod::kKabsch3d3d:
      return "kabsch_3d3d";
    case MotionMethod::kPnp3d2d:
      return "pnp_3d2d";
  }
  return "unknown";
}

std::string RelativeMotionOptions::Validate() const {
  if (max_corners < 3) return "max_corners must be >= 3";
  if (!(corner_quality_level > 0 && corner_quality_level < 1)) {
    return "corner_quality_level must be in (0, 1)";
  }
  if (!(corner_min_distance_px >= 0)) return "corner_min_distance_px must be >= 0";
  if (corner_block_size < 1) return "corner_block_size must be >= 1";
  if (mask_dilation_px < 0) return "mask_dilation_px must be >= 0";
  if (lk_window_px < 3) return "lk_window_px must be >= 3";
  if (lk_max_level < 0) return "lk_max_level must be >= 0";
  if (lk_max_iterations < 1) return "lk_max_iterations must be >= 1";
  if (!(lk_epsilon > 0)) return "lk_epsilon must be positive";
  if (!(max_forward_backward_px > 0)) return "max_forward_backward_px must be positive";
  if (refine_passes < 0) return "refine_passes must be >= 0";
  if (refine_lk_max_level < 0) return "refine_lk_max_level must be >= 0";
  if (!(refine_below_fraction >= 0 && refine_below_fraction <= 1)) {
    return "refine_below_fraction must be in [0, 1]";
  }
  if (min_interior_tracks < 0) return "min_interior_tracks must be >= 0";
  if (!(depth_discontinuity_m >= 0)) return "depth_discontinuity_m must be >= 0";
  if (!(depth_discontinuity_fraction >= 0)) return "depth_discontinuity_fraction must be >= 0";
  if (!(kabsch_threshold_m > 0)) return "kabsch_threshold_m must be positive";
  if (!(kabsch_threshold_diameter_fraction >= 0)) {
    return "kabsch_threshold_diameter_fraction must be >= 0";
  }
  if (kabsch_iterations < 1) return "kabsch_iterations must be >= 1";
  if (!(pnp_threshold_px > 0)) return "pnp_threshold_px must be positive";
  if (pnp_iterations < 1) return "pnp_iterations must be >= 1";
  if (min_inliers < 6) return "min_inliers must be >= 6 (PnP and Kabsch minimal sets)";
  if (!(full_quality_inliers >= 1)) return "full_quality_inliers must be >= 1";
  return {};
}

RelativeMotionReport EstimateRelativeMotion(const RelativeMotionInput& input,
                                            const RelativeMotionOptions& options) {
  if (const std::string error = options.Validate(); !error.empty()) {
    throw OptionsError("RelativeMotionOptions: " + error);
  }
  const cv::Mat prev_grey = ToGrey(input.prev_image, "prev_image");
  const cv::Mat cur_grey = ToGrey(input.cur_image, "cur_image");
  const cv::Size size = prev_grey.size();
  if (cur_grey.size() != size) {
    throw InputError("RelativeMotionInput", "prev_image and cur_image sizes differ");
  }
  CheckCamera(input.prev_camera, size, "prev_camera");
  CheckCamera(input.cur_camera, size, "cur_camera");
  CheckAux(input.prev_mask, CV_8U, size, "prev_mask");
  CheckAux(input.cur_mask, CV_8U, size, "cur_mask");
  CheckAux(input.prev_depth, CV_32F, size, "prev_depth");
  CheckAux(input.cur_depth, CV_32F, size, "cur_depth");
  CheckAux(input.prev_lift_depth, CV_32F, size, "prev_lift_depth");
  if (!input.prev_cam_from_world.AllFinite() || !input.cur_cam_from_world.AllFinite() ||
      !(input.prev_cam_from_world.scale > 0) || !(input.cur_cam_from_world.scale > 0)) {
    throw InputError("RelativeMotionInput", "cam_from_world must be finite with positive scale");
  }

  RelativeMotionReport report;
  const cv::Mat& prev_lift = input.prev_depth.empty() ? input.prev_lift_depth : input.prev_depth;
  if (prev_lift.empty()) {
    // 2D tracks alone fix neither the metric translation nor (without a model of the surface)
    // the rotation robustly; the edge stays invalid and transport closes (paper App. A, eq. A4).
    MarkInvalid(report, "no depth for the previous frame");
    return report;
  }

  FlowContext ctx;
  const bool mask_images = !(options.unmasked_region_without_depth && input.cur_mask_is_region &&
                             input.cur_depth.empty());
  if (!PrepareFlow(prev_grey, cur_grey, input.prev_mask, input.cur_mask, mask_images, options,
                   ctx)) {
    MarkInvalid(report, "object region empty in one of the frames");
    return report;
  }
  // Corners of the previous masked image inside its region (the detector's cost scales with
  // the area it scans: only the previous region's box).
  std::vector<cv::Point2f> detected;
  cv::goodFeaturesToTrack(ctx.prev_roi(ctx.detect_box), detected, options.max_corners,
                          options.corner_quality_level, options.corner_min_distance_px,
                          ctx.prev_region(ctx.detect_box), options.corner_block_size,
                          /*useHarrisDetector=*/false);
  for (cv::Point2f& p : detected) p += cv::Point2f(ctx.detect_box.tl());
  report.num_corners = static_cast<int>(detected.size());

  // Only corners with previous depth can constrain dG (both branches lift y_{t-1}).
  // y_{t-1} = world_from_cam_{t-1} * Unproject(u, z).
  const Sim3d prev_world_from_cam = input.prev_cam_from_world.Inverse();
  std::vector<Corner> corners;
  std::vector<cv::Point2f> from;  // ROI OpenCV coordinates
  for (const cv::Point2f& p : detected) {
    const Vec2 uv(p.x + ctx.offset.x + 0.5, p.y + ctx.offset.y + 0.5);
    const std::optional<double> z0 = SampleDepth(prev_lift, uv, options.depth_discontinuity_m,
                                                 options.depth_discontinuity_fraction);
    if (!z0.has_value()) continue;
    corners.push_back({uv, prev_world_from_cam * input.prev_camera.Unproject(uv, *z0)});
    from.push_back(p);
  }

  Rng rng(options.seed, input.frame_index, "relative_motion");
  // Pass 1: all corners shifted by the mask-centroid displacement, the full pyramid corrects
  // the rest (rotation, occluded mask parts).
  std::vector<cv::Point2f> guess(from.size());
  std::vector<int> index(from.size());
  for (size_t k = 0; k < from.size(); ++k) {
    guess[k] = from[k] + ctx.mask_shift;
    index[k] = static_cast<int>(k);
  }
  const Tracked first =
      TrackPoints(ctx, from, guess, index, options.lk_max_level, options.lk_window_px, options);
  if (!FitMotion(input, options, corners, first, rng, report)) return report;

  // Refinement, when pass 1 lost corners or has outliers: every corner re-tracked from where
  // the fitted motion predicts it, u_t = pi(cam_from_world_t dG y_{t-1}), on the finest levels
  // only. Large motions leave pass 1 with fewer, partly wrong tracks (locked to a neighbouring
  // texture patch); started within a pixel or two, LK converges to the sub-pixel optimum and
  // recovers the corners pass 1 lost.
  for (int pass = 0; pass < options.refine_passes; ++pass) {
    const double tracked_fraction =
        static_cast<double>(report.num_tracks) / static_cast<double>(corners.size());
    if (tracked_fraction >= options.refine_below_fraction &&
        report.inlier_ratio >= options.refine_below_fraction) {
      break;
    }
    const Sim3d cam_t_from_world_t1 = input.cur_cam_from_world * report.Motion();
    std::vector<cv::Point2f> refine_from, refine_guess;
    std::vector<int> refine_index;
    for (size_t k = 0; k < corners.size(); ++k) {
      const std::optional<Vec2> uv =
          input.cur_camera.Project(cam_t_from_world_t1 * corners[k].world);
      if (!uv.has_value() || !uv->allFinite()) continue;
      refine_from.push_back(from[k]);
      refine_guess.emplace_back(static_cast<float>(uv->x() - 0.5 - ctx.offset.x),
                                static_cast<float>(uv->y() - 0.5 - ctx.offset.y));
      refine_index.push_back(static_cast<int>(k));
    }
    const Tracked again = TrackPoints(ctx, refine_from, refine_guess, refine_index,
                                      options.refine_lk_max_level, RefineWindow(options), options);
    RelativeMotionReport refined = report;
    if (!FitMotion(input, options, corners, again, rng, refined)) break;
    refined.num_refine_passes = pass + 1;
    report = refined;
  }
  return report;
}

namespace {

// Median of the valid depth readings inside the mask; nullopt with fewer than 20.
std::optional<double> MedianDepthInMask(const cv::Mat& depth, const cv::Mat& mask) {
  if (depth.empty() || depth.size() != mask.size()) return std::nullopt;
  std::vector<float> z;
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const float* d = depth.ptr<float>(y);
    for (int x = 0; x < mask.cols; ++x) {
      if (m[x] != 0 && ValidDepth(d[x])) z.push_back(d[x]);
    }
  }
  if (z.size() < 20) return std::nullopt;
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  return z[z.size() / 2];
}

}  // namespace

std::optional<Sim3d> EstimateCentroidMotion(const RelativeMotionInput& input,
                                            const Sim3d& prev_cam_from_obj, int min_mask_pixels) {
  if (input.prev_mask.empty() || input.cur_mask.empty()) return std::nullopt;
  const cv::Moments m0 = cv::moments(input.prev_mask, true);
  const cv::Moments m1 = cv::moments(input.cur_mask, true);
  if (m0.m00 < std::max(1, min_mask_pixels) || m1.m00 < std::max(1, min_mask_pixels))
    return std::nullopt;
  const Vec2 shift(m1.m10 / m1.m00 - m0.m10 / m0.m00, m1.m01 / m1.m00 - m0.m01 / m0.m00);
  const Vec3& centre_in_prev = prev_cam_from_obj.translation;
  const std::optional<Vec2> uv0 = input.prev_camera.Project(centre_in_prev);
  if (!uv0 || !uv0->allFinite()) return std::nullopt;
  double depth_ratio = 1.0;
  const std::optional<double> z0 = MedianDepthInMask(input.prev_depth, input.prev_mask);
  const std::optional<double> z1 = MedianDepthInMask(input.cur_depth, input.cur_mask);
  if (z0 && z1) depth_ratio = std::clamp(*z1 / *z0, 0.7, 1.4);
  // The previous centre's camera depth, carried to the current camera (the camera may move).
  const Sim3d cur_from_prev = input.cur_cam_from_world * input.prev_cam_from_world.Inverse();
  const double z_cur = (cur_from_prev * centre_in_prev).z() * depth_ratio;
  if (!(z_cur > 0)) return std::nullopt;
  const Vec3 centre_in_cur = input.cur_camera.Unproject(*uv0 + shift, z_cur);
  const Vec3 before = input.prev_cam_from_world.Inverse() * centre_in_prev;
  const Vec3 after = input.cur_cam_from_world.Inverse() * centre_in_cur;
  if (!before.allFinite() || !after.allFinite()) return std::nullopt;
  return Sim3d{Mat3::Identity(), after - before, 1.0};
}

double MotionDisplacementRel(const Sim3d& world_motion, const Sim3d& world_from_obj,
                             double diameter_m) {
  if (!(diameter_m > 0)) return 0;
  const Vec3 moved = (world_motion * world_from_obj).translation - world_from_obj.translation;
  return moved.norm() / diameter_m;
}

}  // namespace grcpose
