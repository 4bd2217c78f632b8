#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <optional>
#include <string>
#include <vector>

#include "grcpose/features/retrieval.h"
#include "grcpose/features/template_bank.h"
#include "grcpose/mesh/onboarding.h"
#include "grcpose/refine/refine.h"
#include "grcpose/refine/viewpoint_model.h"
#include "grcpose/solvers/pnp.h"
#include "grcpose/solvers/sim3_ransac.h"
#include "grcpose/track/candidate.h"
#include "grcpose/track/emission.h"
#include "grcpose/track/fgh_solver.h"
#include "grcpose/track/geocorr_matcher.h"
#include "grcpose/track/observation.h"
#include "grcpose/track/pool_schedule.h"

namespace grcpose {

// How far the frame's mask may be trusted: given by the user, predicted by the tracker and found
// reliable, or predicted and not reliable.
enum class MaskTrust { kUntrusted, kPredicted, kGiven };

// Per-frame GRC-Pose (paper §3.2-3.3, Algorithm 1 lines 4-10): candidate pool
// H_retr + H_2D3D + H_3D3D + H_prop -> NMS -> top K -> GeoCorr-Matcher -> FGH-Solver -> emission.
struct FrameEstimatorOptions {
  ObservationOptions observation;
  RetrievalOptions retrieval;
  PnpRansacOptions pnp;
  Sim3RansacOptions sim3;
  MatcherOptions matcher;
  FghSolverOptions solver;
  EmissionOptions emission;
  int top_k = 64;                    // paper: 64 (generated mesh), 128 (metric CAD)
  double nms_rotation_rad = 0.17;    // ~10 degrees
  double nms_translation_rel = 0.1;  // of the diameter
  double match_ratio = 0.98;         // best / second-best cosine for descriptor matches
  // Metric scale: the candidates' scale is fixed to 1 (metric CAD, or the RGB-only lane whose
  // chart already applies the scale prior). Otherwise scale is estimated from scene geometry.
  bool metric_scale = true;
  // Mode refinement and mask prediction render the mesh itself up to this many faces, else an
  // edge-collapsed copy (mesh/simplify.h). With vertex clustering (the simplification this
  // used before), coarse copies cost accuracy: clustered to 1.2k faces, the 22k-face mug of hard
  // seed 11 rendered 10% smaller; metric CAD + depth causal AR on hard seeds 11-14 rose from
  // 73.4 / 72.6 / 78.9 / 76.8 at 1500 faces to 79.4 / 75.0 / 82.8 / 78.5 with the full meshes.
  int max_render_faces = 30000;
  // Emission renders every candidate into a roi_size (64) px crop: there the edge-collapsed
  // copy of this many faces renders the same silhouette to a fraction of a pixel, for about half
  // the time of a 7-15k face mesh. A textured mesh renders the render mesh instead (its texture
  // would be baked into the copy's few vertex colours). 1500 against 3000 (causal AR, synth
  // generated mesh + depth, hard 11-16 and medium 7-8): mean 79.29 -> 79.79, 3.5% less CPU on
  // hard 11; metric CAD + depth hard 11-14: 85.00 -> 85.17.
  int max_emission_faces = 1500;
  // After the first emission, the best `refine_top` rows are refined by `refine_iterations`
  // further matcher + solver passes (0 disables).
  int refine_top = 4;
  int refine_iterations = 2;
  // Dense refinement of the leading modes (refine/refine.h) before emission, with measured
  // depth only: the rows of the `refine_modes` leading distinct poses (NMS radius) are refined
  // against the mask, the depth and colour, and scored again, so that the posterior chooses
  // among precise poses (a mode near the truth but a few degrees off loses to a wrong mode that
  // fits better where it is). 0 = off. Against a mask the tracker predicted (MaskTrust::
  // kPredicted) only `refine_modes_predicted` are: such a mask carries the track's own errors,
  // and each wrong mode refined against it may fit them as well as the right one. Metric CAD +
  // depth, causal AR on synth hard 11-14 with masks on every frame: 4 modes 79.4 / 75.0 / 82.8 /
  // 78.5, 8 modes 79.9 / 77.1 / 82.9 / 80.0 (generated mesh 66.9 / 65.6 / 71.1 -> 69.6 / 65.5 /
  // 72.8); with the first mask only (medium 7 / hard 11), 8 modes on predicted masks cost
  // 94.6 / 49.7 -> 92.9 / 43.6.
  int refine_modes = 8;
  int refine_modes_predicted = 4;
  // RGB only (no depth at all) the modes are refined too, against the silhouette and colour.
  // Off, the lane runs no mode refinement. First measured with 4-8 modes on the vertex-clustered
  // emission mesh (hard 11: causal AR 33.9 -> 35.6 but Motion@50 29.2 -> 22.9, so it was off);
  // with the whole-mesh emission, the unknown-motion transport and the centroid fallback,
  // 8 modes raise causal AR on hard 11 / 13 / 14 37.6 / 41.7 / 37.4 -> 41.2 / 47.0 / 40.5
  // (docs/ARCHITECTURE.md has the rest). Proxy depth is not measured depth: that lane is not
  // refined.
  bool refine_modes_without_depth = true;
  // The row of H_prop's leading pose (the tracker's MAP moved by dG) is refined as one more
  // mode when it is not among them: unrefined, the track's own hypothesis loses to refined
  // wrong modes of about the same fit (the handle-less views of a mug).
  bool refine_prior_mode = true;
  RefineOptions mode_refine;
  // Mode refinement reads its correspondence sets from a sparse viewpoint model of the emission
  // mesh (refine/viewpoint_model.h, `mode_views`, views rendered on first use) instead of
  // rendering the render mesh at each outer iteration. Off: on the generated + depth lane it
  // saved about 2% of the CPU for -0.4 mean AR (79.79 -> 79.38, hard 13 -3.1, medium 8 -1.9).
  bool mode_refine_views = false;
  // Its point budgets follow mode_refine (max_contour_points, max_surface_points) and its
  // closed_surface the emission mesh; num_views and render_px are its own.
  SparseViewpointOptions mode_views;
  // Workers over the pool's parents (matcher, solver, emission); results do not depend on it.
  int num_threads = 1;
  uint64_t seed = 0;
  std::string Validate() const;
};

// Paper Table 2 style diagnostics of one frame.
struct FrameDiagnostics {
  int num_retrieval = 0, num_pnp = 0, num_sim3 = 0, num_propagated = 0;
  int num_after_nms = 0, retained_k = 0, num_proj_solved = 0, num_sim_solved = 0;
  int modes_refined = 0, modes_accepted = 0;  // RefineModes
  int descriptor_matches = 0, pnp_inliers = 0, sim3_inliers = 0;
  double best_residual_rel = 0;      // smallest solver 3D (or reprojection->metric) residual / d
  double selected_residual_rel = 0;  // the selected candidate's residual / d
  double inlier_at_01d = 0;          // selected: weighted fraction of correspondences within 0.1 d
  double duplicate_assignment_rate = 0;
  double residual_3d_rel = 0;  // selected: weighted mean 3D residual / d (depth lanes)
  bool reduced_pool = false;   // the pool was H_prop alone (PoolKind::kReduced)
  // Wall time of each stage of FrameEstimator::Estimate, in order.
  double ms_observation = 0;   // BuildObservation
  double ms_retrieval = 0;     // RetrieveTemplates (H_retr)
  double ms_frame_setup = 0;   // matcher affinity S and emission ROI of the frame
  double ms_geometric = 0;     // ProposeGeometric (H_2D3D, H_3D3D)
  double ms_pool = 0;          // BuildPool (NMS, top K)
  double ms_parents = 0;       // ScoreParents (matcher, solver, emission per parent)
  double ms_dedup = 0;         // DedupByRank
  double ms_refine = 0;        // RefineLeading
  double ms_refine_modes = 0;  // RefineModes
  double ms_evidence = 0;      // FillEvidence and the selected row's diagnostics
  // Inside ScoreParents, summed over its workers (CPU time, not wall time).
  double ms_matching = 0, ms_solving = 0, ms_emission = 0;
};

struct FrameEstimate {
  bool visible = false;
  std::vector<PoseCandidate> candidates;      // retained K rows, in rank order
  std::vector<CandidateResiduals> residuals;  // per retained row
  int best = -1;                              // argmax emission
  double confidence = 0;                      // of the best row, in [0, 1]
  double metric_diameter_m = 0;               // s * d_o used this frame
  // Per retained row: surface-memory tokens of its correspondences (see SoftCorrespondences).
  std::vector<SoftCorrespondences> correspondences;
  FrameDiagnostics diagnostics;
};

class FrameEstimator {
 public:
  FrameEstimator(const FrameEstimatorOptions& options, const OnboardedObject& object,
                 const TemplateBank& bank);

