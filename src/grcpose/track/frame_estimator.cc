#include "grcpose/track/frame_estimator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <type_traits>

#include "grcpose/core/parallel.h"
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
  if (max_emission_faces < 100) return "max_emission_faces must be >= 100";
  if (num_threads < 1) return "num_threads must be >= 1";
  if (refine_modes < 0 || refine_modes_predicted < 0)
    return "refine_modes and refine_modes_predicted must be >= 0";
  if (std::string e = mode_refine.Validate(); !e.empty()) return "mode_refine: " + e;
  if (std::string e = mode_views.Validate(); !e.empty()) return "mode_views: " + e;
  if (refine_top < 0 || refine_iterations < 0)
    return "refine_top and refine_iterations must be >= 0";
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
  // A textured mesh keeps its texture: baked into the vertex colours of a few thousand faces,
  // its detail would be lost to the colour term.
  emission_mesh_ = object.mesh.HasTexture()
                       ? render_mesh_
                       : SimplifyForRendering(object.mesh, options.max_emission_faces);
  emission_mesh_closed_ = IsClosedOutwardSurface(emission_mesh_);
  normals_in_obj_ = object.samples.normals;
  if (options.mode_refine_views && !emission_mesh_.faces.empty()) {
    SparseViewpointOptions views = options.mode_views;
    views.closed_surface = emission_mesh_closed_;
    views.max_contour_points = options.mode_refine.max_contour_points;
    views.max_surface_points = options.mode_refine.max_surface_points;
    mode_views_ = std::make_shared<const SparseViewpointModel>(emission_mesh_, views);
  }
}

