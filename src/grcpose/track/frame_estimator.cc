#include "grcpose/track/frame_estimator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <thread>

#include "grcpose/mesh/simplify.h"
#include "grcpose/solvers/pose_nms.h"

namespace grcpose {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double Finite(double v) { return std::isfinite(v) ? v : 0.0; }

// Nearest object point of each scene sample on the appearance affinity, kept when it passes the
// ratio test (best / second-best cosine) or is a mutual nearest neighbour: descriptor matches
// for the geometric proposals H_2D3D / H_3D3D (RANSAC removes the outliers).
struct DescriptorMatches {
  std::vector<int> point, sample;
  std::vector<double> similarity;
};

DescriptorMatches MatchDescriptors(const Eigen::MatrixXf& affinity, double ratio) {
  DescriptorMatches out;
  const Eigen::Index n_o = affinity.rows(), n_s = affinity.cols();
  if (n_o < 2 || n_s < 1) return out;
  std::vector<Eigen::Index> best_of_point(static_cast<size_t>(n_o));
  for (Eigen::Index i = 0; i < n_o; ++i) affinity.row(i).maxCoeff(&best_of_point[i]);
  for (Eigen::Index j = 0; j < n_s; ++j) {
    float best = -2, second = -2;
    Eigen::Index best_i = -1;
    for (Eigen::Index i = 0; i < n_o; ++i) {
      const float s = affinity(i, j);
      if (s > best) {
        second = best;
        best = s;
        best_i = i;
      } else if (s > second) {
        second = s;
      }
    }
    if (best_i < 0 || best <= 0) continue;
    const bool mutual = best_of_point[best_i] == j;
    if (!mutual && second > 0 && second > ratio * best) continue;
    out.point.push_back(static_cast<int>(best_i));
    out.sample.push_back(static_cast<int>(j));
    out.similarity.push_back(best);
  }
  return out;
}

}  // namespace

std::string FrameEstimatorOptions::Validate() const {
  for (const std::string& e :
       {observation.Validate(), retrieval.Validate(), pnp.Validate(), sim3.Validate(),
        matcher.Validate(), solver.Validate(), emission.Validate()}) {
    if (!e.empty()) return e;
  }
  if (top_k < 1) return "top_k must be >= 1";
  if (max_render_faces < 100) return "max_render_faces must be >= 100";
  if (num_threads < 1) return "num_threads must be >= 1";
  if (refine_top < 0 || refine_iterations < 0) return "refine_top and refine_iterations must be >= 0";
  if (!(nms_rotation_rad >= 0) || !(nms_translation_rel >= 0)) return "NMS thresholds must be >= 0";
  if (!(match_ratio > 0 && match_ratio <= 1)) return "match_ratio must be in (0, 1]";
  return {};
}

FrameEstimator::FrameEstimator(const FrameEstimatorOptions& options, const OnboardedObject& object,
                               const TemplateBank& bank)
    : options_(options), object_(object), bank_(bank) {
  points_in_obj_ = object.samples.points;
  render_mesh_ = SimplifyForRendering(object.mesh, options.max_render_faces);
  render_mesh_closed_ = IsClosedOutwardSurface(render_mesh_);
  normals_in_obj_ = object.samples.normals;
}