  // Estimates one frame. `propagated` are H_prop candidates (cam_from_obj) from the tracker,
  // `scale_hint` the current scale estimate (generated meshes), `memory` the surface memory
  // (N_o x C rows, may be empty). PoolKind::kReduced (track/pool_schedule.h) skips retrieval and
  // the geometric proposals: the pool is H_prop alone, scored and refined as usual.
  // `mask_trust` kUntrusted (a mask the tracker predicted and did not find reliable) skips
  // RefineModes: refined against such a mask, the modes would follow its errors; kPredicted
  // refines refine_modes_predicted modes, kGiven refine_modes.
  FrameEstimate Estimate(const FrameInput& frame, const DenseDescriptors& descriptors,
                         const std::vector<Sim3d>& propagated = {},
                         std::optional<double> scale_hint = std::nullopt,
                         const Eigen::MatrixXf& memory = {}, PoolKind pool_kind = PoolKind::kFull,
                         MaskTrust mask_trust = MaskTrust::kGiven) const;

  // Object points that own a surface-memory slot (slot_of_point[i] >= 0) emit memory tokens.
  void SetMemorySlots(std::vector<int> slot_of_point) { slot_of_point_ = std::move(slot_of_point); }
  // Threads for the next frames (options.num_threads); estimates do not depend on it.
  void SetNumThreads(int num_threads) { options_.num_threads = std::max(1, num_threads); }

  const OnboardedObject& object() const { return object_; }
  const FrameEstimatorOptions& options() const { return options_; }
  // The mesh that mode refinement and mask prediction render: the object's own up to
  // max_render_faces faces, else an edge-collapsed copy.
  const Mesh& render_mesh() const { return render_mesh_; }
  // The mesh that emission renders (max_emission_faces).
  const Mesh& emission_mesh() const { return emission_mesh_; }

 private:
  FrameEstimatorOptions options_;
  const OnboardedObject& object_;
  const TemplateBank& bank_;
  std::vector<Vec3> points_in_obj_, normals_in_obj_;
  Mesh render_mesh_;    // SimplifyForRendering(object.mesh, options.max_render_faces)
  Mesh emission_mesh_;  // SimplifyForRendering(object.mesh, options.max_emission_faces)
  // IsClosedOutwardSurface of each: its renders skip back faces.
  bool render_mesh_closed_ = false, emission_mesh_closed_ = false;
  // Sparse views of render_mesh_ for mode refinement (null when mode_refine_views is off);
  // shared by copies of the estimator (a view's content depends only on the view).
  std::shared_ptr<const SparseViewpointModel> mode_views_;
  std::vector<int> slot_of_point_;
};

}  // namespace grcpose
