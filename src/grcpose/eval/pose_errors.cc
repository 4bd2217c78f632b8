#include "grcpose/eval/pose_errors.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nanoflann.hpp>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <utility>

#include "grcpose/eval/numeric.h"
#include "grcpose/render/rasterizer.h"

namespace grcpose {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// np.linalg.norm of a 3-vector: sqrt of the sum of squares, left to right.
double Norm3(double x, double y, double z) { return std::sqrt(x * x + y * y + z * z); }

// The symmetric GT pose (R_g R_s, R_g t_s + t_g).
PoseMm SymmetricGt(const PoseMm& gt, const SymmetryTransform& sym) {
  PoseMm p;
  p.rotation = NumpyMatMat(gt.rotation, sym.rotation);
  const Vec3 rt = NumpyMatVec(gt.rotation, sym.translation_mm);
  for (int k = 0; k < 3; ++k) p.translation_mm[k] = rt[k] + gt.translation_mm[k];
  return p;
}

// 3x4 projection matrix P = K [R | t] (K.dot(hstack((R, t)))).
Eigen::Matrix<double, 3, 4> ProjectionMatrix(const Mat3& k, const PoseMm& pose) {
  Eigen::Matrix<double, 3, 4> rt;
  rt.leftCols<3>() = pose.rotation;
  rt.col(3) = pose.translation_mm;
  Eigen::Matrix<double, 3, 4> p;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j)
      p(i, j) = k(i, 0) * rt(0, j) + k(i, 1) * rt(1, j) + k(i, 2) * rt(2, j);
  }
  return p;
}

Vec2 Project(const Eigen::Matrix<double, 3, 4>& p, const Vec3& x) {
  double h[3];
  for (int i = 0; i < 3; ++i) h[i] = p(i, 0) * x[0] + p(i, 1) * x[1] + p(i, 2) * x[2] + p(i, 3);
  return Vec2(h[0] / h[2], h[1] / h[2]);
}

std::vector<Vec3> TransformAll(const PoseMm& pose, const std::vector<Vec3>& pts) {
  std::vector<Vec3> out(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) out[i] = TransformPoint(pose, pts[i]);
  return out;
}

// max over x of ||a(x) - b(x)|| where b is pts posed by `pose`. The loop stops once the running
// maximum reaches a finite `bound` (the best symmetry so far): such a symmetry cannot be the
// minimum, and every value that is returned below the bound is the full maximum, so the minimum
// over S is unchanged bit for bit. NaN propagates as NumPy's max does.
double MaxDistance(const std::vector<Vec3>& posed_a, const PoseMm& pose,
                   const std::vector<Vec3>& pts, double bound) {
  const bool bounded = bound < kInf;
  double worst = 0.0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const Vec3 b = TransformPoint(pose, pts[i]);
    const double d = Norm3(posed_a[i][0] - b[0], posed_a[i][1] - b[1], posed_a[i][2] - b[2]);
    if (d > worst || std::isnan(d)) worst = d;
    if (std::isnan(worst) || (bounded && worst >= bound)) break;
  }
  return worst;
}

double MaxProjectionDistance(const std::vector<Vec2>& proj_a, const Eigen::Matrix<double, 3, 4>& p,
                             const std::vector<Vec3>& pts, double bound) {
  const bool bounded = bound < kInf;
  double worst = 0.0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const Vec2 b = Project(p, pts[i]);
    const double dx = proj_a[i][0] - b[0], dy = proj_a[i][1] - b[1];
    const double d = std::sqrt(dx * dx + dy * dy);
    if (d > worst || std::isnan(d)) worst = d;
    if (std::isnan(worst) || (bounded && worst >= bound)) break;
  }
  return worst;
}

// Python min() over the per-symmetry errors: the first minimum; NaN only wins when first. Each
// error after the first is computed with the best so far as its bound (see MaxDistance).
template <class ErrorOfSymmetry>
double MinOverSymmetries(size_t count, const ErrorOfSymmetry& error_of) {
  if (count == 0) return kInf;
  double best = error_of(size_t{0}, kInf);
  if (std::isnan(best)) return best;
  for (size_t i = 1; i < count; ++i) {
    const double e = error_of(i, best);
    if (e < best) best = e;
  }
  return best;
}

