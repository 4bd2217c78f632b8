#pragma once

// BOP pose error functions (../shared/docs/METRICS.md "Pose errors"), computed as the BOP
// toolkit's pose_error.py does, in BOP units: millimetres and pixels. Operation order follows
// NumPy's so that results agree to float64 rounding.

#include <array>
#include <cmath>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "grcpose/eval/numeric.h"
#include "grcpose/eval/symmetries.h"
#include "grcpose/geometry/camera.h"
#include "grcpose/geometry/sim3.h"
#include "grcpose/mesh/mesh.h"

namespace grcpose {

// A model -> camera pose (cam_from_obj) in BOP units: rotation and translation in mm.
struct PoseMm {
  Mat3 rotation = Mat3::Identity();
  Vec3 translation_mm = Vec3::Zero();
};
// io's metres -> the file's millimetres (BopMillimetres per component); the rotation is kept.
PoseMm ToPoseMm(const Sim3d& cam_from_obj);

// x_cam = R x + t with each row summed left to right.
Vec3 TransformPoint(const PoseMm& pose, const Vec3& x);
// pi(x) of misc.project_pts: P = K [R | t], p = P [x; 1], (p0 / p2, p1 / p2).
Vec2 ProjectPoint(const Mat3& k, const PoseMm& pose, const Vec3& x);

// Ungated errors (pose_error.py). pts: vertices of the evaluation model in mm; syms: the set S.
double Mssd(const PoseMm& est, const PoseMm& gt, const std::vector<Vec3>& pts,
            const std::vector<SymmetryTransform>& syms);
double Mspd(const PoseMm& est, const PoseMm& gt, const Mat3& k, const std::vector<Vec3>& pts,
            const std::vector<SymmetryTransform>& syms);
double Add(const PoseMm& est, const PoseMm& gt, const std::vector<Vec3>& pts);
// Mean over GT-posed vertices of the distance to the nearest estimate-posed vertex (KD-tree).
double AddS(const PoseMm& est, const PoseMm& gt, const std::vector<Vec3>& pts);
// acos(clip((tr(R_e R_g^T) - 1) / 2, -1, 1)) in degrees.
double RotationErrorDeg(const Mat3& r_est, const Mat3& r_gt);
// ||t_g - t_e|| (mm).
double TranslationErrorMm(const Vec3& t_est, const Vec3& t_gt);

// Gates (METRICS.md "Gating before scoring").
// MSSD, ADD, ADD-S are computed only when ||t_e - t_g|| < d; otherwise +inf.
bool BoundingSpheresOverlap(const Vec3& t_est, const Vec3& t_gt, double diameter);
// misc.overlapping_sphere_projections: false when either z is 0, else
// ||p1.xy / p1.z - p2.xy / p2.z|| < radius (1 / p1.z + 1 / p2.z). VSD is 1 for every tau if false.
bool SphereProjectionsOverlap(double radius, const Vec3& p1, const Vec3& p2);

// One estimate of one object, posed once (vertices and their KD-tree), against any number of
// GT instances. Gated as METRICS.md says. Keeps references to `pts` and `syms`: they must
// outlive the object.
// KD-tree over one object's model points (mm, model frame), built once per object and shared by
// all its estimates (thread-safe for queries). It owns a copy of the points.
class ModelPointIndex {
 public:
  explicit ModelPointIndex(std::vector<Vec3> pts);
  ~ModelPointIndex();
  ModelPointIndex(const ModelPointIndex&) = delete;
  ModelPointIndex& operator=(const ModelPointIndex&) = delete;
  // Index of the model point nearest to q (model frame); the search is bounded by the distance
  // to point `hint`, which is returned when nothing is nearer.
  uint32_t Nearest(const Vec3& q, uint32_t hint) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class EstimatePoseErrors {
 public:
  // With `model_index` (over the same `pts`), ADD-S searches that shared tree with the GT-posed
  // vertices mapped into the model frame by the estimate's inverse, then measures the distance
  // between the posed points as before; without it, a tree over the estimate-posed vertices is
  // built on the first AddS. Both give the exact nearest distance (up to ties within rounding).
  EstimatePoseErrors(const PoseMm& est, const std::vector<Vec3>& pts, double diameter_mm,
                     const std::vector<SymmetryTransform>& syms,
                     const ModelPointIndex* model_index = nullptr);
  ~EstimatePoseErrors();
  EstimatePoseErrors(const EstimatePoseErrors&) = delete;
  EstimatePoseErrors& operator=(const EstimatePoseErrors&) = delete;

  double Mssd(const PoseMm& gt) const;                 // +inf when the spheres do not overlap
  double Mspd(const PoseMm& gt, const Mat3& k) const;  // never gated
  double Add(const PoseMm& gt) const;                  // +inf when the spheres do not overlap
  double AddS(const PoseMm& gt) const;                 // +inf when the spheres do not overlap
  // Raw (ungated) ADD and ADD-S, for the AUC (METRICS.md "ADD / ADD-S AUC": no gating there).
  double AddRaw(const PoseMm& gt) const;
  double AddSRaw(const PoseMm& gt) const;

 private:
  struct Index;
  PoseMm est_;
  const std::vector<Vec3>& pts_;
  double diameter_mm_;
  const std::vector<SymmetryTransform>& syms_;
  std::vector<Vec3> pts_est_;
  mutable std::unique_ptr<Index> index_;  // KD-tree over pts_est_, built on first AddS
  const ModelPointIndex* model_index_ = nullptr;
};

// ---- VSD ----

// misc.depth_im_to_dist_im_fast with integer pixel coordinates: pre_x = (x - cx) / fx,
// pre_y = (y - cy) / fy, dist = sqrt((pre_x z)^2 + (pre_y z)^2 + z^2) in float64.
class DistanceConverter {
 public:
  DistanceConverter(const Mat3& k, int width, int height);
  double operator()(int x, int y, float z) const {
    const double zd = z;
    const double a = pre_x_[x] * zd, b = pre_y_[y] * zd;
    return std::sqrt(a * a + b * b + zd * zd);
  }
  int width() const { return static_cast<int>(pre_x_.size()); }
  int height() const { return static_cast<int>(pre_y_.size()); }