FrameEstimate FrameEstimator::Estimate(const FrameInput& frame, const DenseDescriptors& descriptors,
                                       const std::vector<Sim3d>& propagated,
                                       std::optional<double> scale_hint,
                                       const Eigen::MatrixXf& memory) const {
  FrameEstimate out;
  FrameDiagnostics& diag = out.diagnostics;
  Rng rng(options_.seed, static_cast<uint64_t>(frame.frame_index), "frame-estimator");

  auto t0 = Clock::now();
  const Observation obs = BuildObservation(frame, descriptors, options_.observation, rng);
  diag.ms_observation = MsSince(t0);
  out.visible = obs.visible;
  const double d_o = object_.diameter_m;
  if (!obs.visible) {
    out.metric_diameter_m = d_o * scale_hint.value_or(1.0);
    return out;
  }
  const bool has_points = obs.HasScenePoints();
  const bool estimate_scale = !options_.metric_scale && has_points;

  // H_retr: template retrieval.
  t0 = Clock::now();
  RetrievalQuery query{obs.mask, descriptors, obs.camera, obs.median_depth_m};
  query.object_scale = options_.metric_scale ? 1.0 : scale_hint.value_or(1.0);
  query.estimate_scale_from_depth = estimate_scale;
  std::vector<RetrievedPose> retrieved = RetrieveTemplates(bank_, query, options_.retrieval);
  diag.num_retrieval = static_cast<int>(retrieved.size());
  diag.ms_retrieval = MsSince(t0);

  // The frame's scale and metric diameter: the hint, else the median retrieval scale.
  double scale = 1.0;
  if (!options_.metric_scale) {
    if (scale_hint) {
      scale = *scale_hint;
    } else if (!retrieved.empty()) {
      std::vector<double> scales;
      for (size_t k = 0; k < std::min<size_t>(retrieved.size(), 10); ++k) {
        scales.push_back(retrieved[k].cam_from_obj.scale);
      }
      std::nth_element(scales.begin(), scales.begin() + scales.size() / 2, scales.end());
      scale = scales[scales.size() / 2];
    }
  }
  const double diameter = scale * d_o;
  out.metric_diameter_m = diameter;

  GeoCorrMatcher matcher(options_.matcher, points_in_obj_, normals_in_obj_,
                         bank_.point_descriptors());
  matcher.SetFrame(obs, diameter, memory);
  matcher.SetMemorySlots(slot_of_point_);

  // H_2D3D and H_3D3D on descriptor matches.
  t0 = Clock::now();
  struct Proposal {
    Sim3d cam_from_obj;
    CandidateSource source;
    double score;
    double inlier_ratio;
  };
  std::vector<Proposal> geometric;
  const DescriptorMatches matches = MatchDescriptors(matcher.Affinity(), options_.match_ratio);
  diag.descriptor_matches = static_cast<int>(matches.point.size());
  // The two RANSACs are independent (own seeded generators): with two or more workers they run
  // side by side; the pool order (PnP first) does not depend on it.
  std::optional<Proposal> from_pnp, from_sim3;
  auto run_pnp = [&] {
    std::vector<Vec3> x;
    std::vector<Vec2> u;
    for (size_t k = 0; k < matches.point.size(); ++k) {
      x.push_back(points_in_obj_[matches.point[k]]);
      u.push_back(obs.pixels[matches.sample[k]]);
    }
    Rng pnp_rng(options_.seed, static_cast<uint64_t>(frame.frame_index), "pnp-ransac");
    const PnpReport pnp = SolvePnpRansac(x, u, obs.camera, scale, options_.pnp, pnp_rng);
    if (pnp.success && pnp.cam_from_obj.AllFinite()) {
      from_pnp = Proposal{pnp.cam_from_obj, CandidateSource::kPnp, pnp.inlier_ratio, pnp.inlier_ratio};
      diag.pnp_inliers = pnp.num_inliers;
    }
  };
  auto run_sim3 = [&] {
    if (!has_points) return;
    std::vector<Vec3> x, p;
    std::vector<double> w;
    for (size_t k = 0; k < matches.point.size(); ++k) {
      const int j = matches.sample[k];
      if (!obs.valid[j]) continue;
      x.push_back(points_in_obj_[matches.point[k]]);
      p.push_back(obs.points_in_cam[j]);
      w.push_back(std::max(1e-3, matches.similarity[k]));
    }
    Sim3RansacOptions sim3 = options_.sim3;
    sim3.estimate_scale = estimate_scale;
    Rng sim_rng(options_.seed, static_cast<uint64_t>(frame.frame_index), "sim3-ransac");
    if (x.size() < 3) return;
    const Sim3RansacReport report = EstimateSim3Ransac(x, p, w, sim3, sim_rng);
    if (report.success && report.tgt_from_src.AllFinite() && report.tgt_from_src.scale > 0) {
      from_sim3 = Proposal{report.tgt_from_src, CandidateSource::kSim3, report.inlier_ratio,
                           report.inlier_ratio};
      diag.sim3_inliers = report.num_inliers;
    }
  };
  if (options_.num_threads >= 2 && has_points) {
    std::thread pnp_thread(run_pnp);
    run_sim3();
    pnp_thread.join();
  } else {
    run_pnp();
    run_sim3();
  }
  if (from_pnp) {
    geometric.push_back(*from_pnp);
    diag.num_pnp = 1;
  }
  if (from_sim3) {
    geometric.push_back(*from_sim3);
    diag.num_sim3 = 1;
  }
  diag.ms_geometric = MsSince(t0);

  // Pool: propagated and geometric proposals are few and kept; retrieval fills the rest after
  // NMS in Sim(3) (geodesic rotation plus translation / d).
  std::vector<Proposal> pool;
  for (const Sim3d& p : propagated) {
    if (p.AllFinite()) pool.push_back({p, CandidateSource::kPropagated, 1.0, 0.0});
  }
  diag.num_propagated = static_cast<int>(pool.size());
  for (const Proposal& g : geometric) pool.push_back(g);
  {
    std::vector<Sim3d> poses;
    std::vector<double> scores;
    for (const RetrievedPose& r : retrieved) {
      poses.push_back(r.cam_from_obj);
      scores.push_back(r.score);
    }
    const std::vector<int> kept =
        NonMaxSuppressPoses(poses, scores, options_.nms_rotation_rad, options_.nms_translation_rel,
                            diameter, static_cast<int>(poses.size()));
    for (const int k : kept) pool.push_back({poses[k], CandidateSource::kRetrieval, scores[k], 0.0});
  }
  // NMS across the whole pool, priority: propagated, geometric, then retrieval order.
  {
    std::vector<Sim3d> poses;
    std::vector<double> priority;
    for (size_t k = 0; k < pool.size(); ++k) {
      poses.push_back(pool[k].cam_from_obj);
      priority.push_back(-static_cast<double>(k));
    }
    const std::vector<int> kept =
        NonMaxSuppressPoses(poses, priority, options_.nms_rotation_rad, options_.nms_translation_rel,
                            diameter, options_.top_k);
    std::vector<Proposal> top;
    for (const int k : kept) top.push_back(pool[k]);
    pool = std::move(top);
  }
  diag.num_after_nms = static_cast<int>(pool.size());

  // GeoCorr-Matcher and FGH-Solver per parent; emission on parents and descendants.
  EmissionScorer scorer(options_.emission, render_mesh_, render_mesh_closed_);
  scorer.SetFrame(frame, obs, diameter);
  FghSolverOptions solver_options = options_.solver;
  solver_options.estimate_scale = estimate_scale;

  struct Row {
    PoseCandidate candidate;
    CandidateResiduals residuals;
    SoftCorrespondences corr;
    int rank = 0;
    bool descendant = false;
    double energy = 0;
  };
  // Parents are independent: each worker takes ranks w, w + n, ... and writes only its own
  // slots, so the rows (assembled in rank order below) do not depend on the thread count.
  struct ParentResult {
    std::vector<Row> rows;  // the parent, then its validated descendants
    bool proj = false, sim = false;
    double ms_match = 0, ms_solve = 0, ms_emit = 0;
  };
  std::vector<ParentResult> results(pool.size());
  auto process_parent = [&](size_t rank) {
    const Proposal& parent = pool[rank];
    ParentResult& result = results[rank];
    auto t_match = Clock::now();
    SoftCorrespondences corr = matcher.Match(parent.cam_from_obj);
    result.ms_match += MsSince(t_match);
    auto t_solve = Clock::now();
    const FghSolveResult solved =
        SolveFgh(corr, points_in_obj_, obs.camera, parent.cam_from_obj, diameter, solver_options);
    result.ms_solve += MsSince(t_solve);

    auto add_row = [&](const Sim3d& pose, CandidateSource source, bool descendant, double energy) {
      Row row;
      row.candidate.cam_from_obj = pose;
      row.candidate.world_from_obj = obs.world_from_cam * pose;
      row.candidate.source = source;
      row.candidate.proposal_score = parent.score;
      row.candidate.evidence[kEvRansacInlierRatio] = parent.inlier_ratio;
      row.candidate.parent = -1;
      row.rank = static_cast<int>(rank);
      row.descendant = descendant;
      row.energy = energy;
      auto t_emit = Clock::now();
      // A descendant keeps its parent's correspondences (its evidence row and memory tokens):
      // re-matching every descendant costs a third of the matching time for little change.
      row.corr = corr;
      row.residuals = scorer.Score(pose, row.corr.match_mass);
      result.ms_emit += MsSince(t_emit);
      result.rows.push_back(std::move(row));
    };
    add_row(parent.cam_from_obj, parent.source, false, 0.0);
    if (solved.proj) {
      result.proj = true;
      add_row(solved.proj->cam_from_obj, CandidateSource::kSolverProj, true, solved.proj->energy);
    }
    if (solved.sim) {
      result.sim = true;
      add_row(solved.sim->cam_from_obj, CandidateSource::kSolverSim, true, solved.sim->energy);
    }
  };
  const int workers =
      std::clamp(options_.num_threads, 1, std::max(1, static_cast<int>(pool.size())));
  if (workers == 1) {
    for (size_t rank = 0; rank < pool.size(); ++rank) process_parent(rank);
  } else {
    std::vector<std::thread> threads;
    for (int w = 0; w < workers; ++w) {
      threads.emplace_back([&, w] {
        for (size_t rank = w; rank < pool.size(); rank += workers) process_parent(rank);
      });
    }
    for (std::thread& t : threads) t.join();
  }
  std::vector<Row> rows;
  rows.reserve(pool.size() * 3);
  double ms_match = 0, ms_solve = 0, ms_emit = 0;
  for (ParentResult& result : results) {
    diag.num_proj_solved += result.proj ? 1 : 0;
    diag.num_sim_solved += result.sim ? 1 : 0;
    ms_match += result.ms_match;
    ms_solve += result.ms_solve;
    ms_emit += result.ms_emit;
    for (Row& row : result.rows) rows.push_back(std::move(row));
  }
  diag.ms_matching = ms_match;
  diag.ms_solving = ms_solve;
  diag.ms_emission = ms_emit;
  if (rows.empty()) return out;

  // Rank-grouped dedup (paper A.1): per stored rank keep the validated solver descendant over
  // its parent; between two descendants the one with the larger fused score.
  std::vector<CandidateResiduals> all_residuals;
  for (const Row& r : rows) all_residuals.push_back(r.residuals);
  const std::vector<double> fused_all = scorer.Combine(all_residuals);
  std::vector<int> chosen;
  for (size_t k = 0; k < rows.size();) {
    size_t end = k;
    while (end < rows.size() && rows[end].rank == rows[k].rank) ++end;
    int pick = static_cast<int>(k);
    bool pick_desc = false;
    for (size_t m = k; m < end; ++m) {
      const bool better = rows[m].descendant && (!pick_desc || fused_all[m] > fused_all[pick]);
      if (better) {
        pick = static_cast<int>(m);
        pick_desc = true;
      }
    }
    chosen.push_back(pick);
    k = end;
  }

  // Refinement of the leading rows: the matcher re-centred on the solved pose and the solver
  // again, `refine_iterations` times (the one-shot FGH pass leaves a few degrees when the
  // parent was far). A refined pose replaces the row only when its emission residuals are not
  // worse (mask F1, and depth where used).
  auto t_refine = Clock::now();
  {
    std::vector<CandidateResiduals> chosen_residuals;
    for (const int c : chosen) chosen_residuals.push_back(rows[c].residuals);
    const std::vector<double> first = scorer.Combine(chosen_residuals);
    std::vector<int> order(chosen.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return first[a] > first[b]; });
    const size_t num_refined = std::min<size_t>(order.size(), options_.refine_top);
    auto refine_row = [&](size_t n) {
      Row& row = rows[chosen[order[n]]];
      Sim3d pose = row.candidate.cam_from_obj;
      bool moved = false;
      for (int it = 0; it < options_.refine_iterations; ++it) {
        const SoftCorrespondences corr = matcher.Match(pose);
        const FghSolveResult solved =
            SolveFgh(corr, points_in_obj_, obs.camera, pose, diameter, solver_options);
        const std::optional<SolvedCandidate>& next = solved.sim ? solved.sim : solved.proj;
        if (!next) break;
        pose = next->cam_from_obj;
        moved = true;
      }
      if (!moved) return;
      SoftCorrespondences corr = matcher.Match(pose);
      const CandidateResiduals refined = scorer.Score(pose, corr.match_mass);
      const bool better = refined.mask_f1 >= row.residuals.mask_f1 - 1e-3 &&
                          (!refined.depth_used ||
                           refined.depth_residual <= row.residuals.depth_residual + 1e-4);
      if (!better) return;
      row.candidate.cam_from_obj = pose;
      row.candidate.world_from_obj = obs.world_from_cam * pose;
      row.residuals = refined;
      row.corr = std::move(corr);
    };
    if (workers == 1) {
      for (size_t n = 0; n < num_refined; ++n) refine_row(n);
    } else {
      std::vector<std::thread> threads;
      for (int w = 0; w < workers; ++w) {
        threads.emplace_back([&, w] {
          for (size_t n = w; n < num_refined; n += workers) refine_row(n);
        });
      }
      for (std::thread& t : threads) t.join();
    }
  }
  diag.ms_refine = MsSince(t_refine);

  std::vector<CandidateResiduals> kept_residuals;
  for (const int c : chosen) kept_residuals.push_back(rows[c].residuals);
  const std::vector<double> emission = scorer.Combine(kept_residuals);
  const int k_kept = static_cast<int>(chosen.size());
  diag.retained_k = k_kept;

  double best_residual = std::numeric_limits<double>::infinity();
  for (int h = 0; h < k_kept; ++h) {
    Row& row = rows[chosen[h]];
    PoseCandidate& c = row.candidate;
    c.emission = emission[h];
    // A descendant records the pool rank of its parent (the parent row itself is not retained).
    c.parent = row.descendant ? row.rank : -1;
    EvidenceRow& a = c.evidence;
    a[kEvFused] = emission[h];
    a[kEvCanonical] = c.proposal_score;
    a[kEvNative] = row.residuals.overlap_fraction;
    a[kEvProposal] = c.source == CandidateSource::kPropagated ? 1.0 : 0.0;
    a[kEvDescriptorSim] = row.corr.mean_similarity;
    a[kEvMaskF1] = row.residuals.mask_f1;
    a[kEvDepthResidual] = row.residuals.depth_residual;
    a[kEvCentreDisplacement] = row.residuals.centre_px / 1000.0;
    a[kEvSolverEnergy] = row.energy;
    a[kEvMatchMass] = row.corr.match_mass;
    a[kEvMatchEntropy] = row.corr.match_entropy;
    a[kEvObservability] = row.residuals.visible_ratio;
    const int parent_row = [&] {
      for (int m = chosen[h]; m >= 0; --m) {
        if (rows[m].rank == row.rank && !rows[m].descendant) return m;
      }
      return chosen[h];
    }();
    a[kEvHeldOutImprovement] = fused_all[chosen[h]] - fused_all[parent_row];
    a[kEvRank] = static_cast<double>(h) / k_kept;
    for (double& v : a) v = Finite(v);
    c.chart = PoseChart(c.cam_from_obj, d_o);
    if (row.descendant) best_residual = std::min(best_residual, row.energy);
    out.candidates.push_back(c);
    out.residuals.push_back(row.residuals);
    out.correspondences.push_back(row.corr);
  }
  out.best = static_cast<int>(std::max_element(emission.begin(), emission.end()) - emission.begin());
  out.confidence = EmissionConfidence(out.residuals[out.best]);

  // Diagnostics of the selected row (paper Table 2).
  const Row& selected = rows[chosen[out.best]];
  diag.selected_residual_rel = selected.descendant ? selected.energy : 0.0;
  diag.best_residual_rel = std::isfinite(best_residual) ? best_residual : 0.0;
  {
    const SoftCorrespondences& corr = selected.corr;
    double w_total = 0, w_in = 0, w_res = 0, res_sum = 0;
    for (size_t k = 0; k < corr.size(); ++k) {
      if (!corr.has_point[k]) continue;
      const double r =
          (selected.candidate.cam_from_obj * points_in_obj_[corr.point_index[k]] - corr.p_bar_in_cam[k])
              .norm() / diameter;
      w_total += corr.row_mass[k];
      if (r < 0.1) w_in += corr.row_mass[k];
      res_sum += corr.row_mass[k] * r;
      w_res += corr.row_mass[k];
    }
    diag.inlier_at_01d = w_total > 0 ? w_in / w_total : 0.0;
    diag.residual_3d_rel = w_res > 0 ? res_sum / w_res : 0.0;
    diag.duplicate_assignment_rate =
        corr.size() > 0 ? static_cast<double>(corr.num_duplicate_assignments) / corr.size() : 0.0;
  }
  return out;
}

}  // namespace grcpose