double MssdPosed(const std::vector<Vec3>& pts_est, const PoseMm& gt, const std::vector<Vec3>& pts,
                 const std::vector<SymmetryTransform>& syms) {
  return MinOverSymmetries(syms.size(), [&](size_t i, double bound) {
    return MaxDistance(pts_est, SymmetricGt(gt, syms[i]), pts, bound);
  });
}

double MspdPosed(const std::vector<Vec2>& proj_est, const PoseMm& gt, const Mat3& k,
                 const std::vector<Vec3>& pts, const std::vector<SymmetryTransform>& syms) {
  return MinOverSymmetries(syms.size(), [&](size_t i, double bound) {
    return MaxProjectionDistance(proj_est, ProjectionMatrix(k, SymmetricGt(gt, syms[i])), pts,
                                 bound);
  });
}

std::vector<Vec2> ProjectAll(const Mat3& k, const PoseMm& pose, const std::vector<Vec3>& pts) {
  const auto p = ProjectionMatrix(k, pose);
  std::vector<Vec2> out(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) out[i] = Project(p, pts[i]);
  return out;
}

double AddPosed(const std::vector<Vec3>& pts_est, const PoseMm& gt, const std::vector<Vec3>& pts) {
  std::vector<double> d(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) {
    const Vec3 g = TransformPoint(gt, pts[i]);
    d[i] = Norm3(pts_est[i][0] - g[0], pts_est[i][1] - g[1], pts_est[i][2] - g[2]);
  }
  return NumpyMean(d);
}

