#include "grcpose/track/geocorr_matcher.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace grcpose {
namespace {

double Huber(double r, double delta) {
  const double a = std::abs(r);
  return a <= delta ? 0.5 * a * a : delta * (a - 0.5 * delta);
}

// Distance from coordinate v to grid cell `cell` of side `cell_px` along one axis (0 inside),
// less a margin for samples that the cell index rounded into the cell.
double OutsideCell(double v, int cell, double cell_px) {
  const double margin = 1e-9 * cell_px;
  const double lo = cell * cell_px - margin, hi = (cell + 1) * cell_px + margin;
  return v < lo ? lo - v : (v > hi ? v - hi : 0.0);
}

}  // namespace

std::string MatcherOptions::Validate() const {
  if (!(appearance_temperature > 0)) return "matcher.appearance_temperature must be > 0";
  if (!(kappa_u_min_px > 0) || !(kappa_u_rel >= 0)) return "matcher.kappa_u must be > 0";
  if (!(kappa_d_rel > 0) || !(kappa_d_proxy_factor > 0)) return "matcher.kappa_d must be > 0";
  if (lambda_u < 0 || lambda_d < 0) return "matcher.lambda_u/lambda_d must be >= 0";
  if (!(huber_delta > 0) || !(window > 0)) return "matcher.huber_delta and window must be > 0";
  if (!(matchability_width > 0)) return "matcher.matchability_width must be > 0";
  if (!(variance_epsilon_m2 > 0)) return "matcher.variance_epsilon_m2 must be > 0";
  return {};
}

GeoCorrMatcher::GeoCorrMatcher(const MatcherOptions& options,
                               const std::vector<Vec3>& points_in_obj,
                               const std::vector<Vec3>& normals_in_obj,
                               const Eigen::MatrixXf& point_descriptors)
    : options_(options),
      points_in_obj_(points_in_obj),
      normals_in_obj_(normals_in_obj),
      point_descriptors_(point_descriptors) {}

void GeoCorrMatcher::SetFrame(const Observation& observation, double metric_diameter_m,
                              const Eigen::MatrixXf& memory) {
  observation_ = &observation;
  const double diag = std::hypot(observation.mask_bbox.width, observation.mask_bbox.height);
  kappa_u_px_ = std::max(options_.kappa_u_min_px, options_.kappa_u_rel * diag);
  kappa_d_m_ = options_.kappa_d_rel * metric_diameter_m;
  if (observation.depth_kind == DepthKind::kProxy) kappa_d_m_ *= options_.kappa_d_proxy_factor;
  use_depth_ = observation.HasScenePoints() && observation.depth_kind != DepthKind::kNone;

  // Queries: object descriptors plus the surface memory where a slot is filled (eq. 2, Q).
  Eigen::MatrixXf queries = point_descriptors_;
  if (memory.rows() == queries.rows() && memory.cols() == queries.cols()) {
    for (Eigen::Index i = 0; i < queries.rows(); ++i) {
      if (memory.row(i).squaredNorm() > 0) {
        queries.row(i) += static_cast<float>(options_.memory_weight) * memory.row(i);
        const float norm = queries.row(i).norm();
        if (norm > 0) queries.row(i) /= norm;
      }
    }
  }
  if (observation.descriptors.rows() > 0 && observation.descriptors.cols() == queries.cols()) {
    affinity_.noalias() = queries * observation.descriptors.transpose();
  } else {
    affinity_ =
        Eigen::MatrixXf::Zero(queries.rows(), static_cast<Eigen::Index>(observation.size()));
  }
  scene_descriptors_ = observation.descriptors;
  best_similarity_.assign(static_cast<size_t>(affinity_.rows()), 0.0);
  for (Eigen::Index i = 0; i < affinity_.rows(); ++i) {
    if (affinity_.cols() > 0) best_similarity_[i] = affinity_.row(i).maxCoeff();
  }

  // Grid over the image with cells of the pair window, samples in index order within each cell.
  // (Cells of half the window examine a third fewer samples but change the order of the pairs,
  // and with it the rounding of the sums, for no measurable time: 0.5% on synth hard 11.)
  cell_px_ = std::max(1.0, options_.window * kappa_u_px_);
  grid_w_ = static_cast<int>(std::ceil(observation.camera.width / cell_px_)) + 1;
  grid_h_ = static_cast<int>(std::ceil(observation.camera.height / cell_px_)) + 1;
  std::vector<int> cell_of_sample(observation.size());
  cell_begin_.assign(static_cast<size_t>(grid_w_) * grid_h_ + 1, 0);
  for (size_t j = 0; j < observation.size(); ++j) {
    const int gx =
        std::clamp(static_cast<int>(observation.pixels[j].x() / cell_px_), 0, grid_w_ - 1);
    const int gy =
        std::clamp(static_cast<int>(observation.pixels[j].y() / cell_px_), 0, grid_h_ - 1);
    cell_of_sample[j] = gy * grid_w_ + gx;
    ++cell_begin_[cell_of_sample[j] + 1];
  }
  for (size_t c = 1; c < cell_begin_.size(); ++c) cell_begin_[c] += cell_begin_[c - 1];
  cell_samples_.resize(observation.size());
  std::vector<int> fill(cell_begin_.begin(), cell_begin_.end() - 1);
  for (size_t j = 0; j < observation.size(); ++j)
    cell_samples_[fill[cell_of_sample[j]]++] = static_cast<int>(j);
}

