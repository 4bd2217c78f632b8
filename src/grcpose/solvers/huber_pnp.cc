#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "grcpose/core/error.h"
#include "grcpose/solvers/pnp.h"
#include "grcpose/solvers/robust.h"

namespace grcpose {
namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat26 = Eigen::Matrix<double, 2, 6>;

struct Problem {
  std::span<const Vec3> points;  // object frame
  std::span<const Vec2> pixels;
  std::span<const double> weights;  // empty = all 1
  const PinholeCamera* camera;
  double scale;
  double delta;  // Huber threshold, px
  double cap;    // residual-norm truncation, px
  double Weight(size_t i) const { return weights.empty() ? 1.0 : weights[i]; }
};

struct Linearization {
  double cost = 0;
  Mat6 h = Mat6::Zero();  // sum psi_i J_i^T J_i
  Vec6 g = Vec6::Zero();  // sum psi_i J_i^T r_i
  double usable_weight = 0;
  int usable = 0;
};

// Adds psi J^T J (lower triangle only: LDLT reads no other part) and psi J^T r for the two
// Jacobian rows j0, j1 (j0[4] = j1[3] = 0), with psi_j = psi j.
inline void AccumulateNormalEquations(const Vec6& psi_j0, const Vec6& psi_j1, const Vec6& j0,
                                      const Vec6& j1, const Vec2& r, Linearization& out) {
  for (int col = 0; col < 6; ++col) {
    for (int row = col; row < 6; ++row) {
      double v;
      if (row == 4 || col == 4) {
        v = psi_j1[row] * j1[col];
      } else if (row == 3 || col == 3) {
        v = psi_j0[row] * j0[col];
      } else {
        v = psi_j0[row] * j0[col] + psi_j1[row] * j1[col];
      }
      out.h(row, col) += v;
    }
  }
  out.g += psi_j0 * r.x() + psi_j1 * r.y();
}

// Cost sum_i w_i rho(min(||r_i||, cap)) and, if requested, the IRLS normal equations with
// psi_i = w_i HuberWeight(||r_i||) and J_i = d pi/dp * [-[q_i]x, I], q_i = s R x_i, for the
// perturbation R <- Exp(omega) R, t <- t + dt.
Linearization Evaluate(const Problem& problem, const Mat3& rotation, const Vec3& translation,
                       bool with_jacobian) {
  Linearization out;
  const PinholeCamera& cam = *problem.camera;
  const double capped_cost = HuberLoss(problem.cap, problem.delta);
  for (size_t i = 0; i < problem.points.size(); ++i) {
    const double w = problem.Weight(i);
    if (w == 0) continue;
    const Vec3 q = problem.scale * (rotation * problem.points[i]);
    const Vec3 p = q + translation;
    if (!(p.z() > 0)) {
      out.cost += w * capped_cost;
      continue;
    }
    const double inv_z = 1.0 / p.z();
    const Vec2 r(cam.fx * p.x() * inv_z + cam.cx - problem.pixels[i].x(),
                 cam.fy * p.y() * inv_z + cam.cy - problem.pixels[i].y());
    const double norm = r.norm();
    if (!(norm < problem.cap)) {
      out.cost += w * capped_cost;
      continue;
    }
    out.cost += w * HuberLoss(norm, problem.delta);
    out.usable_weight += w;
    ++out.usable;
    if (!with_jacobian) continue;
    // d pi / dp = [[a, 0, c], [0, b, e]]; J = d pi/dp [-[q]x, I] written out (its zeros are
    // exact, so the sums below skip them).
    const double a = cam.fx * inv_z, c = -cam.fx * p.x() * inv_z * inv_z;
    const double b = cam.fy * inv_z, e = -cam.fy * p.y() * inv_z * inv_z;
    const Vec6 j0(c * q.y(), a * q.z() - c * q.x(), -(a * q.y()), a, 0, c);
    const Vec6 j1(e * q.y() - b * q.z(), -(e * q.x()), b * q.x(), 0, b, e);
    const double psi = w * HuberWeight(norm, problem.delta);
    AccumulateNormalEquations(psi * j0, psi * j1, j0, j1, r, out);
  }
  return out;
}

}  // namespace

