#include "grcpose/solvers/pnp.h"

#include <cfloat>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <stdexcept>

#include "grcpose/core/error.h"
#include "grcpose/solvers/ransac.h"

namespace grcpose {
namespace {

// Matches per minimal sample: AP3P needs 3 (and returns up to 4 poses, all scored by
// consensus); the SQPnP kernel uses 5 like OpenCV's solvePnPRansac kernel for non-P3P flags.
int SampleSizeOf(PnpMinimalSolver solver) { return solver == PnpMinimalSolver::kAp3p ? 3 : 5; }

// cam_from_scaled (rigid) from an OpenCV (rvec, tvec); nullopt when non-finite.
std::optional<Sim3d> FromRvecTvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  if (rvec.total() != 3 || tvec.total() != 3) return std::nullopt;
  cv::Mat r, t;
  rvec.convertTo(r, CV_64F);
  tvec.convertTo(t, CV_64F);
  Sim3d pose;
  // The Rodrigues vector is axis * angle, i.e. So3Exp's argument.
  pose.rotation = So3Exp(Vec3(r.at<double>(0), r.at<double>(1), r.at<double>(2)));
  pose.translation = Vec3(t.at<double>(0), t.at<double>(1), t.at<double>(2));
  if (!pose.AllFinite()) return std::nullopt;
  return pose;
}

void ToRvecTvec(const Sim3d& pose, cv::Mat& rvec, cv::Mat& tvec) {
  const Vec3 omega = So3Log(pose.rotation);
  rvec = (cv::Mat_<double>(3, 1) << omega.x(), omega.y(), omega.z());
  tvec =
      (cv::Mat_<double>(3, 1) << pose.translation.x(), pose.translation.y(), pose.translation.z());
}

// Ransac() adapter. Data are the finite matches with object points already multiplied by the
// fixed scale, so a model is the rigid cam_from_scaled_obj.
class PnpEstimator {
 public:
  using Model = Sim3d;

  PnpEstimator(const std::vector<cv::Point3d>& points, const std::vector<cv::Point2d>& pixels,
               const PinholeCamera& camera, PnpMinimalSolver minimal_solver, int refine_lm_steps)
      : points_(points),
        pixels_(pixels),
        camera_(camera),
        minimal_solver_(minimal_solver),
        refine_lm_steps_(refine_lm_steps) {
    const Mat3 k = camera.K();
    k_ = (cv::Mat_<double>(3, 3) << k(0, 0), k(0, 1), k(0, 2), k(1, 0), k(1, 1), k(1, 2), k(2, 0),
          k(2, 1), k(2, 2));
  }

  int SampleSize() const { return SampleSizeOf(minimal_solver_); }
  int NumData() const { return static_cast<int>(points_.size()); }

  std::vector<Sim3d> MinimalSolve(std::span<const int> sample) const {
    sample_points_.clear();
    sample_pixels_.clear();
    for (const int i : sample) {
      sample_points_.push_back(points_[i]);
      sample_pixels_.push_back(pixels_[i]);
    }
    if (minimal_solver_ == PnpMinimalSolver::kAp3p) return Ap3p(sample_points_, sample_pixels_);
    const std::optional<Sim3d> pose = Sqpnp(sample_points_, sample_pixels_);
    if (!pose.has_value()) return {};
    return {*pose};
  }

  // Reprojection error in pixels; +inf at or behind the camera plane.
  double Residual(const Sim3d& cam_from_scaled, int i) const {
    const cv::Point3d& x = points_[i];
    const Vec3 p = cam_from_scaled * Vec3(x.x, x.y, x.z);
    const std::optional<Vec2> uv = camera_.Project(p);
    if (!uv.has_value()) return std::numeric_limits<double>::infinity();
    // sqrt(dx^2 + dy^2), not std::hypot: reprojection errors are far from overflow, and hypot's
    // care costs a tenth of the RANSAC.
    const double dx = uv->x() - pixels_[i].x, dy = uv->y() - pixels_[i].y;
    return std::sqrt(dx * dx + dy * dy);
  }

  // SQPnP on all inliers (globally optimal for its object-space cost), then Levenberg-Marquardt
  // on the reprojection error (paper: 30 steps). Falls back to LM from `model` if SQPnP fails.
  std::optional<Sim3d> Refine(const Sim3d& model, std::span<const int> inliers) const {
    if (inliers.size() < 3) return std::nullopt;
    sample_points_.clear();
    sample_pixels_.clear();
    for (const int i : inliers) {
      sample_points_.push_back(points_[i]);
      sample_pixels_.push_back(pixels_[i]);
    }
    Sim3d start = Sqpnp(sample_points_, sample_pixels_).value_or(model);
    if (refine_lm_steps_ == 0) return start;
    try {
      cv::Mat rvec, tvec;
      ToRvecTvec(start, rvec, tvec);
      cv::solvePnPRefineLM(sample_points_, sample_pixels_, k_, cv::noArray(), rvec, tvec,
                           cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS,
                                            refine_lm_steps_, FLT_EPSILON));
      return FromRvecTvec(rvec, tvec);
    } catch (const cv::Exception&) {
      return start;
    }
  }