struct PointCloud {
  const std::vector<Vec3>* pts;
  size_t kdtree_get_point_count() const { return pts->size(); }
  double kdtree_get_pt(size_t i, size_t dim) const { return (*pts)[i][static_cast<int>(dim)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>,
                                                   PointCloud, 3, uint32_t>;

// nanoflann result set for one nearest neighbour that starts from a bound on the squared
// distance, so that the search prunes everything farther than a point known in advance.
class BoundedNearest {
 public:
  explicit BoundedNearest(double bound_sq) : worst_(bound_sq) {}
  bool addPoint(double dist_sq, uint32_t index) {
    if (dist_sq < worst_) {  // strict: the first point found at a distance wins ties
      worst_ = dist_sq;
      index_ = index;
      found_ = true;
    }
    return true;
  }
  double worstDist() const { return worst_; }
  bool full() const { return found_; }
  bool found() const { return found_; }
  uint32_t index() const { return index_; }

 private:
  double worst_;
  uint32_t index_ = 0;
  bool found_ = false;
};

// Exact nearest-neighbour index over posed vertices (scipy cKDTree in pose_error.adi).
class NearestIndex {
 public:
  explicit NearestIndex(const std::vector<Vec3>* pts)
      : cloud_{pts}, tree_(3, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(24)) {}
  // cKDTree.query(k=1): the Euclidean distance to the nearest point. `hint` is an indexed point
  // near q (the same vertex under the other pose): the search starts bounded by its distance,
  // which finds the same nearest distance (ties have equal distances) with far less work.
  double NearestDistance(const Vec3& q, uint32_t hint) const {
    const Vec3& h = (*cloud_.pts)[hint];
    const double dx = q[0] - h[0], dy = q[1] - h[1], dz = q[2] - h[2];
    // The squared distance as nanoflann's L2_Simple_Adaptor sums it; one ulp up so that the
    // hint itself qualifies.
    const double hint_sq = ((0.0 + dx * dx) + dy * dy) + dz * dz;
    BoundedNearest result(std::nextafter(hint_sq, kInf));
    const double query[3] = {q[0], q[1], q[2]};
    tree_.findNeighbors(result, query, nanoflann::SearchParams());
    const Vec3& p = (*cloud_.pts)[result.found() ? result.index() : hint];
    return Norm3(q[0] - p[0], q[1] - p[1], q[2] - p[2]);
  }
  // Mean over GT-posed vertices of the nearest distance into the indexed (estimate) vertices;
  // vertex i of `pts` hints at indexed vertex i.
  double MeanNearestDistance(const PoseMm& gt, const std::vector<Vec3>& pts) const {
    std::vector<double> d(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) {
      d[i] = NearestDistance(TransformPoint(gt, pts[i]), static_cast<uint32_t>(i));
    }
    return NumpyMean(d);
  }

 private:
  PointCloud cloud_;
  KdTree tree_;
};

}  // namespace

struct EstimatePoseErrors::Index : NearestIndex {
  using NearestIndex::NearestIndex;
};

struct ModelPointIndex::Impl {
  explicit Impl(std::vector<Vec3> p)
      : pts(std::move(p)),
        cloud{&pts},
        tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(24)) {}
  std::vector<Vec3> pts;
  PointCloud cloud;
  KdTree tree;
};

ModelPointIndex::ModelPointIndex(std::vector<Vec3> pts)
    : impl_(std::make_unique<Impl>(std::move(pts))) {}
ModelPointIndex::~ModelPointIndex() = default;

uint32_t ModelPointIndex::Nearest(const Vec3& q, uint32_t hint) const {
  const Vec3& h = impl_->pts[hint];
  const double dx = q[0] - h[0], dy = q[1] - h[1], dz = q[2] - h[2];
  BoundedNearest result(std::nextafter(((0.0 + dx * dx) + dy * dy) + dz * dz, kInf));
  const double query[3] = {q[0], q[1], q[2]};
  impl_->tree.findNeighbors(result, query, nanoflann::SearchParams());
  return result.found() ? result.index() : hint;
}

PoseMm ToPoseMm(const Sim3d& cam_from_obj) {
  PoseMm p;
  p.rotation = cam_from_obj.rotation;
  for (int k = 0; k < 3; ++k) p.translation_mm[k] = BopMillimetres(cam_from_obj.translation[k]);
  return p;
}

Vec3 TransformPoint(const PoseMm& pose, const Vec3& x) {
  const Vec3 r = NumpyMatVec(pose.rotation, x);
  return Vec3(r[0] + pose.translation_mm[0], r[1] + pose.translation_mm[1],
              r[2] + pose.translation_mm[2]);
}

Vec2 ProjectPoint(const Mat3& k, const PoseMm& pose, const Vec3& x) {
  return Project(ProjectionMatrix(k, pose), x);
}

double Mssd(const PoseMm& est, const PoseMm& gt, const std::vector<Vec3>& pts,
            const std::vector<SymmetryTransform>& syms) {
  return MssdPosed(TransformAll(est, pts), gt, pts, syms);
}

double Mspd(const PoseMm& est, const PoseMm& gt, const Mat3& k, const std::vector<Vec3>& pts,
            const std::vector<SymmetryTransform>& syms) {
  return MspdPosed(ProjectAll(k, est, pts), gt, k, pts, syms);
}

double Add(const PoseMm& est, const PoseMm& gt, const std::vector<Vec3>& pts) {
  return AddPosed(TransformAll(est, pts), gt, pts);
}

double AddS(const PoseMm& est, const PoseMm& gt, const std::vector<Vec3>& pts) {
  const std::vector<Vec3> pts_est = TransformAll(est, pts);
  return NearestIndex(&pts_est).MeanNearestDistance(gt, pts);
}

double RotationErrorDeg(const Mat3& r_est, const Mat3& r_gt) {
  // tr(R_e R_g^T) = sum_i (R_e R_g^T)_ii, each a row dot product.
  double trace = 0.0;
  for (int i = 0; i < 3; ++i) {
    trace += r_est(i, 0) * r_gt(i, 0) + r_est(i, 1) * r_gt(i, 1) + r_est(i, 2) * r_gt(i, 2);
  }
  const double error_cos = std::min(1.0, std::max(-1.0, 0.5 * (trace - 1.0)));
  return 180.0 * std::acos(error_cos) / std::numbers::pi;
}

double TranslationErrorMm(const Vec3& t_est, const Vec3& t_gt) {
  return Norm3(t_gt[0] - t_est[0], t_gt[1] - t_est[1], t_gt[2] - t_est[2]);
}

bool BoundingSpheresOverlap(const Vec3& t_est, const Vec3& t_gt, double diameter) {
  return Norm3(t_est[0] - t_gt[0], t_est[1] - t_gt[1], t_est[2] - t_gt[2]) < diameter;
}

bool SphereProjectionsOverlap(double radius, const Vec3& p1, const Vec3& p2) {
  if (p1[2] == 0 || p2[2] == 0) return false;
  const double dx = p1[0] / p1[2] - p2[0] / p2[2];
  const double dy = p1[1] / p1[2] - p2[1] / p2[2];
  const double proj_dist = std::sqrt(dx * dx + dy * dy);
  const double proj_dist_thresh = radius * (1.0 / p1[2] + 1.0 / p2[2]);
  return proj_dist < proj_dist_thresh;
}

EstimatePoseErrors::EstimatePoseErrors(const PoseMm& est, const std::vector<Vec3>& pts,
                                       double diameter_mm,
                                       const std::vector<SymmetryTransform>& syms,
                                       const ModelPointIndex* model_index)
    : est_(est),
      pts_(pts),
      diameter_mm_(diameter_mm),
      syms_(syms),
      pts_est_(TransformAll(est, pts)),
      model_index_(model_index) {}

EstimatePoseErrors::~EstimatePoseErrors() = default;

double EstimatePoseErrors::Mssd(const PoseMm& gt) const {
  if (!BoundingSpheresOverlap(est_.translation_mm, gt.translation_mm, diameter_mm_)) return kInf;
  return MssdPosed(pts_est_, gt, pts_, syms_);
}

double EstimatePoseErrors::Mspd(const PoseMm& gt, const Mat3& k) const {
  return MspdPosed(ProjectAll(k, est_, pts_), gt, k, pts_, syms_);
}

double EstimatePoseErrors::Add(const PoseMm& gt) const {
  if (!BoundingSpheresOverlap(est_.translation_mm, gt.translation_mm, diameter_mm_)) return kInf;
  return AddRaw(gt);
}

double EstimatePoseErrors::AddS(const PoseMm& gt) const {
  if (!BoundingSpheresOverlap(est_.translation_mm, gt.translation_mm, diameter_mm_)) return kInf;
  return AddSRaw(gt);
}

double EstimatePoseErrors::AddRaw(const PoseMm& gt) const { return AddPosed(pts_est_, gt, pts_); }

double EstimatePoseErrors::AddSRaw(const PoseMm& gt) const {
  if (model_index_ != nullptr) {
    // Search in the model frame (x = R_e^T (y - t_e)); measure between the posed points.
    const Mat3 r_inv = est_.rotation.transpose();
    std::vector<double> d(pts_.size());
    for (size_t j = 0; j < pts_.size(); ++j) {
      const Vec3 g = TransformPoint(gt, pts_[j]);
      const Vec3 q = r_inv * (g - est_.translation_mm);
      const Vec3& p = pts_est_[model_index_->Nearest(q, static_cast<uint32_t>(j))];
      d[j] = Norm3(g[0] - p[0], g[1] - p[1], g[2] - p[2]);
    }
    return NumpyMean(d);
  }
  if (!index_) index_ = std::make_unique<Index>(&pts_est_);
  return index_->MeanNearestDistance(gt, pts_);
}

// ---- VSD ----

DistanceConverter::DistanceConverter(const Mat3& k, int width, int height)
    : pre_x_(width), pre_y_(height) {
  for (int x = 0; x < width; ++x) pre_x_[x] = (x - k(0, 2)) / k(0, 0);
  for (int y = 0; y < height; ++y) pre_y_[y] = (y - k(1, 2)) / k(1, 1);
}

cv::Mat DepthToDistance(const cv::Mat& depth, const DistanceConverter& converter) {
  CV_Assert(depth.type() == CV_32F && depth.cols == converter.width() &&
            depth.rows == converter.height());
  cv::Mat dist(depth.size(), CV_64F);
  for (int y = 0; y < depth.rows; ++y) {
    const float* z = depth.ptr<float>(y);
    double* d = dist.ptr<double>(y);
    for (int x = 0; x < depth.cols; ++x) d[x] = converter(x, y, z[x]);
  }
  return dist;
}

RenderedDistance DistanceFromDepth(const cv::Mat& depth, const DistanceConverter& converter,
                                   cv::Point origin) {
  CV_Assert(depth.type() == CV_32F && origin.x >= 0 && origin.y >= 0 &&
            origin.x + depth.cols <= converter.width() &&
            origin.y + depth.rows <= converter.height());
  RenderedDistance out;
  // Bounding box of the non-zero depths (rendered depths are >= 0).
  const cv::Mat covered = depth != 0.0f;
  const cv::Rect local = cv::boundingRect(covered);
  if (local.empty()) return RenderedDistance{};
  out.box = local + origin;
  out.dist.create(local.size(), CV_64F);
  for (int y = 0; y < local.height; ++y) {
    const float* z = depth.ptr<float>(local.y + y);
    double* d = out.dist.ptr<double>(y);
    for (int x = 0; x < local.width; ++x) {
      d[x] = converter(out.box.x + x, out.box.y + y, z[local.x + x]);
    }
  }
  return out;
}

VsdModel::VsdModel(Mesh mesh)
    : mesh_mm(std::move(mesh)),
      bounds_mm(MeshBoundingBox(mesh_mm)),
      closed_surface(IsClosedOutwardSurface(mesh_mm)) {}

namespace {

// Pixels [x0, x1) x [y0, y1) that a box in the object frame can cover at cam_from_obj; the whole
// image when a corner is not in front of the camera.
cv::Rect ProjectedBoxPixels(const Eigen::AlignedBox3d& box, const Sim3d& cam_from_obj,
                            const PinholeCamera& camera) {
  const cv::Rect image(0, 0, camera.width, camera.height);
  double u_lo = kInf, u_hi = -kInf, v_lo = kInf, v_hi = -kInf;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3 p = cam_from_obj * box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(corner));
    const std::optional<Vec2> uv = camera.Project(p);
    if (!uv || !uv->allFinite()) return image;
    u_lo = std::min(u_lo, uv->x());
    u_hi = std::max(u_hi, uv->x());
    v_lo = std::min(v_lo, uv->y());
    v_hi = std::max(v_hi, uv->y());
  }
  // Pixel x is covered only if its centre x + 0.5 lies inside the projection; a pixel of margin
  // on each side absorbs rounding.
  const double lo_x = std::max(std::floor(u_lo) - 1.0, 0.0);
  const double lo_y = std::max(std::floor(v_lo) - 1.0, 0.0);
  const double hi_x = std::min(std::ceil(u_hi) + 1.0, static_cast<double>(camera.width));
  const double hi_y = std::min(std::ceil(v_hi) + 1.0, static_cast<double>(camera.height));
  if (!(lo_x < hi_x && lo_y < hi_y)) return {};
  return cv::Rect(static_cast<int>(lo_x), static_cast<int>(lo_y), static_cast<int>(hi_x - lo_x),
                  static_cast<int>(hi_y - lo_y));
}

}  // namespace