std::string HuberPnpOptions::Validate() const {
  if (!std::isfinite(huber_px) || huber_px <= 0) return "huber_px must be finite and > 0";
  if (max_iterations < 0) return "max_iterations must be >= 0";
  if (!std::isfinite(min_weight_sum) || min_weight_sum < 0) {
    return "min_weight_sum must be finite and >= 0";
  }
  return {};
}

HuberPnpReport RefinePnpHuber(std::span<const Vec3> points_in_obj, std::span<const Vec2> pixels,
                              std::span<const double> weights, const PinholeCamera& camera,
                              const Sim3d& initial_cam_from_obj, const HuberPnpOptions& options) {
  if (const std::string error = options.Validate(); !error.empty()) {
    throw OptionsError("HuberPnpOptions: " + error);
  }
  if (points_in_obj.size() != pixels.size() ||
      (!weights.empty() && weights.size() != points_in_obj.size())) {
    throw std::invalid_argument("RefinePnpHuber: points, pixels and weights sizes differ");
  }
  HuberPnpReport report;
  report.cam_from_obj = initial_cam_from_obj;
  if (!camera.Validate().empty() || !initial_cam_from_obj.AllFinite() ||
      !(initial_cam_from_obj.scale > 0)) {
    return report;
  }
  for (size_t i = 0; i < points_in_obj.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    if (!std::isfinite(w) || w < 0 || !points_in_obj[i].allFinite() || !pixels[i].allFinite()) {
      return report;
    }
  }

  const Problem problem{points_in_obj,
                        pixels,
                        weights,
                        &camera,
                        initial_cam_from_obj.scale,
                        options.huber_px,
                        2.0 * std::max(camera.width, camera.height)};
  Mat3 rotation = initial_cam_from_obj.rotation;
  Vec3 translation = initial_cam_from_obj.translation;
  Linearization current = Evaluate(problem, rotation, translation, true);
  report.initial_cost = report.final_cost = current.cost;
  if (current.usable < 3 || current.usable_weight < options.min_weight_sum ||
      !std::isfinite(current.cost)) {
    return report;
  }

  double lambda = 1e-4;
  constexpr double kMaxLambda = 1e12, kMinLambda = 1e-12;
  // Converged once a step moves less than 1e-9 rad / 1e-9 m (far below pixel noise) or the
  // cost stops decreasing by more than a relative 1e-12.
  constexpr double kStepTolerance = 1e-9;
  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    report.iterations = iteration;
    // Marquardt damping of the diagonal (with a floor so unobserved directions stay bounded).
    Mat6 damped = current.h;
    for (int k = 0; k < 6; ++k) damped(k, k) += lambda * std::max(current.h(k, k), 1e-12);
    const Vec6 step = -damped.ldlt().solve(current.g);
    if (!step.allFinite()) break;
    const Mat3 rotation_new = So3Exp(step.head<3>()) * rotation;
    const Vec3 translation_new = translation + step.tail<3>();
    // The trial point is linearised at once: most steps are accepted, and its cost is the same
    // sum with or without the normal equations.
    Linearization trial = Evaluate(problem, rotation_new, translation_new, true);
    if (trial.cost < current.cost) {
      const double decrease = current.cost - trial.cost;
      const double previous = current.cost;
      rotation = rotation_new;
      translation = translation_new;
      current = std::move(trial);
      lambda = std::max(lambda * 0.1, kMinLambda);
      if (step.norm() < kStepTolerance || decrease <= 1e-12 * previous) break;
    } else {
      lambda *= 10.0;
      if (lambda > kMaxLambda || step.norm() < kStepTolerance) break;
    }
  }

  report.cam_from_obj.rotation = ProjectToSo3(rotation);
  report.cam_from_obj.translation = translation;
  report.cam_from_obj.scale = initial_cam_from_obj.scale;
  report.final_cost = current.cost;
  report.success = report.cam_from_obj.AllFinite() && std::isfinite(current.cost);
  return report;
}

}  // namespace grcpose
