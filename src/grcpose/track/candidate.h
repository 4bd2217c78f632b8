#pragma once

#include <array>
#include <vector>

#include "grcpose/geometry/chart.h"
#include "grcpose/geometry/sim3.h"

namespace grcpose {

// Where a pose candidate came from (paper eq. 1 and §3.3).
enum class CandidateSource : int {
  kRetrieval = 0,   // H_retr: template retrieval
  kPnp = 1,         // H_2D3D: RANSAC-PnP on descriptor matches
  kSim3 = 2,        // H_3D3D: RANSAC weighted Umeyama on scene points
  kPropagated = 3,  // H_prop: previous posterior modes moved by dG_{t-1->t}
  kSolverProj = 4,  // FGH-Solver G_proj descendant of a parent
  kSolverSim = 5,   // FGH-Solver G_sim descendant of a parent
};
const char* CandidateSourceName(CandidateSource source);

// The 17-d stored evidence row a_{t,h} (paper eq. A2, DESIGN.md §5), in this order.
enum EvidenceIndex : int {
  kEvFused = 0, kEvCanonical, kEvNative, kEvProposal, kEvRansacInlierRatio, kEvDescriptorSim,
  kEvMaskF1, kEvDepthResidual, kEvCentreDisplacement, kEvFlowInlierRatio, kEvFlowResidual,
  kEvSolverEnergy, kEvMatchMass, kEvMatchEntropy, kEvObservability, kEvHeldOutImprovement,
  kEvRank, kEvidenceDim
};
using EvidenceRow = std::array<double, kEvidenceDim>;

// One pose hypothesis of frame t. Poses map the onboarded object frame to the camera; the
// world-frame pose is world_from_cam * cam_from_obj.
struct PoseCandidate {
  Sim3d cam_from_obj;
  Sim3d world_from_obj;
  CandidateSource source = CandidateSource::kRetrieval;
  int parent = -1;           // index of the parent candidate for solver descendants
  double proposal_score = 0; // score given by the proposing stage (higher is better)
  double emission = 0;       // e_t(h), robustly standardised (higher is better)
  EvidenceRow evidence{};    // a_{t,h}; non-finite entries zeroed
  Vec10 chart = Vec10::Zero();  // chi_{t,h} (eq. A1)
};

// Relative object motion in the world frame between consecutive frames:
// world_from_obj_t ~= motion * world_from_obj_{t-1} (rotation dR, translation dt, scale 1).
// An edge with quality < 0.1 is invalid: stored as identity with the transport gate closed.
struct MotionEdge {
  Mat3 rotation = Mat3::Identity();
  Vec3 translation = Vec3::Zero();
  double quality = 0.0;  // in [0, 1]
  // The previous points were lifted with depth rendered at the previous pose estimate (RGB
  // only, no measured or proxy depth): the edge is then right only if that estimate was.
  bool lifted_from_estimate = false;
  static constexpr double kMinQuality = 0.1;
  bool Valid() const { return quality >= kMinQuality; }
};

}  // namespace grcpose
