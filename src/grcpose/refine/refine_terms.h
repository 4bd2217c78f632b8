#pragma once

// Internal to refine/ (and its tests): the measurement terms of l_meas (paper eq. A7) on fixed
// correspondence sets, each with its analytic gradient and Gauss-Newton Hessian.
//
// Normalisation, stated once: every measurement term is the mean over its points of a Huber
// penalty on the residual in units of its own Huber threshold,
//   l_term = (1 / N_term) sum_i rho_1(r_i / delta_term),  rho_1 = HuberLoss(., 1),
// so each term is dimensionless, about 0.5 per point at one threshold of error, whatever its
// unit (px, m, chromaticity), and the paper's weights 0.05 / 3 / 3 / 0.15 compare like with like.
// The mean runs over the points of the set whose measurement is available at the evaluated
// pose: a point that leaves the image or the prepared region, or lands in a depth hole, carries
// no information and leaves the mean (charging it would push points away from holes and image
// edges, a bias). A point whose residual is beyond its gate (occluder, background, a wrong
// mask region) stays in the mean at the constant cost rho_1(gate / delta) with zero gradient.
// When fewer than half of the set's points are available, the shortfall up to half is charged
// that constant each, so moving the object off the data never lowers the loss.

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "grcpose/geometry/camera.h"
#include "grcpose/geometry/sim3.h"
#include "grcpose/refine/refine.h"
#include "grcpose/render/rasterizer.h"