namespace {

// One member of the candidate pool (a parent of the matcher + solver stage).
struct Proposal {
  Sim3d cam_from_obj;
  CandidateSource source;
  double score;
  double inlier_ratio;
};

// A scored pool member or one of its solver descendants.
struct Row {
  PoseCandidate candidate;
  CandidateResiduals residuals;
  SoftCorrespondences corr;
  int rank = 0;  // pool rank of the parent
  bool descendant = false;
  double energy = 0;
};

// What every stage after retrieval reads of the frame.
struct FrameContext {
  const FrameEstimatorOptions& options;
  const FrameInput& frame;
  const Mesh& render_mesh;
  bool render_mesh_closed = false;
  const SparseViewpointModel* mode_views = nullptr;
  const std::vector<Vec3>& points_in_obj;
  const Observation& obs;
  const GeoCorrMatcher& matcher;
  const EmissionScorer& scorer;
  FghSolverOptions solver;  // options.solver with this frame's estimate_scale
  double object_diameter_m = 0;
  double diameter_m = 0;  // s * d_o of this frame
  bool has_points = false;
  bool estimate_scale = false;
  int frame_index = 0;
};

// Runs `stage` and adds its wall time to `ms`.
template <class Stage>
auto Timed(double& ms, Stage&& stage) {
  const auto t0 = Clock::now();
  if constexpr (std::is_void_v<decltype(stage())>) {
    stage();
    ms += MsSince(t0);
  } else {
    auto result = stage();
    ms += MsSince(t0);
    return result;
  }
}

// The frame's scale: the hint, else the median scale of the leading retrieved poses (1 with a
// metric mesh).
double FrameScale(const FrameEstimatorOptions& options, const std::vector<RetrievedPose>& retrieved,
                  std::optional<double> scale_hint) {
  double scale = 1.0;
  if (!options.metric_scale) {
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
  return scale;
}

// H_2D3D: PnP RANSAC on the descriptor matches (own seeded generator).
std::optional<Proposal> ProposePnp(const FrameContext& ctx, const DescriptorMatches& matches,
                                   double scale, FrameDiagnostics& diag) {
  std::vector<Vec3> x;
  std::vector<Vec2> u;
  for (size_t k = 0; k < matches.point.size(); ++k) {
    x.push_back(ctx.points_in_obj[matches.point[k]]);
    u.push_back(ctx.obs.pixels[matches.sample[k]]);
  }
  Rng pnp_rng(ctx.options.seed, static_cast<uint64_t>(ctx.frame_index), "pnp-ransac");
  const PnpReport pnp = SolvePnpRansac(x, u, ctx.obs.camera, scale, ctx.options.pnp, pnp_rng);
  if (!pnp.success || !pnp.cam_from_obj.AllFinite()) return std::nullopt;
  diag.pnp_inliers = pnp.num_inliers;
  return Proposal{pnp.cam_from_obj, CandidateSource::kPnp, pnp.inlier_ratio, pnp.inlier_ratio};
}

// H_3D3D: Sim(3) RANSAC on the matches that have a scene point (own seeded generator).
std::optional<Proposal> ProposeSim3(const FrameContext& ctx, const DescriptorMatches& matches,
                                    FrameDiagnostics& diag) {
  if (!ctx.has_points) return std::nullopt;
  std::vector<Vec3> x, p;
  std::vector<double> w;
  for (size_t k = 0; k < matches.point.size(); ++k) {
    const int j = matches.sample[k];
    if (!ctx.obs.valid[j]) continue;
    x.push_back(ctx.points_in_obj[matches.point[k]]);
    p.push_back(ctx.obs.points_in_cam[j]);
    w.push_back(std::max(1e-3, matches.similarity[k]));
  }
  Sim3RansacOptions sim3 = ctx.options.sim3;
  sim3.estimate_scale = ctx.estimate_scale;
  Rng sim_rng(ctx.options.seed, static_cast<uint64_t>(ctx.frame_index), "sim3-ransac");
  if (x.size() < 3) return std::nullopt;
  const Sim3RansacReport report = EstimateSim3Ransac(x, p, w, sim3, sim_rng);
  if (!report.success || !report.tgt_from_src.AllFinite() || !(report.tgt_from_src.scale > 0)) {
    return std::nullopt;
  }
  diag.sim3_inliers = report.num_inliers;
  return Proposal{report.tgt_from_src, CandidateSource::kSim3, report.inlier_ratio,
                  report.inlier_ratio};
}

// H_2D3D and H_3D3D on descriptor matches, PnP first. The two RANSACs are independent: with
// two or more workers they run side by side.
std::vector<Proposal> ProposeGeometric(const FrameContext& ctx, double scale,
                                       FrameDiagnostics& diag) {
  const DescriptorMatches matches =
      MatchDescriptors(ctx.matcher.Affinity(), ctx.options.match_ratio);
  diag.descriptor_matches = static_cast<int>(matches.point.size());
  std::optional<Proposal> from_pnp, from_sim3;
  ParallelFor(ctx.has_points ? 2 : 1, ctx.options.num_threads, [&](int i) {
    if (i == 0) {
      from_pnp = ProposePnp(ctx, matches, scale, diag);
    } else {
      from_sim3 = ProposeSim3(ctx, matches, diag);
    }
  });
  std::vector<Proposal> geometric;
  if (from_pnp) {
    geometric.push_back(*from_pnp);
    diag.num_pnp = 1;
  }
  if (from_sim3) {
    geometric.push_back(*from_sim3);
    diag.num_sim3 = 1;
  }
  return geometric;
}

// Pool: propagated and geometric proposals are few and kept; retrieval fills the rest after
// NMS in Sim(3) (geodesic rotation plus translation / d). Then NMS across the whole pool,
// priority: propagated, geometric, then retrieval order; at most top_k are kept.
std::vector<Proposal> BuildPool(const FrameContext& ctx, const std::vector<Sim3d>& propagated,
                                const std::vector<Proposal>& geometric,
                                const std::vector<RetrievedPose>& retrieved,
                                FrameDiagnostics& diag) {
  const FrameEstimatorOptions& options = ctx.options;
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
        NonMaxSuppressPoses(poses, scores, options.nms_rotation_rad, options.nms_translation_rel,
                            ctx.diameter_m, static_cast<int>(poses.size()));
    for (const int k : kept)
      pool.push_back({poses[k], CandidateSource::kRetrieval, scores[k], 0.0});
  }
  std::vector<Sim3d> poses;
  std::vector<double> priority;
  for (size_t k = 0; k < pool.size(); ++k) {
    poses.push_back(pool[k].cam_from_obj);
    priority.push_back(-static_cast<double>(k));
  }
  const std::vector<int> kept =
      NonMaxSuppressPoses(poses, priority, options.nms_rotation_rad, options.nms_translation_rel,
                          ctx.diameter_m, options.top_k);
  std::vector<Proposal> top;
  for (const int k : kept) top.push_back(pool[k]);
  diag.num_after_nms = static_cast<int>(top.size());
  return top;
}

// One parent's rows: the parent, then its validated descendants, with the stage times.
struct ParentRows {
  std::vector<Row> rows;
  bool proj = false, sim = false;
  double ms_match = 0, ms_solve = 0, ms_emit = 0;
};

ParentRows ScoreParent(const FrameContext& ctx, const Proposal& parent, int rank) {
  ParentRows result;
  auto t_match = Clock::now();
  SoftCorrespondences corr = ctx.matcher.Match(parent.cam_from_obj);
  result.ms_match += MsSince(t_match);
  auto t_solve = Clock::now();
  const FghSolveResult solved = SolveFgh(corr, ctx.points_in_obj, ctx.obs.camera,
                                         parent.cam_from_obj, ctx.diameter_m, ctx.solver);
  result.ms_solve += MsSince(t_solve);

  auto add_row = [&](const Sim3d& pose, CandidateSource source, bool descendant, double energy) {
    Row row;
    row.candidate.cam_from_obj = pose;
    row.candidate.world_from_obj = ctx.obs.world_from_cam * pose;
    row.candidate.source = source;
    row.candidate.proposal_score = parent.score;
    row.candidate.evidence[kEvRansacInlierRatio] = parent.inlier_ratio;
    row.candidate.parent = -1;
    row.rank = rank;
    row.descendant = descendant;
    row.energy = energy;
    auto t_emit = Clock::now();
    // A descendant keeps its parent's correspondences (its evidence row and memory tokens):
    // re-matching every descendant costs a third of the matching time for little change.
    row.corr = corr;
    row.residuals = ctx.scorer.Score(pose, row.corr.match_mass);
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
  return result;
}

// GeoCorr-Matcher and FGH-Solver per parent; emission on parents and descendants. Parents are
// independent and each writes only its own slot, so the rows (in rank order) do not depend on
// the thread count. Matching, solving and emission times are summed over workers.
std::vector<Row> ScoreParents(const FrameContext& ctx, const std::vector<Proposal>& pool,
                              FrameDiagnostics& diag) {
  std::vector<ParentRows> results(pool.size());
  ParallelFor(static_cast<int>(pool.size()), ctx.options.num_threads,
              [&](int rank) { results[rank] = ScoreParent(ctx, pool[rank], rank); });
  std::vector<Row> rows;
  rows.reserve(pool.size() * 3);
  double ms_match = 0, ms_solve = 0, ms_emit = 0;
  for (ParentRows& result : results) {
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
  return rows;
}

// Rank-grouped dedup (paper A.1): per stored rank the validated solver descendant is kept over
// its parent; between two descendants the one with the larger fused score.
struct RankDedup {
  std::vector<double> fused_all;  // EmissionScorer::Combine over every row
  std::vector<int> chosen;        // one row index per rank, in rank order
};

RankDedup DedupByRank(const FrameContext& ctx, const std::vector<Row>& rows) {
  RankDedup out;
  std::vector<CandidateResiduals> all_residuals;
  for (const Row& r : rows) all_residuals.push_back(r.residuals);
  out.fused_all = ctx.scorer.Combine(all_residuals);
  const std::vector<double>& fused_all = out.fused_all;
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
    out.chosen.push_back(pick);
    k = end;
  }
  return out;
}

// The matcher re-centred on the row's pose and the solver again, `refine_iterations` times;
// the refined pose replaces the row only when its emission residuals are not worse (mask F1,
// and depth where used).
void RefineRow(const FrameContext& ctx, Row& row) {
  Sim3d pose = row.candidate.cam_from_obj;
  bool moved = false;
  for (int it = 0; it < ctx.options.refine_iterations; ++it) {
    const SoftCorrespondences corr = ctx.matcher.Match(pose, /*with_tokens=*/false);
    const FghSolveResult solved =
        SolveFgh(corr, ctx.points_in_obj, ctx.obs.camera, pose, ctx.diameter_m, ctx.solver);
    const std::optional<SolvedCandidate>& next = solved.sim ? solved.sim : solved.proj;
    if (!next) break;
    pose = next->cam_from_obj;
    moved = true;
  }
  if (!moved) return;
  SoftCorrespondences corr = ctx.matcher.Match(pose);
  const CandidateResiduals refined = ctx.scorer.Score(pose, corr.match_mass);
  const bool better =
      refined.mask_f1 >= row.residuals.mask_f1 - 1e-3 &&
      (!refined.depth_used || refined.depth_residual <= row.residuals.depth_residual + 1e-4);
  if (!better) return;
  row.candidate.cam_from_obj = pose;
  row.candidate.world_from_obj = ctx.obs.world_from_cam * pose;
  row.residuals = refined;
  row.corr = std::move(corr);
}

// Refinement of the `refine_top` chosen rows of highest fused score (the one-shot FGH pass
// leaves a few degrees when the parent was far). Each row is refined on its own.
void RefineLeading(const FrameContext& ctx, const std::vector<int>& chosen,
                   std::vector<Row>& rows) {
  std::vector<CandidateResiduals> chosen_residuals;
  for (const int c : chosen) chosen_residuals.push_back(rows[c].residuals);
  const std::vector<double> first = ctx.scorer.Combine(chosen_residuals);
  std::vector<int> order(chosen.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return first[a] > first[b]; });
  const int num_refined = static_cast<int>(std::min<size_t>(order.size(), ctx.options.refine_top));
  ParallelFor(num_refined, ctx.options.num_threads,
              [&](int n) { RefineRow(ctx, rows[chosen[order[n]]]); });
}

// Dense refinement of the rows of the leading distinct poses (fused score over the chosen rows,
// NMS radius) against the frame's mask, measured depth and colour, each scored again; a row takes
// its refined pose when the refinement's accept rule kept it. Rows are refined independently
// (any thread count).
void RefineModes(const FrameContext& ctx, int num_modes, const std::vector<int>& chosen,
                 std::vector<Row>& rows, FrameDiagnostics& diag) {
  // Measured depth, or none (RGB only: silhouette and colour); proxy depth is not measured depth
  // and its lane is not refined.
  const bool measured = ctx.frame.depth_kind == DepthKind::kMeasured && !ctx.frame.depth.empty();
  if (!measured &&
      (!ctx.options.refine_modes_without_depth || ctx.obs.depth_kind != DepthKind::kNone))
    return;
  std::vector<CandidateResiduals> residuals;
  std::vector<Sim3d> poses;
  for (const int c : chosen) {
    residuals.push_back(rows[c].residuals);
    poses.push_back(rows[c].candidate.cam_from_obj);
  }
  std::vector<int> modes =
      NonMaxSuppressPoses(poses, ctx.scorer.Combine(residuals), ctx.options.nms_rotation_rad,
                          ctx.options.nms_translation_rel, ctx.diameter_m, num_modes);
  // H_prop's leading pose (pool rank 0: the tracker's MAP moved by dG) is refined too, so that
  // the filter weighs the track's own hypothesis against the frame's modes on equal terms.
  if (ctx.options.refine_prior_mode && diag.num_propagated > 0 && !chosen.empty() &&
      rows[chosen[0]].rank == 0 && std::find(modes.begin(), modes.end(), 0) == modes.end()) {
    modes.push_back(0);
  }
  RefineInput in;
  in.camera = ctx.frame.camera;
  in.mask = ctx.obs.mask;
  in.occluded = ctx.frame.occluded;
  if (measured) in.depth = ctx.frame.depth;
  in.bgr = ctx.frame.bgr;
  in.mesh = &ctx.render_mesh;
  in.views = ctx.mode_views;
  RefineOptions ro = ctx.options.mode_refine;
  ro.estimate_scale = ctx.estimate_scale;
  ro.closed_surface = ctx.render_mesh_closed;
  // The mask's SDF and the chromaticity are prepared once over the modes' regions together.
  std::vector<Sim3d> starts;
  for (const int m : modes) starts.push_back(rows[chosen[m]].candidate.cam_from_obj);
  const PreparedRefineFrame prepared = PrepareRefineFrame(in, starts);
  std::vector<char> accepted(modes.size(), 0);
  ParallelFor(static_cast<int>(modes.size()), ctx.options.num_threads, [&](int i) {
    Row& row = rows[chosen[modes[i]]];
    const RefineResult r = RefinePose(in, row.candidate.cam_from_obj, ro, prepared);
    if (!r.accepted || !r.cam_from_obj.AllFinite()) return;
    row.candidate.cam_from_obj = r.cam_from_obj;
    row.candidate.world_from_obj = ctx.obs.world_from_cam * r.cam_from_obj;
    row.residuals = ctx.scorer.Score(r.cam_from_obj, row.corr.match_mass);
    accepted[i] = 1;
  });
  diag.modes_refined = static_cast<int>(modes.size());
  diag.modes_accepted = static_cast<int>(std::count(accepted.begin(), accepted.end(), 1));
}

// The 17-d evidence row a_{t,h} of a retained row (h of k_kept, with emission e_t(h)).
void FillEvidenceRow(const Row& row, int h, int k_kept, double emission,
                     double held_out_improvement, PoseCandidate& c) {
  EvidenceRow& a = c.evidence;
  a[kEvFused] = emission;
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
  a[kEvHeldOutImprovement] = held_out_improvement;
  a[kEvRank] = static_cast<double>(h) / k_kept;
  for (double& v : a) v = Finite(v);
}

// The retained rows with emission e_t(h), evidence rows and charts chi, the argmax emission
// row and its confidence. Returns the smallest solver residual among retained descendants.
double FillEvidence(const FrameContext& ctx, std::vector<Row>& rows, const RankDedup& dedup,
                    FrameEstimate& out) {
  const std::vector<int>& chosen = dedup.chosen;
  std::vector<CandidateResiduals> kept_residuals;
  for (const int c : chosen) kept_residuals.push_back(rows[c].residuals);
  const std::vector<double> emission = ctx.scorer.Combine(kept_residuals);
  const int k_kept = static_cast<int>(chosen.size());
  out.diagnostics.retained_k = k_kept;

  double best_residual = std::numeric_limits<double>::infinity();
  for (int h = 0; h < k_kept; ++h) {
    Row& row = rows[chosen[h]];
    PoseCandidate& c = row.candidate;
    c.emission = emission[h];
    // A descendant records the pool rank of its parent (the parent row itself is not retained).
    c.parent = row.descendant ? row.rank : -1;
    const int parent_row = [&] {
      for (int m = chosen[h]; m >= 0; --m) {
        if (rows[m].rank == row.rank && !rows[m].descendant) return m;
      }
      return chosen[h];
    }();
    FillEvidenceRow(row, h, k_kept, emission[h],
                    dedup.fused_all[chosen[h]] - dedup.fused_all[parent_row], c);
    c.chart = PoseChart(c.cam_from_obj, ctx.object_diameter_m);
    if (row.descendant) best_residual = std::min(best_residual, row.energy);
    out.candidates.push_back(c);
    out.residuals.push_back(row.residuals);
    out.correspondences.push_back(row.corr);
  }
  out.best =
      static_cast<int>(std::max_element(emission.begin(), emission.end()) - emission.begin());
  out.confidence = EmissionConfidence(out.residuals[out.best]);
  return best_residual;
}

// Diagnostics of the selected row (paper Table 2).
void DiagnoseSelected(const FrameContext& ctx, const Row& selected, double best_residual,
                      FrameDiagnostics& diag) {
  diag.selected_residual_rel = selected.descendant ? selected.energy : 0.0;
  diag.best_residual_rel = std::isfinite(best_residual) ? best_residual : 0.0;
  const SoftCorrespondences& corr = selected.corr;
  double w_total = 0, w_in = 0, w_res = 0, res_sum = 0;
  for (size_t k = 0; k < corr.size(); ++k) {
    if (!corr.has_point[k]) continue;
    const double r = (selected.candidate.cam_from_obj * ctx.points_in_obj[corr.point_index[k]] -
                      corr.p_bar_in_cam[k])
                         .norm() /
                     ctx.diameter_m;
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

}  // namespace

// Algorithm 1 lines 4-10 as stages: observe, retrieve (H_retr), propose geometrically (H_2D3D,
// H_3D3D), build the pool with H_prop (NMS, top K), score every parent (matcher, solver,
// emission), dedup by rank, refine the leading rows, fill e_t(h), a_{t,h} and chi_{t,h}.
FrameEstimate FrameEstimator::Estimate(const FrameInput& frame, const DenseDescriptors& descriptors,
                                       const std::vector<Sim3d>& propagated,
                                       std::optional<double> scale_hint,
                                       const Eigen::MatrixXf& memory, PoolKind pool_kind,
                                       MaskTrust mask_trust) const {
  FrameEstimate out;
  FrameDiagnostics& diag = out.diagnostics;
  Rng rng(options_.seed, static_cast<uint64_t>(frame.frame_index), "frame-estimator");
  const Observation obs = Timed(diag.ms_observation, [&] {
    return BuildObservation(frame, descriptors, options_.observation, rng);
  });
  out.visible = obs.visible;
  if (!obs.visible) {
    out.metric_diameter_m = object_.diameter_m * scale_hint.value_or(1.0);
    return out;
  }
  const bool has_points = obs.HasScenePoints();
  const bool estimate_scale = !options_.metric_scale && has_points;
  const bool reduced = pool_kind == PoolKind::kReduced && !propagated.empty();
  diag.reduced_pool = reduced;
  const std::vector<RetrievedPose> retrieved = Timed(diag.ms_retrieval, [&] {
    if (reduced) return std::vector<RetrievedPose>{};
    RetrievalQuery query{obs.mask, descriptors, obs.camera, obs.median_depth_m};
    query.object_scale = options_.metric_scale ? 1.0 : scale_hint.value_or(1.0);
    query.estimate_scale_from_depth = estimate_scale;
    return RetrieveTemplates(bank_, query, options_.retrieval);
  });
  diag.num_retrieval = static_cast<int>(retrieved.size());
  // A reduced pool without a scale hint takes the leading propagated candidate's scale.
  const double scale = reduced && !options_.metric_scale && !scale_hint
                           ? propagated.front().scale
                           : FrameScale(options_, retrieved, scale_hint);
  const double diameter = scale * object_.diameter_m;
  out.metric_diameter_m = diameter;

  GeoCorrMatcher matcher(options_.matcher, points_in_obj_, normals_in_obj_,
                         bank_.point_descriptors());
  EmissionScorer scorer(options_.emission, emission_mesh_, emission_mesh_closed_);
  Timed(diag.ms_frame_setup, [&] {
    matcher.SetFrame(obs, diameter, memory);
    matcher.SetMemorySlots(slot_of_point_);
    scorer.SetFrame(frame, obs, diameter);
  });
  FrameContext ctx{
      options_, frame,   render_mesh_, render_mesh_closed_, mode_views_.get(), points_in_obj_,
      obs,      matcher, scorer,       options_.solver};
  ctx.solver.estimate_scale = estimate_scale;
  ctx.object_diameter_m = object_.diameter_m;
  ctx.diameter_m = diameter;
  ctx.has_points = has_points;
  ctx.estimate_scale = estimate_scale;
  ctx.frame_index = frame.frame_index;

  const std::vector<Proposal> geometric = Timed(diag.ms_geometric, [&] {
    return reduced ? std::vector<Proposal>{} : ProposeGeometric(ctx, scale, diag);
  });
  const std::vector<Proposal> pool =
      Timed(diag.ms_pool, [&] { return BuildPool(ctx, propagated, geometric, retrieved, diag); });
  std::vector<Row> rows = Timed(diag.ms_parents, [&] { return ScoreParents(ctx, pool, diag); });
  if (rows.empty()) return out;
  const RankDedup dedup = Timed(diag.ms_dedup, [&] { return DedupByRank(ctx, rows); });
  Timed(diag.ms_refine, [&] { RefineLeading(ctx, dedup.chosen, rows); });
  const int num_modes = mask_trust == MaskTrust::kGiven       ? options_.refine_modes
                        : mask_trust == MaskTrust::kPredicted ? options_.refine_modes_predicted
                                                              : 0;
  if (num_modes > 0 && options_.mode_refine.iterations > 0) {
    Timed(diag.ms_refine_modes, [&] { RefineModes(ctx, num_modes, dedup.chosen, rows, diag); });
  }
  Timed(diag.ms_evidence, [&] {
    const double best_residual = FillEvidence(ctx, rows, dedup, out);
    DiagnoseSelected(ctx, rows[dedup.chosen[out.best]], best_residual, diag);
  });
  return out;
}

}  // namespace grcpose