 private:
  std::vector<Sim3d> Ap3p(const std::vector<cv::Point3d>& points,
                          const std::vector<cv::Point2d>& pixels) const {
    std::vector<Sim3d> poses;
    try {
      std::vector<cv::Mat> rvecs, tvecs;
      const int count =
          cv::solveP3P(points, pixels, k_, cv::noArray(), rvecs, tvecs, cv::SOLVEPNP_AP3P);
      for (int k = 0; k < count; ++k) {
        if (const auto pose = FromRvecTvec(rvecs[k], tvecs[k]); pose.has_value()) {
          poses.push_back(*pose);
        }
      }
    } catch (const cv::Exception&) {
      poses.clear();  // degenerate sample
    }
    return poses;
  }

  std::optional<Sim3d> Sqpnp(const std::vector<cv::Point3d>& points,
                             const std::vector<cv::Point2d>& pixels) const {
    try {
      cv::Mat rvec, tvec;
      if (!cv::solvePnP(points, pixels, k_, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_SQPNP)) {
        return std::nullopt;
      }
      return FromRvecTvec(rvec, tvec);
    } catch (const cv::Exception&) {
      return std::nullopt;  // degenerate sample (OpenCV asserts instead of returning false)
    }
  }

  const std::vector<cv::Point3d>& points_;
  const std::vector<cv::Point2d>& pixels_;
  const PinholeCamera& camera_;
  PnpMinimalSolver minimal_solver_;
  int refine_lm_steps_;
  cv::Mat k_;
  mutable std::vector<cv::Point3d> sample_points_;
  mutable std::vector<cv::Point2d> sample_pixels_;
};

}  // namespace

std::string PnpRansacOptions::Validate() const {
  if (!std::isfinite(max_reprojection_px) || max_reprojection_px <= 0) {
    return "max_reprojection_px must be finite and > 0";
  }
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (refine_lm_steps < 0) return "refine_lm_steps must be >= 0";
  if (min_matches < 0) return "min_matches must be >= 0";
  if (min_inliers < 0) return "min_inliers must be >= 0";
  if (!(confidence > 0 && confidence <= 1)) return "confidence must be in (0, 1]";
  return {};
}

PnpReport SolvePnpRansac(std::span<const Vec3> points_in_obj, std::span<const Vec2> pixels,
                         const PinholeCamera& camera, double scale, const PnpRansacOptions& options,
                         Rng& rng) {
  if (const std::string error = options.Validate(); !error.empty()) {
    throw OptionsError("PnpRansacOptions: " + error);
  }
  if (points_in_obj.size() != pixels.size()) {
    throw std::invalid_argument("SolvePnpRansac: points and pixels sizes differ");
  }
  PnpReport report;
  report.inlier_mask.assign(points_in_obj.size(), 0);
  if (!camera.Validate().empty() || !std::isfinite(scale) || !(scale > 0)) return report;

  std::vector<int> original_index;
  std::vector<cv::Point3d> points;
  std::vector<cv::Point2d> image_points;
  for (size_t i = 0; i < points_in_obj.size(); ++i) {
    const Vec3 x = scale * points_in_obj[i];
    if (!x.allFinite() || !pixels[i].allFinite()) continue;
    original_index.push_back(static_cast<int>(i));
    points.emplace_back(x.x(), x.y(), x.z());
    image_points.emplace_back(pixels[i].x(), pixels[i].y());
  }
  if (static_cast<int>(points.size()) < options.min_matches) return report;

  RansacOptions ransac_options;
  ransac_options.max_iterations = options.max_iterations;
  ransac_options.inlier_threshold = options.max_reprojection_px;
  ransac_options.min_inliers = options.min_inliers;
  ransac_options.confidence = options.confidence;
  const PnpEstimator estimator(points, image_points, camera, options.minimal_solver,
                               options.refine_lm_steps);
  const RansacReport<Sim3d> ransac = Ransac(estimator, ransac_options, rng);
  report.iterations = ransac.iterations;
  if (!ransac.success) return report;

  double squared_sum = 0.0;
  for (size_t k = 0; k < points.size(); ++k) {
    if (!ransac.inlier_mask[k]) continue;
    report.inlier_mask[original_index[k]] = 1;
    const double r = estimator.Residual(ransac.model, static_cast<int>(k));
    squared_sum += r * r;
  }
  report.success = true;
  report.cam_from_obj = ransac.model;
  report.cam_from_obj.scale = scale;  // x_cam = R (scale x) + t = scale R x + t
  report.num_inliers = ransac.num_inliers;
  report.inlier_ratio =
      static_cast<double>(ransac.num_inliers) / static_cast<double>(points.size());
  report.rms_reprojection_px = std::sqrt(squared_sum / ransac.num_inliers);
  return report;
}

}  // namespace grcpose