RenderedDistance RenderDistance(const VsdModel& model, const PoseMm& pose,
                                const PinholeCamera& camera, const DistanceConverter& converter) {
  Sim3d cam_from_obj;
  cam_from_obj.rotation = pose.rotation;
  cam_from_obj.translation = pose.translation_mm;
  RenderOptions options;
  options.z_near_m = 1e-3;  // the mesh is in mm here: a 1 um near plane
  options.closed_surfaces = model.closed_surface;
  const cv::Rect roi = ProjectedBoxPixels(model.bounds_mm, cam_from_obj, camera);
  if (roi.empty()) return RenderedDistance{};
  // A crop at scale 1: the same pixel centres as the full image, shifted by the integer origin.
  const PinholeCamera roi_camera =
      camera.CroppedAndScaled(roi.x, roi.y, roi.width, roi.height, roi.width, roi.height);
  const RenderBuffers buffers =
      RenderMesh(model.mesh_mm, cam_from_obj, roi_camera, kRenderDepth, options);
  return DistanceFromDepth(buffers.depth, converter, roi.tl());
}

cv::Mat BopDepthMm(const cv::Mat& png_values, double depth_scale_mm) {
  CV_Assert(png_values.type() == CV_16UC1);
  const float scale = static_cast<float>(depth_scale_mm);
  cv::Mat out(png_values.size(), CV_32F);
  for (int y = 0; y < png_values.rows; ++y) {
    const uint16_t* in = png_values.ptr<uint16_t>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < png_values.cols; ++x) {
      o[x] = static_cast<float>(in[x]) * scale;  // float32 product as NumPy
    }
  }
  return out;
}