 private:
  std::vector<double> pre_x_, pre_y_;
};

// Distance image (CV_64F) of a CV_32F depth image; 0 stays 0.
cv::Mat DepthToDistance(const cv::Mat& depth, const DistanceConverter& converter);

// The distance image of one rendered pose, kept over the bounding box of its surface pixels.
struct RenderedDistance {
  cv::Rect box;  // empty when no pixel is covered
  cv::Mat dist;  // CV_64F of box size; 0 = background
};
// Crops the distance of `depth` (CV_32F, 0 = none), whose pixel (0, 0) is image pixel `origin`,
// to its non-zero bounding box (in image pixels).
RenderedDistance DistanceFromDepth(const cv::Mat& depth, const DistanceConverter& converter,
                                   cv::Point origin = {0, 0});

// A models_eval mesh (vertices in mm) prepared for VSD renders, once per object: its vertex
// bounds, so that a render covers only the image region the model can project to, and whether
// back faces may be skipped (IsClosedOutwardSurface; the same mask, rim depths within 1e-3).
struct VsdModel {
  explicit VsdModel(Mesh mesh_mm);
  Mesh mesh_mm;
  Eigen::AlignedBox3d bounds_mm;
  bool closed_surface = false;
};
// Renders the model at `pose` with the grcpose rasterizer (pixel centres at x + 0.5) into a
// depth image in mm over the region its bounding box projects to, then converts it.
RenderedDistance RenderDistance(const VsdModel& model, const PoseMm& pose,
                                const PinholeCamera& camera, const DistanceConverter& converter);

// The test depth image in BOP's float32 millimetres: float32(png) * float32(depth_scale), as
// NumPy computes `load_depth(path) *= depth_scale`, from the PNG's stored values (CV_16UC1, io's
// ReadDepthPngValues).
cv::Mat BopDepthMm(const cv::Mat& png_values, double depth_scale_mm);

inline constexpr double kVsdDeltaMm = 15.0;
using VsdErrors = std::array<double, kNumBopThresholds>;

// VSD per tau (pose_error.vsd, "step" cost, bop19 visibility, distances normalised by d):
//   visib_gt  = (dist_gt > 0) & ((f32(dist_gt) - f32(dist_test) <= delta) | (dist_test == 0))
//   visib_est = [same with dist_est] | (visib_gt & (dist_est > 0))
//   e(tau) = (count(|dist_gt - dist_est| / d >= tau on inter) + |union| - |inter|) / |union|,
//   1 for every tau when the union is empty. dist_test is the full image (CV_64F).
VsdErrors VsdFromDistances(const cv::Mat& dist_test, const RenderedDistance& gt,
                           const RenderedDistance& est, double diameter_mm, double delta_mm,
                           const std::array<double, kNumBopThresholds>& taus);
// The same with dist_test computed on the fly, only at the pixels the renders cover, from the
// test depth (CV_32F mm, BopDepthMm) with `converter`: identical values without a full-image
// distance pass.
VsdErrors VsdFromTestDepth(const cv::Mat& depth_test_mm, const DistanceConverter& converter,
                           const RenderedDistance& gt, const RenderedDistance& est,
                           double diameter_mm, double delta_mm,
                           const std::array<double, kNumBopThresholds>& taus);

}  // namespace grcpose
