#pragma once

// Stored candidate banks on disk (grcpose track --bank-out, grcpose adapt --bank): one file
// holds every track of a run, so adaptation experiments run offline without re-tracking.
// Binary, in the machine's byte order (core/binary_io.h), with a magic and version.

#include <filesystem>
#include <vector>

#include "grcpose/geometry/sim3.h"
#include "grcpose/track/temporal_filter.h"

namespace grcpose {

// One (scene, object) track: its bank and what is needed to write results from it.
struct StoredTrack {
  int scene_id = 0, obj_id = 0;
  std::vector<int> im_ids;                          // per bank frame
  std::vector<char> has_pose;                       // per frame: a results row may be written
  CandidateBank bank;                               // poses, emissions, evidence, charts, edges
  std::vector<Sim3d> cam_from_world;                // per frame
  std::vector<std::vector<double>> smoothed_log_q;  // the geometric parent (forward-backward)
  std::vector<std::vector<double>> row_confidence;  // per frame and row, in [0, 1]
  Sim3d model_from_obj;  // cam_from_model = cam_from_obj * model_from_obj^-1 (scale dropped)
};

void WriteBankFile(const std::vector<StoredTrack>& tracks, const std::filesystem::path& path);
// InputError(path, reason) for a missing, truncated or inconsistent file.
std::vector<StoredTrack> ReadBankFile(const std::filesystem::path& path);

}  // namespace grcpose
