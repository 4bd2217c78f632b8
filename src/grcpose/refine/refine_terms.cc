#include "grcpose/refine/refine_terms.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "grcpose/solvers/robust.h"

namespace grcpose::refine_detail {
namespace {

using Mat27 = Eigen::Matrix<double, 2, 7>;
using Mat37 = Eigen::Matrix<double, 3, 7>;
using Mat23 = Eigen::Matrix<double, 2, 3>;

Mat3 Hat(const Vec3& a) {
  Mat3 m;
  m << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return m;
}

// A camera-frame point and its derivative d X_c / d xi = [-[q]x, I, q], q = s R x_obj.
struct PlacedPoint {
  Vec3 point_in_cam;
  Mat37 d_point;
};

PlacedPoint Place(const Sim3d& cam_from_obj, const Vec3& point_in_obj) {
  const Vec3 q = cam_from_obj.scale * (cam_from_obj.rotation * point_in_obj);
  PlacedPoint out;
  out.point_in_cam = q + cam_from_obj.translation;
  out.d_point.leftCols<3>() = -Hat(q);
  out.d_point.middleCols<3>(3).setIdentity();
  out.d_point.col(6) = q;
  return out;
}

Mat23 ProjectionJacobian(const PinholeCamera& camera, const Vec3& p) {
  const double inv_z = 1.0 / p.z();
  Mat23 j;
  j << camera.fx * inv_z, 0, -camera.fx * p.x() * inv_z * inv_z, 0, camera.fy * inv_z,
      -camera.fy * p.y() * inv_z * inv_z;
  return j;
}

double Rho1(double x) { return HuberLoss(x, 1.0); }

// Adds one scalar residual r (in its unit) with Jacobian j to `out`, normalised by delta.
void AddResidual(double r, const Row7& j, double delta, bool with_derivatives,
                 TermEvaluation* out) {
  const double x = r / delta;
  out->loss += Rho1(x);
  ++out->usable;
  if (!with_derivatives) return;
  const double psi = HuberWeight(x, 1.0);
  out->gradient.noalias() += (psi * x / delta) * j.transpose();
  out->hessian.noalias() += (psi / (delta * delta)) * j.transpose() * j;
}

// Turns the sums into the mean over the points whose measurement was available (see the
// header); when fewer than half of the set's points are available, the shortfall up to half
// is charged `capped` each, so moving the object off the data never lowers the loss.
void Normalise(int set_size, int missing, double capped, TermEvaluation* out) {
  if (set_size <= 0) {
    *out = TermEvaluation{};
    return;
  }
  const int available = set_size - missing, floor = (set_size + 1) / 2;
  if (available < floor) out->loss += (floor - available) * capped;
  const double inv = 1.0 / std::max(available, floor);
  out->loss *= inv;
  out->gradient *= inv;
  out->hessian *= inv;
}

bool ProjectInto(const PinholeCamera& camera, const Vec3& p, Vec2* uv) {
  if (!(p.z() > 1e-6)) return false;
  *uv = Vec2(camera.fx * p.x() / p.z() + camera.cx, camera.fy * p.y() / p.z() + camera.cy);
  return uv->allFinite();
}

}  // namespace

Sim3d PerturbLeft(const Sim3d& cam_from_obj, const Vec7& xi) {
  Sim3d out;
  out.rotation = So3Exp(xi.head<3>()) * cam_from_obj.rotation;
  out.translation = cam_from_obj.translation + xi.segment<3>(3);
  out.scale = std::exp(xi(6)) * cam_from_obj.scale;
  return out;
}

bool SampleBilinear(const cv::Mat& image_f32, const cv::Point& origin, const Vec2& uv,
                    bool reject_zero, BilinearSample* out) {
  const double x = uv.x() - 0.5 - origin.x, y = uv.y() - 0.5 - origin.y;
  if (!(x >= 0 && y >= 0)) return false;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  if (x0 + 1 >= image_f32.cols || y0 + 1 >= image_f32.rows) return false;
  const float* row0 = image_f32.ptr<float>(y0) + x0;
  const float* row1 = image_f32.ptr<float>(y0 + 1) + x0;
  const double v00 = row0[0], v10 = row0[1], v01 = row1[0], v11 = row1[1];
  if (reject_zero && (v00 == 0 || v10 == 0 || v01 == 0 || v11 == 0)) return false;
  const double ax = x - x0, ay = y - y0;
  const double top = v00 + ax * (v10 - v00), bottom = v01 + ax * (v11 - v01);
  out->value = top + ay * (bottom - top);
  out->gradient = Vec2((1 - ay) * (v10 - v00) + ay * (v11 - v01), bottom - top);
  return true;
}

Vec2 Chromaticity(double b, double g, double r) {
  const double inv = 1.0 / (b + g + r + kChromaEpsilon);
  return Vec2((r + kChromaEpsilon / 3) * inv, (g + kChromaEpsilon / 3) * inv);
}

cv::Mat MaskSignedDistance(const cv::Mat& mask, const cv::Rect& roi) {
  // Boundary pixels: object pixels with a background 4-neighbour. The ROI is padded by
  // replication, so where the mask is cut by the image (or ROI) edge there is no boundary: what
  // lies beyond is unknown, and a spurious edge there would pull contour points inward. One
  // distance transform to the nearest boundary pixel d then gives SDF = -(d + 0.5) inside and
  // d - 0.5 outside, the same as the two transforms of the mask and its complement at half the
  // cost. The 3x3 chamfer (axial step 0.955, diagonal 1.369) is within 5% of the Euclidean
  // distance and exact in sign and zero crossing to 0.05 px, at 60% of the 5x5 mask's time; the
  // silhouette residual needs its zero level set and a gradient of about unit length, not exact
  // far distances.
  cv::Mat inside;
  cv::compare(mask(roi), 0, inside, cv::CMP_NE);
  cv::copyMakeBorder(inside, inside, 1, 1, 1, 1, cv::BORDER_REPLICATE);
  cv::Mat eroded;
  cv::erode(inside, eroded, cv::getStructuringElement(cv::MORPH_CROSS, cv::Size(3, 3)),
            cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::Mat not_boundary = (inside == 0) | (eroded != 0);  // distanceTransform measures to zeros
  cv::Mat d;
  cv::distanceTransform(not_boundary, d, cv::DIST_L2, cv::DIST_MASK_3);
  cv::Mat sdf(roi.height, roi.width, CV_32F);
  for (int y = 0; y < roi.height; ++y) {
    const uint8_t* in = inside.ptr<uint8_t>(y + 1) + 1;
    const float* dist = d.ptr<float>(y + 1) + 1;
    float* s = sdf.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x) s[x] = in[x] ? -(dist[x] + 0.5f) : dist[x] - 0.5f;
  }
  return sdf;
}

void ChromaticityImages(const cv::Mat& bgr, const cv::Rect& roi, cv::Mat* chroma_r,
                        cv::Mat* chroma_g) {
  chroma_r->create(roi.height, roi.width, CV_32F);
  chroma_g->create(roi.height, roi.width, CV_32F);
  for (int y = 0; y < roi.height; ++y) {
    const cv::Vec3b* src = bgr.ptr<cv::Vec3b>(y + roi.y) + roi.x;
    float* cr = chroma_r->ptr<float>(y);
    float* cg = chroma_g->ptr<float>(y);
    for (int x = 0; x < roi.width; ++x) {
      const Vec2 c = Chromaticity(src[x][0], src[x][1], src[x][2]);
      cr[x] = static_cast<float>(c.x());
      cg[x] = static_cast<float>(c.y());
    }
  }
}

void TermEvaluation::Add(const TermEvaluation& other, double weight) {
  loss += weight * other.loss;
  gradient += weight * other.gradient;
  hessian += weight * other.hessian;
}

namespace {

// Whether image position uv lands on an occluded pixel of the frame's region.
bool HiddenAt(const FrameData& frame, const Vec2& uv) {
  if (frame.occluded.empty()) return false;
  const int x = static_cast<int>(std::floor(uv.x())) - frame.roi.x;
  const int y = static_cast<int>(std::floor(uv.y())) - frame.roi.y;
  if (x < 0 || y < 0 || x >= frame.occluded.cols || y >= frame.occluded.rows) return false;
  return frame.occluded.at<uint8_t>(y, x) != 0;
}

}  // namespace

TermEvaluation EvaluateSilhouette(const FrameData& frame, const Correspondences& set,
                                  const Sim3d& cam_from_obj, const TermScales& scales,
                                  bool with_derivatives) {
  TermEvaluation out;
  if (frame.sdf_px.empty()) return out;
  const double capped = Rho1(scales.gate_sil_px / scales.huber_sil_px);
  int missing = 0;
  for (const ContourPoint& c : set.contour) {
    const PlacedPoint p = Place(cam_from_obj, c.point_in_obj);
    Vec2 uv;
    BilinearSample s;
    if (!ProjectInto(frame.camera, p.point_in_cam, &uv) ||
        !SampleBilinear(frame.sdf_px, frame.roi.tl(), uv, false, &s) || HiddenAt(frame, uv)) {
      ++missing;
      continue;
    }
    if (!(std::abs(s.value - c.target_px) <= scales.gate_sil_px)) {
      out.loss += capped;
      continue;
    }
    const Row7 j =
        s.gradient.transpose() * ProjectionJacobian(frame.camera, p.point_in_cam) * p.d_point;
    AddResidual(s.value - c.target_px, j, scales.huber_sil_px, with_derivatives, &out);
  }
  Normalise(static_cast<int>(set.contour.size()), missing, capped, &out);
  return out;
}

TermEvaluation EvaluateDepth(const FrameData& frame, const Correspondences& set,
                             const Sim3d& cam_from_obj, const TermScales& scales,
                             bool with_derivatives) {
  TermEvaluation out;
  if (frame.depth_m.empty()) return out;
  const double capped = Rho1(scales.gate_depth_m / scales.huber_depth_m);
  int missing = 0;
  for (const SurfacePoint& sp : set.surface) {
    if (!sp.has_depth) continue;
    const PlacedPoint p = Place(cam_from_obj, sp.point_in_obj);
    Vec2 uv;
    BilinearSample s;
    if (!ProjectInto(frame.camera, p.point_in_cam, &uv) ||
        !SampleBilinear(frame.depth_m, cv::Point(0, 0), uv, true, &s)) {
      ++missing;
      continue;
    }
    const double r = s.value - p.point_in_cam.z();
    if (!(std::abs(r) <= scales.gate_depth_m)) {
      out.loss += capped;
      continue;
    }
    const Row7 j =
        s.gradient.transpose() * ProjectionJacobian(frame.camera, p.point_in_cam) * p.d_point -
        p.d_point.row(2);
    AddResidual(r, j, scales.huber_depth_m, with_derivatives, &out);
  }
  Normalise(set.num_depth, missing, capped, &out);
  return out;
}

TermEvaluation EvaluatePointToPlane(const FrameData& frame, const Correspondences& set,
                                    const Sim3d& cam_from_obj, const TermScales& scales,
                                    bool with_derivatives) {
  TermEvaluation out;
  if (frame.depth_m.empty()) return out;
  const double capped = Rho1(scales.gate_depth_m / scales.huber_p2pl_m);
  for (const SurfacePoint& sp : set.surface) {
    if (!sp.has_depth) continue;
    const PlacedPoint p = Place(cam_from_obj, sp.point_in_obj);
    const Vec3 n = cam_from_obj.rotation * sp.normal_in_obj;
    const Vec3 diff = p.point_in_cam - sp.measured_in_cam;
    const double r = n.dot(diff);
    if (!(std::abs(r) <= scales.gate_depth_m)) {
      out.loss += capped;
      continue;
    }
    // d n / d omega = -[n]x, so d (n . diff) / d omega = diff^T (-[n]x) + n^T d diff / d omega.
    Row7 j = n.transpose() * p.d_point;
    j.leftCols<3>() += -diff.transpose() * Hat(n);
    AddResidual(r, j, scales.huber_p2pl_m, with_derivatives, &out);
  }
  Normalise(set.num_depth, 0, capped, &out);
  return out;
}

TermEvaluation EvaluateColor(const FrameData& frame, const Correspondences& set,
                             const Sim3d& cam_from_obj, const TermScales& scales,
                             bool with_derivatives) {
  TermEvaluation out;
  if (frame.chroma_r.empty()) return out;
  const double capped = 2 * Rho1(scales.gate_rgb / scales.huber_rgb);
  int missing = 0;
  for (const SurfacePoint& sp : set.surface) {
    if (!sp.has_color) continue;
    const PlacedPoint p = Place(cam_from_obj, sp.point_in_obj);
    Vec2 uv;
    BilinearSample sr, sg;
    if (!ProjectInto(frame.camera, p.point_in_cam, &uv) ||
        !SampleBilinear(frame.chroma_r, frame.roi.tl(), uv, false, &sr) ||
        !SampleBilinear(frame.chroma_g, frame.roi.tl(), uv, false, &sg)) {
      ++missing;
      continue;
    }
    const Mat27 d_uv = ProjectionJacobian(frame.camera, p.point_in_cam) * p.d_point;
    AddResidual(sr.value - sp.model_chroma.x(), sr.gradient.transpose() * d_uv, scales.huber_rgb,
                with_derivatives, &out);
    AddResidual(sg.value - sp.model_chroma.y(), sg.gradient.transpose() * d_uv, scales.huber_rgb,
                with_derivatives, &out);
  }
  Normalise(set.num_color, missing, capped, &out);
  return out;
}

namespace {

// Inverse of the left Jacobian of SO(3): Log(Exp(d) Exp(phi)) = phi + J_l^{-1}(phi) d + O(d^2).
Mat3 InverseLeftJacobianSo3(const Vec3& phi) {
  const double theta = phi.norm();
  const Mat3 hat = Hat(phi);
  if (theta < 1e-6) return Mat3::Identity() - 0.5 * hat + hat * hat / 12.0;
  const double coefficient =
      1.0 / (theta * theta) - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  return Mat3::Identity() - 0.5 * hat + coefficient * hat * hat;
}

}  // namespace

TermEvaluation EvaluatePosePrior(const Sim3d& cam_from_obj, const Sim3d& anchor_cam_from_obj,
                                 const PriorScales& scales) {
  const Vec3 omega = So3Log(cam_from_obj.rotation * anchor_cam_from_obj.rotation.transpose());
  Vec7 r;
  r.head<3>() = omega / scales.rotation_rad;
  r.segment<3>(3) =
      (cam_from_obj.translation - anchor_cam_from_obj.translation) / scales.translation;
  r(6) = std::log(cam_from_obj.scale / anchor_cam_from_obj.scale) / scales.log_scale;
  Mat7 j = Mat7::Zero();
  j.topLeftCorner<3, 3>() = InverseLeftJacobianSo3(omega) / scales.rotation_rad;
  j.block<3, 3>(3, 3) = Mat3::Identity() / scales.translation;
  j(6, 6) = 1.0 / scales.log_scale;
  TermEvaluation out;
  out.loss = 0.5 * r.squaredNorm();
  out.gradient = j.transpose() * r;
  out.hessian = j.transpose() * j;
  out.usable = 1;
  return out;
}

}  // namespace grcpose::refine_detail