// Valid pairs (i, j) of the pose's visible object points with the scene samples inside the
// window around their projection, with their logits L_ij, stored per object point.
GeoCorrMatcher::CandidatePairs GeoCorrMatcher::CollectPairs(const Sim3d& cam_from_obj) const {
  const Observation& obs = *observation_;
  const size_t num_points = points_in_obj_.size();
  const double inv_t = 1.0 / options_.appearance_temperature;
  const double window_px = options_.window * kappa_u_px_;
  // Squared distances beyond this are outside the window for certain (the margin covers the
  // rounding of the square and of the square root); the rest take the exact test below.
  const double reject_sq_px = window_px * window_px * (1 + 1e-12);
  CandidatePairs out;
  out.row_begin.assign(num_points + 1, 0);
  out.point_depth_m.assign(num_points, 0.0);
  out.visible.assign(num_points, 0);
  out.pairs.reserve(num_points * 16);
  for (size_t i = 0; i < num_points; ++i) {
    out.row_begin[i] = static_cast<int>(out.pairs.size());
    const Vec3 p_cam = cam_from_obj * points_in_obj_[i];
    if (p_cam.z() <= 1e-6) continue;
    const Vec3 n_cam = cam_from_obj.rotation * normals_in_obj_[i];
    if (n_cam.dot(p_cam) >= 0) continue;  // back-facing: not observable from this pose
    const auto uv = obs.camera.Project(p_cam);
    if (!uv) continue;
    out.visible[i] = 1;
    ++out.num_visible_points;
    out.point_depth_m[i] = p_cam.z();
    // No sample lies within the window of a projection this far off the image.
    if (!(uv->x() > -window_px && uv->x() < obs.camera.width + window_px && uv->y() > -window_px &&
          uv->y() < obs.camera.height + window_px))
      continue;
    const int gx = static_cast<int>(uv->x() / cell_px_), gy = static_cast<int>(uv->y() / cell_px_);
    for (int cy = gy - 1; cy <= gy + 1; ++cy) {
      if (cy < 0 || cy >= grid_h_) continue;
      const double dy_px = OutsideCell(uv->y(), cy, cell_px_);
      for (int cx = gx - 1; cx <= gx + 1; ++cx) {
        if (cx < 0 || cx >= grid_w_) continue;
        // A cell whose nearest point lies beyond the window holds no valid pair.
        const double dx_px = OutsideCell(uv->x(), cx, cell_px_);
        if (dx_px * dx_px + dy_px * dy_px > reject_sq_px) continue;
        const int cell = cy * grid_w_ + cx;
        for (int k = cell_begin_[cell]; k < cell_begin_[cell + 1]; ++k) {
          const int j = cell_samples_[k];
          const double du_sq_px = (obs.pixels[j] - *uv).squaredNorm();
          if (du_sq_px > reject_sq_px) continue;
          const double du_px = std::sqrt(du_sq_px);
          if (du_px > window_px) continue;
          double logit = affinity_(static_cast<Eigen::Index>(i), j) * inv_t -
                         options_.lambda_u * Huber(du_px / kappa_u_px_, options_.huber_delta);
          if (use_depth_ && obs.valid[j]) {
            const double dd = std::abs(out.point_depth_m[i] - obs.depths_m[j]) / kappa_d_m_;
            logit -= options_.lambda_d * Huber(dd, options_.huber_delta);
          }
          out.pairs.push_back({j, logit});
        }
      }
    }
  }
  out.row_begin[num_points] = static_cast<int>(out.pairs.size());
  return out;
}