namespace {

// VSD with the test distance of pixel (x, y) from `test_distance(x, y)`.
template <class TestDistance>
VsdErrors Vsd(const cv::Size& image_size, const TestDistance& test_distance,
              const RenderedDistance& gt, const RenderedDistance& est, double diameter_mm,
              double delta_mm, const std::array<double, kNumBopThresholds>& taus) {
  VsdErrors errors;
  errors.fill(1.0);
  // Only pixels covered by either rendering can be visible; elsewhere both masks are false.
  cv::Rect box = gt.box | est.box;
  if (gt.box.empty()) box = est.box;
  if (est.box.empty()) box = gt.box;
  box &= cv::Rect(0, 0, image_size.width, image_size.height);
  if (box.empty()) return errors;
  const float delta = static_cast<float>(delta_mm);
  int64_t union_count = 0, inter_count = 0;
  std::array<int64_t, kNumBopThresholds> cost_counts{};
  const auto at = [](const RenderedDistance& r, int x, int y) {
    if (!r.box.contains(cv::Point(x, y))) return 0.0;
    return r.dist.at<double>(y - r.box.y, x - r.box.x);
  };
  for (int y = box.y; y < box.y + box.height; ++y) {
    for (int x = box.x; x < box.x + box.width; ++x) {
      const double dg = at(gt, x, y), de = at(est, x, y);
      if (dg == 0.0 && de == 0.0) continue;
      const double dt = test_distance(x, y);
      const float ft = static_cast<float>(dt);
      // d_diff = d_model.astype(float32) - d_test.astype(float32), compared in float32.
      const bool visib_gt = dg > 0 && ((static_cast<float>(dg) - ft <= delta) || dt == 0);
      const bool visib_est =
          (de > 0 && ((static_cast<float>(de) - ft <= delta) || dt == 0)) || (visib_gt && de > 0);
      if (visib_gt || visib_est) ++union_count;
      if (visib_gt && visib_est) {
        ++inter_count;
        const double dist = std::abs(dg - de) / diameter_mm;
        for (int k = 0; k < kNumBopThresholds; ++k) {
          if (dist >= taus[k]) ++cost_counts[k];
        }
      }
    }
  }
  if (union_count == 0) return errors;
  const int64_t comp = union_count - inter_count;
  for (int k = 0; k < kNumBopThresholds; ++k) {
    errors[k] = static_cast<double>(cost_counts[k] + comp) / static_cast<double>(union_count);
  }
  return errors;
}

}  // namespace

VsdErrors VsdFromDistances(const cv::Mat& dist_test, const RenderedDistance& gt,
                           const RenderedDistance& est, double diameter_mm, double delta_mm,
                           const std::array<double, kNumBopThresholds>& taus) {
  CV_Assert(dist_test.type() == CV_64F);
  return Vsd(
      dist_test.size(), [&](int x, int y) { return dist_test.at<double>(y, x); }, gt, est,
      diameter_mm, delta_mm, taus);
}

VsdErrors VsdFromTestDepth(const cv::Mat& depth_test_mm, const DistanceConverter& converter,
                           const RenderedDistance& gt, const RenderedDistance& est,
                           double diameter_mm, double delta_mm,
                           const std::array<double, kNumBopThresholds>& taus) {
  CV_Assert(depth_test_mm.type() == CV_32F && depth_test_mm.cols == converter.width() &&
            depth_test_mm.rows == converter.height());
  return Vsd(
      depth_test_mm.size(),
      [&](int x, int y) { return converter(x, y, depth_test_mm.at<float>(y, x)); }, gt, est,
      diameter_mm, delta_mm, taus);
}

}  // namespace grcpose