namespace grcpose::refine_detail {

using Mat7 = Eigen::Matrix<double, 7, 7>;
using Row7 = Eigen::Matrix<double, 1, 7>;

// The perturbation the solver and the Jacobians use, xi = [omega, v, sigma] (order of
// Sim3d::Exp): R <- So3Exp(omega) R, t <- t + v, s <- exp(sigma) s. It rotates and scales
// about the object origin as placed in the camera (q = s R x_obj), which keeps rotation and
// translation well separated (as RefinePnpHuber does).
Sim3d PerturbLeft(const Sim3d& cam_from_obj, const Vec7& xi);

// Bilinear interpolation of a single-channel CV_32F image at continuous image coordinates
// (pixel (x, y) has its centre at (x + 0.5, y + 0.5)) with the exact gradient of the
// interpolant. `origin` is the image position of the image's pixel (0, 0) (for ROI images).
// False outside the image or, with reject_zero, when any of the four corners is 0 (depth hole).
struct BilinearSample {
  double value = 0;
  Vec2 gradient = Vec2::Zero();  // per pixel of the image coordinates
};
bool SampleBilinear(const cv::Mat& image_f32, const cv::Point& origin, const Vec2& uv,
                    bool reject_zero, BilinearSample* out);

// The frame's measurements, prepared once per RefinePose over a region around the object.
struct FrameData {
  PinholeCamera camera;
  cv::Rect roi;      // frame pixels covered by sdf_px and chroma
  cv::Mat sdf_px;    // CV_32F over roi: signed distance to the mask boundary, + outside
  cv::Mat occluded;  // CV_8U over roi: nonzero = may be hidden, outside the mask (or empty)
  cv::Mat depth_m;   // CV_32F full frame, 0 = no reading (empty: no depth terms)
  cv::Mat chroma_r, chroma_g;  // CV_32F over roi: (R + e/3) / (R + G + B + e), same for G
};

// Regularised chromaticity of a BGR colour (0..255): dark pixels tend to grey instead of
// amplifying noise. kChromaEpsilon is in the same 0..255 units.
inline constexpr double kChromaEpsilon = 30.0;
Vec2 Chromaticity(double b, double g, double r);

// Signed distance (px) of the mask boundary at pixel centres over `roi` of `mask` (nonzero =
// object): +(d_out - 0.5) outside, -(d_in - 0.5) inside, so the boundary between two pixels is
// at 0. Where the mask reaches the edge of `roi` there is no boundary (beyond it is unknown);
// a mask without a boundary in `roi` gives large finite distances.
cv::Mat MaskSignedDistance(const cv::Mat& mask, const cv::Rect& roi);
// The two chromaticity channels of `bgr` over `roi`.
void ChromaticityImages(const cv::Mat& bgr, const cv::Rect& roi, cv::Mat* chroma_r,
                        cv::Mat* chroma_g);

struct ContourPoint {
  Vec3 point_in_obj;
  double target_px;  // SDF the point should sample at the true pose (render pixel-centre offset)
};

struct SurfacePoint {
  Vec3 point_in_obj;
  Vec3 normal_in_obj;
  bool has_depth = false;               // measured depth near it when the set was built
  Vec3 measured_in_cam = Vec3::Zero();  // back-projected measured depth (p2pl target)
  bool has_color = false;
  Vec2 model_chroma = Vec2::Zero();  // chromaticity of the rendered mesh colour
};

// One render's correspondence set (fixed during the inner iterations).
struct Correspondences {
  std::vector<ContourPoint> contour;
  std::vector<SurfacePoint> surface;
  int num_depth = 0, num_color = 0;  // surface points with has_depth / has_color
};

// A term's value at a pose: loss (normalised as above), its gradient d loss / d xi and the
// Gauss-Newton Hessian sum_i psi_i J_i^T J_i / (N delta^2) (psi = HuberWeight).
struct TermEvaluation {
  double loss = 0;
  Vec7 gradient = Vec7::Zero();
  Mat7 hessian = Mat7::Zero();
  int usable = 0;  // points inside their gate
  void Add(const TermEvaluation& other, double weight);
};

struct TermScales {
  double huber_sil_px = 2.0, gate_sil_px = 20.0;
  double huber_depth_m = 0.010, huber_p2pl_m = 0.005, gate_depth_m = 0.05;
  double huber_rgb = 0.10, gate_rgb = 0.5;  // gate_rgb: only the cost charged below half
};

// l_sil: r_i = SDF(pi(X_c)) - target_i, px (gate gate_sil_px); a point projected onto an
// occluded pixel is unavailable (its silhouette is hidden, not absent).
TermEvaluation EvaluateSilhouette(const FrameData& frame, const Correspondences& set,
                                  const Sim3d& cam_from_obj, const TermScales& scales,
                                  bool with_derivatives);
// l_depth: r_i = D(pi(X_c)) - z(X_c), m; D bilinear in the measured depth (a zero among the
// four pixels is a hole).
TermEvaluation EvaluateDepth(const FrameData& frame, const Correspondences& set,
                             const Sim3d& cam_from_obj, const TermScales& scales,
                             bool with_derivatives);
// l_p2pl: r_i = n_c . (X_c - P_i), m; P_i fixed when the set was built (projective ICP).
TermEvaluation EvaluatePointToPlane(const FrameData& frame, const Correspondences& set,
                                    const Sim3d& cam_from_obj, const TermScales& scales,
                                    bool with_derivatives);
// l_rgb: r_i = c(pi(X_c)) - m_i per chromaticity channel (two residuals per point).
TermEvaluation EvaluateColor(const FrameData& frame, const Correspondences& set,
                             const Sim3d& cam_from_obj, const TermScales& scales,
                             bool with_derivatives);

// l_delta / l_temp: 0.5 |r|^2 with r = [Log(R R_a^T) / rotation_rad, (t - t_a) / translation,
// log(s / s_a) / log_scale], the decoupled tangent distance to the anchor pose in units of
// the given scales (no Huber: a prior, not a measurement).
struct PriorScales {
  double rotation_rad = 1.0, translation = 0.1, log_scale = 1.0;
};
TermEvaluation EvaluatePosePrior(const Sim3d& cam_from_obj, const Sim3d& anchor_cam_from_obj,
                                 const PriorScales& scales);

// Correspondence building (refine.cc).

// Which measurement terms the input supports.
struct ActiveTerms {
  bool sil = false, depth = false, rgb = false;
  bool Any() const { return sil || depth; }
};
ActiveTerms FindActiveTerms(const RefineInput& input);

// The SDF / chromaticity region of a pose: the projected bounding box `box` (continuous image
// coordinates) grown by 15% of its size and 16 px, clipped to the image.
cv::Rect RefineRegion(const cv::Rect2d& box, const PinholeCamera& camera);
// The frame's measurement images over `roi` (frame pixels).
FrameData PrepareFrameOver(const RefineInput& input, const ActiveTerms& active,
                           const cv::Rect& roi);
// PrepareFrameOver(RefineRegion(box)).
FrameData PrepareFrame(const RefineInput& input, const ActiveTerms& active, const cv::Rect2d& box);

struct SetBuilder {
  const RefineInput* input;
  const RefineOptions* options;
  const ActiveTerms* active;
  std::array<Vec3, 8> corners_in_obj;  // bounding box of the mesh, object frame
};
std::array<Vec3, 8> BoxCorners(const Mesh& mesh);
// Image box of the projected corners; nullopt when one is behind the camera.
std::optional<cv::Rect2d> ProjectedBox(const std::array<Vec3, 8>& corners_in_obj,
                                       const Sim3d& cam_from_obj, const PinholeCamera& camera);

// Silhouette contour pixels of a render (mask pixels with a background 4-neighbour or on the
// render's edge), subsampled to at most max_points in scan order.
std::vector<SurfacePixel> ContourPixels(const RenderBuffers& buffers, int max_points);
// Appends the covered pixels of a regular grid over the render, spaced for about max_points.
void AppendGridPixels(const RenderBuffers& buffers, int max_points,
                      std::vector<SurfacePixel>* pixels);

// One ROI render at cam_from_obj (longer side at most max_render_px) -> silhouette contour
// points (mask pixels with a background 4-neighbour) and a grid of surface points, each
// associated with the measurements at its projection. With RefineInput::views the points are
// the nearest sparse view's instead, and nothing is rendered. nullopt when nothing is usable.
std::optional<Correspondences> BuildCorrespondences(const SetBuilder& builder,
                                                    const FrameData& frame,
                                                    const Sim3d& cam_from_obj);

}  // namespace grcpose::refine_detail