// Dual softmax on valid pairs only: C_ij = softmax_j(L)_ij * softmax_i(L)_ij. Each pair's
// exponentials are taken once; the maxima and log sums are kept for log C in closed form.
GeoCorrMatcher::DualSoftmax GeoCorrMatcher::ComputeDualSoftmax(const CandidatePairs& in) const {
  const std::vector<PairLogit>& pairs = in.pairs;
  const size_t num_scene = observation_->size();
  const size_t num_points = in.visible.size();
  DualSoftmax out;
  out.col_max.assign(num_scene, -std::numeric_limits<double>::infinity());
  std::vector<double> col_sum(num_scene, 0.0);
  for (const PairLogit& p : pairs) out.col_max[p.j] = std::max(out.col_max[p.j], p.logit);
  std::vector<double> col_exp(pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    col_exp[k] = std::exp(pairs[k].logit - out.col_max[pairs[k].j]);
    col_sum[pairs[k].j] += col_exp[k];
  }
  out.log_col_sum.assign(num_scene, 0.0);
  for (size_t j = 0; j < num_scene; ++j) {
    if (col_sum[j] > 0) out.log_col_sum[j] = std::log(col_sum[j]);
  }
  out.c_pair.assign(pairs.size(), 0.0);
  out.row_max.assign(num_points, -std::numeric_limits<double>::infinity());
  out.log_row_sum.assign(num_points, 0.0);
  for (size_t i = 0; i < num_points; ++i) {
    const int b = in.row_begin[i], e = in.row_begin[i + 1];
    if (!in.visible[i] || b == e) continue;
    double row_max = -std::numeric_limits<double>::infinity();
    for (int k = b; k < e; ++k) row_max = std::max(row_max, pairs[k].logit);
    double row_sum = 0;
    for (int k = b; k < e; ++k) row_sum += (out.c_pair[k] = std::exp(pairs[k].logit - row_max));
    out.row_max[i] = row_max;
    out.log_row_sum[i] = std::log(row_sum);
    for (int k = b; k < e; ++k) {
      const int j = pairs[k].j;
      out.c_pair[k] = (out.c_pair[k] / row_sum) * (col_exp[k] / col_sum[j]);
    }
  }
  return out;
}

// Per object point with mass: u_bar, p_bar, the weight w_i of eq. 4 and its memory token; the
// frame-level mass, entropy, similarity and duplicate counts.
SoftCorrespondences GeoCorrMatcher::Aggregate(const CandidatePairs& in, const DualSoftmax& softmax,
                                              bool with_tokens) const {
  const Observation& obs = *observation_;
  const std::vector<PairLogit>& pairs = in.pairs;
  const std::vector<double>& c_pair = softmax.c_pair;
  const size_t num_points = in.visible.size();
  SoftCorrespondences out;
  out.num_visible_points = in.num_visible_points;
  out.num_pairs = static_cast<int>(pairs.size());
  std::vector<int> argmax_count(obs.size(), 0);
  const bool want_tokens = with_tokens && slot_of_point_.size() == num_points &&
                           scene_descriptors_.cols() > 0 &&
                           scene_descriptors_.rows() == static_cast<Eigen::Index>(obs.size());
  std::vector<TokenPoint> token_points;
  double entropy_sum = 0, mass_sum = 0, sim_sum = 0, sim_weight = 0;
  for (size_t i = 0; i < num_points; ++i) {
    const int b = in.row_begin[i], e = in.row_begin[i + 1];
    if (!in.visible[i] || b == e) continue;
    double mass = 0;
    Vec2 u_sum = Vec2::Zero();
    Vec3 p_sum = Vec3::Zero();
    double p_mass = 0;
    int best_k = b;
    double best_c = -1;
    for (int k = b; k < e; ++k) {
      const int j = pairs[k].j;
      const double c = c_pair[k];
      mass += c;
      u_sum += c * obs.pixels[j];
      if (obs.valid[j]) {
        p_sum += c * obs.points_in_cam[j];
        p_mass += c;
      }
      sim_sum += c * affinity_(static_cast<Eigen::Index>(i), j);
      sim_weight += c;
      if (c > best_c) {
        best_c = c;
        best_k = k;
      }
    }
    mass_sum += mass;
    if (!(mass > 1e-9)) continue;
    ++argmax_count[pairs[best_k].j];
    const Vec2 u_bar = u_sum / mass;
    const bool has_point = use_depth_ && p_mass > 1e-6 * mass;
    const Vec3 p_bar = has_point ? Vec3(p_sum / p_mass) : Vec3::Zero();
    const PointSpread spread =
        Spread(in, softmax, i, PointMass{mass, p_mass, u_bar, p_bar, has_point});
    entropy_sum += spread.entropy;
    out.point_index.push_back(static_cast<int>(i));
    out.u_bar.push_back(u_bar);
    out.p_bar_in_cam.push_back(p_bar);
    out.has_point.push_back(has_point ? 1 : 0);
    out.row_mass.push_back(mass);
    out.weight.push_back(spread.matchability * mass * spread.mean_inv_var);
    if (want_tokens && slot_of_point_[i] >= 0) {
      token_points.push_back({static_cast<int>(i), mass});
      out.token_slot.push_back(slot_of_point_[i]);
      out.token_weight.push_back(out.weight.back());
    }
  }
  FillTokens(in, softmax, token_points, out);
  if (out.num_visible_points > 0) out.match_mass = mass_sum / out.num_visible_points;
  if (!out.point_index.empty()) out.match_entropy = entropy_sum / out.point_index.size();
  if (sim_weight > 0) out.mean_similarity = sim_sum / sim_weight;
  for (const int c : argmax_count) {
    if (c > 1) out.num_duplicate_assignments += c - 1;
  }
  return out;
}

