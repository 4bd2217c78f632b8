#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "grcpose/geometry/sim3.h"
#include "grcpose/track/observation.h"

namespace grcpose {

// Training-free GeoCorr-Matcher (paper §3.2, eqs. 2-4). For candidate h the logits are
//   L_ij = Q_i . A_j / T_app + B^geo_ij,
//   B^geo_ij = -lambda_u rho(Delta^u_ij) - lambda_d D^val_j rho(Delta^d_ij),
// with Q = Z^o + memory_weight * M (object descriptors plus surface memory), A = Z^s (scene
// descriptors), Delta^u = ||pi(G x_i) - u_j|| / kappa_u, Delta^d = |d_{h,i} - d_j| / kappa_d and
// rho the Huber penalty. The learned Phi_theta is zero in this form; the fixed 1/T_app replaces W_q
// W_k^T / sqrt(d) (unit-norm descriptors), so learned projections can replace both later. Pairs
// with Delta^u > window are invalid (masked before normalisation), as are back-facing object
// points. C = softmax_j(L) * softmax_i(L) (dual softmax).
struct MatcherOptions {
  double appearance_temperature = 0.1;  // T_app on cosine similarities
  // kappa_u = max(kappa_u_min_px, kappa_u_rel * mask bbox diagonal): residuals are normalised by
  // the object's image size so one setting serves near and far objects.
  double kappa_u_min_px = 3.0;
  double kappa_u_rel = 0.04;
  double kappa_d_rel = 0.05;  // kappa_d = kappa_d_rel * metric object diameter (measured depth)
  double kappa_d_proxy_factor = 3;  // proxy geometry is trusted less (global scale error)
  double lambda_u = 1.0, lambda_d = 1.0;
  double huber_delta = 1.0;  // on normalised residuals
  double window = 2.0;       // max Delta^u of a valid pair (in kappa_u)
  double memory_weight = 0.5;
  // Matchability m_i = sigmoid((max_j cos_ij - matchability_center) / matchability_width).
  double matchability_center = 0.5, matchability_width = 0.1;
  double variance_epsilon_m2 = 1e-6;  // epsilon of eq. 4 (m^2)
  std::string Validate() const;
};

// Soft correspondences of one candidate: for each object point with positive weight, the
// expected image point u_bar, expected camera-frame scene point p_bar (when depth exists) and
// the weight w_i = m_i * (sum_j C_ij) * mean_c 1/(sigma_c^2 + eps) (eq. 4).
struct SoftCorrespondences {
  std::vector<int> point_index;
  std::vector<Vec2> u_bar;
  std::vector<Vec3> p_bar_in_cam;
  std::vector<char> has_point;
  std::vector<double> weight;
  std::vector<double> row_mass;
  double match_mass = 0;       // mean row mass over visible points
  double match_entropy = 0;    // mean entropy of the normalised rows
  double mean_similarity = 0;  // C-weighted mean descriptor cosine
  int num_visible_points = 0;
  int num_pairs = 0;
  int num_duplicate_assignments = 0;  // scene samples that are the argmax of several points
  // Surface-memory tokens (eq. 5): for matched points that own a memory slot, the expected
  // scene descriptor sum_j C_ij f_j / sum_j C_ij, its slot and weight w_i.
  std::vector<int> token_slot;
  std::vector<double> token_weight;
  Eigen::MatrixXf token_descriptors;
  size_t size() const { return point_index.size(); }
};

// Per-frame state: scene samples indexed on a pixel grid and the appearance affinity
// S = Q A^T (computed once per frame, shared by all candidates).
class GeoCorrMatcher {
 public:
  GeoCorrMatcher(const MatcherOptions& options, const std::vector<Vec3>& points_in_obj,
                 const std::vector<Vec3>& normals_in_obj, const Eigen::MatrixXf& point_descriptors);

  // Prepares the frame: memory (N_o x C, zero rows = empty slot) may be empty.
  void SetFrame(const Observation& observation, double metric_diameter_m,
                const Eigen::MatrixXf& memory = {});

  // Soft correspondences of the candidate pose; the surface-memory tokens only when
  // `with_tokens` (and memory slots are set): a caller that only solves from the matches skips
  // them.
  SoftCorrespondences Match(const Sim3d& cam_from_obj, bool with_tokens = true) const;

  // slot_of_point[i] = memory slot of object point i, or -1 (N_o entries); empty = no tokens.
  void SetMemorySlots(std::vector<int> slot_of_point) { slot_of_point_ = std::move(slot_of_point); }

  // Appearance cosine matrix S (N_o x N_s) of the current frame.
  const Eigen::MatrixXf& Affinity() const { return affinity_; }
  double kappa_u_px() const { return kappa_u_px_; }

 private:
  struct PairLogit {
    int j;         // scene sample
    double logit;  // L_ij
  };
  // Valid pairs per object point i (CSR: pairs[row_begin[i], row_begin[i + 1])).
  struct CandidatePairs {
    std::vector<PairLogit> pairs;
    std::vector<int> row_begin;
    std::vector<double> point_depth_m;  // camera-frame depth of each visible point
    std::vector<char> visible;          // in front of the camera, front-facing, projected
    int num_visible_points = 0;
  };
  // C_ij per pair and the terms of log C_ij.
  struct DualSoftmax {
    std::vector<double> c_pair;
    std::vector<double> row_max, log_row_sum;  // per object point
    std::vector<double> col_max, log_col_sum;  // per scene sample
  };
  // Object point i's assignment mass and expectations.
  struct PointMass {
    double mass = 0, p_mass = 0;  // sum_j C_ij, over all / over samples with a scene point
    Vec2 u_bar = Vec2::Zero();
    Vec3 p_bar = Vec3::Zero();
    bool has_point = false;
  };
  struct PointSpread {
    double entropy = 0, mean_inv_var = 0, matchability = 0;
  };

  CandidatePairs CollectPairs(const Sim3d& cam_from_obj) const;
  DualSoftmax ComputeDualSoftmax(const CandidatePairs& in) const;
  SoftCorrespondences Aggregate(const CandidatePairs& in, const DualSoftmax& softmax,
                                bool with_tokens) const;
  // An object point that gets a memory token, with its row mass sum_j C_ij.
  struct TokenPoint {
    int point;
    double mass;
  };
  void FillTokens(const CandidatePairs& in, const DualSoftmax& softmax,
                  const std::vector<TokenPoint>& token_points, SoftCorrespondences& out) const;
  PointSpread Spread(const CandidatePairs& in, const DualSoftmax& softmax, size_t i,
                     const PointMass& m) const;

  MatcherOptions options_;
  const std::vector<Vec3>& points_in_obj_;
  const std::vector<Vec3>& normals_in_obj_;
  const Eigen::MatrixXf& point_descriptors_;
  const Observation* observation_ = nullptr;
  Eigen::MatrixXf affinity_;
  // The frame's scene descriptors A, one contiguous row per sample (the tokens read rows).
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> scene_descriptors_;
  std::vector<double> best_similarity_;
  double kappa_u_px_ = 1.0, kappa_d_m_ = 1.0;
  bool use_depth_ = false;
  // Grid index of scene samples (CSR): cell c holds cell_samples_[cell_begin_[c], cell_begin_[c
  // + 1]); cells are at least the window, so a window reaches one cell either side.
  double cell_px_ = 1.0;
  int grid_w_ = 0, grid_h_ = 0;
  std::vector<int> cell_begin_, cell_samples_;
  std::vector<int> slot_of_point_;
};

}  // namespace grcpose