// The memory token of each listed point: its expected scene descriptor sum_j C_ij f_j / sum_j
// C_ij, one row of out.token_descriptors per point.
void GeoCorrMatcher::FillTokens(const CandidatePairs& in, const DualSoftmax& softmax,
                                const std::vector<TokenPoint>& token_points,
                                SoftCorrespondences& out) const {
  if (token_points.empty()) return;
  out.token_descriptors.setZero(static_cast<Eigen::Index>(token_points.size()),
                                scene_descriptors_.cols());
  for (size_t t = 0; t < token_points.size(); ++t) {
    const size_t i = static_cast<size_t>(token_points[t].point);
    const int b = in.row_begin[i], e = in.row_begin[i + 1];
    const double mass = token_points[t].mass;
    auto token = out.token_descriptors.row(static_cast<Eigen::Index>(t));
    for (int k = b; k < e; ++k) {
      token += static_cast<float>(softmax.c_pair[k] / mass) * scene_descriptors_.row(in.pairs[k].j);
    }
  }
}

// Spread of object point i's assignment: 2D spread converted to metres at the point's depth,
// and the 3D spread where scene points exist; a floor of half a kappa keeps weights bounded.
// Entropy of q = C / mass with log C = 2 L - row_max - col_max - log(row_sum) - log(col_sum).
GeoCorrMatcher::PointSpread GeoCorrMatcher::Spread(const CandidatePairs& in,
                                                   const DualSoftmax& softmax, size_t i,
                                                   const PointMass& m) const {
  const Observation& obs = *observation_;
  const std::vector<PairLogit>& pairs = in.pairs;
  const int b = in.row_begin[i], e = in.row_begin[i + 1];
  double var_u = 0, entropy = 0;
  Vec3 var_p = Vec3::Zero();
  const double log_mass = std::log(m.mass);
  for (int k = b; k < e; ++k) {
    const int j = pairs[k].j;
    const double c = softmax.c_pair[k];
    var_u += c * (obs.pixels[j] - m.u_bar).squaredNorm();
    if (m.has_point && obs.valid[j]) var_p += c * (obs.points_in_cam[j] - m.p_bar).cwiseAbs2();
    if (c > 0) {
      const double log_c = 2 * pairs[k].logit - softmax.row_max[i] - softmax.col_max[j] -
                           softmax.log_row_sum[i] - softmax.log_col_sum[j];
      entropy -= (c / m.mass) * (log_c - log_mass);
    }
  }
  var_u = var_u / m.mass + 0.25 * kappa_u_px_ * kappa_u_px_;
  const double px_to_m = in.point_depth_m[i] / obs.camera.fx;
  Vec3 sigma2;
  if (m.has_point) {
    sigma2 = var_p / m.p_mass + Vec3::Constant(0.25 * kappa_d_m_ * kappa_d_m_);
  } else {
    sigma2 = Vec3::Constant(var_u * px_to_m * px_to_m);
  }
  PointSpread out;
  out.entropy = entropy;
  for (int c = 0; c < 3; ++c) out.mean_inv_var += 1.0 / (sigma2[c] + options_.variance_epsilon_m2);
  out.mean_inv_var /= 3.0;
  out.matchability = 1.0 / (1.0 + std::exp(-(best_similarity_[i] - options_.matchability_center) /
                                           options_.matchability_width));
  return out;
}

// Algorithm 1 lines 5-6: pairs with logits L, dual softmax C, GeoCorr aggregation.
SoftCorrespondences GeoCorrMatcher::Match(const Sim3d& cam_from_obj, bool with_tokens) const {
  if (observation_ == nullptr || observation_->size() == 0) return {};
  const CandidatePairs pairs = CollectPairs(cam_from_obj);
  if (pairs.pairs.empty()) {
    SoftCorrespondences out;
    out.num_visible_points = pairs.num_visible_points;
    return out;
  }
  return Aggregate(pairs, ComputeDualSoftmax(pairs), with_tokens);
}

}  // namespace grcpose
