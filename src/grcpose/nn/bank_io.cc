#include "grcpose/nn/bank_io.h"

#include <fstream>
#include <iterator>
#include <string>
#include <string_view>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/binary_io.h"
#include "grcpose/core/error.h"
#include "grcpose/geometry/sim3.h"

namespace grcpose {
namespace {

constexpr std::string_view kBankMagic = "grcpose candidate bank v1\n";

void WriteSlice(BinaryWriter& out, const FrameSlice& s) {
  out.Pod<uint64_t>(s.size());
  for (const Sim3d& pose : s.world_from_obj) WriteSim3(out, pose);
  out.PodVector(s.emission);
  out.PodVector(s.evidence);
  out.EigenVectors(s.chart);
  out.Matrix(s.edge_from_prev.rotation);
  out.Matrix(s.edge_from_prev.translation);
  out.Pod(s.edge_from_prev.quality);
  out.Pod<uint8_t>(s.edge_from_prev.lifted_from_estimate ? 1 : 0);
  out.Pod(s.observability);
  out.Pod(s.tau);
  out.Pod(s.sigma_r);
  out.Pod(s.object_diameter_m);
}

FrameSlice ReadSlice(BinaryReader& in) {
  FrameSlice s;
  const uint64_t k = in.Pod<uint64_t>();
  if (k > 1u << 20) in.Fail("corrupt (candidate count)");
  for (uint64_t h = 0; h < k; ++h) s.world_from_obj.push_back(ReadSim3(in));
  s.emission = in.PodVector<double>();
  s.evidence = in.PodVector<EvidenceRow>();
  s.chart = in.EigenVectors<Vec10>();
  in.Matrix(s.edge_from_prev.rotation);
  in.Matrix(s.edge_from_prev.translation);
  s.edge_from_prev.quality = in.Pod<double>();
  s.edge_from_prev.lifted_from_estimate = in.Pod<uint8_t>() != 0;
  s.observability = in.Pod<double>();
  s.tau = in.Pod<double>();
  s.sigma_r = in.Pod<double>();
  s.object_diameter_m = in.Pod<double>();
  return s;
}

void WriteRows(BinaryWriter& out, const std::vector<std::vector<double>>& rows) {
  out.Pod<uint64_t>(rows.size());
  for (const auto& r : rows) out.PodVector(r);
}

std::vector<std::vector<double>> ReadRows(BinaryReader& in, size_t expected) {
  if (in.Pod<uint64_t>() != expected) in.Fail("corrupt (frame count)");
  std::vector<std::vector<double>> rows(expected);
  for (auto& r : rows) r = in.PodVector<double>();
  return rows;
}

StoredTrack ReadTrack(BinaryReader& in, const std::filesystem::path& path) {
  StoredTrack t;
  t.scene_id = in.Pod<int32_t>();
  t.obj_id = in.Pod<int32_t>();
  t.im_ids = in.PodVector<int>();
  t.has_pose = in.PodVector<char>();
  const size_t n = t.im_ids.size();
  if (t.has_pose.size() != n) in.Fail("corrupt (frame count)");
  for (size_t f = 0; f < n; ++f) {
    try {
      t.bank.Add(ReadSlice(in));
    } catch (const InputError& e) {
      if (e.path() == path) throw;
      throw InputError(path, "frame " + std::to_string(f) + ": " + e.reason());
    }
  }
  for (size_t f = 0; f < n; ++f) t.cam_from_world.push_back(ReadSim3(in));
  t.smoothed_log_q = ReadRows(in, n);
  t.row_confidence = ReadRows(in, n);
  t.model_from_obj = ReadSim3(in);
  for (size_t f = 0; f < n; ++f) {
    const size_t k = t.bank[f].size();
    if (t.smoothed_log_q[f].size() != k || t.row_confidence[f].size() != k) {
      in.Fail("frame " + std::to_string(f) +
              ": posterior or confidence size differs from the bank");
    }
  }
  return t;
}

}  // namespace

void WriteBankFile(const std::vector<StoredTrack>& tracks, const std::filesystem::path& path) {
  BinaryWriter out;
  out.String(kBankMagic);
  out.Pod<uint64_t>(tracks.size());
  for (const StoredTrack& t : tracks) {
    out.Pod<int32_t>(t.scene_id);
    out.Pod<int32_t>(t.obj_id);
    out.PodVector(t.im_ids);
    out.PodVector(t.has_pose);
    for (const FrameSlice& s : t.bank.frames()) WriteSlice(out, s);
    for (const Sim3d& p : t.cam_from_world) WriteSim3(out, p);
    WriteRows(out, t.smoothed_log_q);
    WriteRows(out, t.row_confidence);
    WriteSim3(out, t.model_from_obj);
  }
  WriteFileAtomically(path, out.bytes());
}

std::vector<StoredTrack> ReadBankFile(const std::filesystem::path& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw InputError(path, "cannot open the candidate bank");
  const std::string bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  BinaryReader in(bytes, path);
  if (in.String() != kBankMagic) in.Fail("not a grcpose candidate bank (or another version)");
  const uint64_t count = in.Pod<uint64_t>();
  std::vector<StoredTrack> tracks;
  for (uint64_t i = 0; i < count; ++i) {
    tracks.push_back(ReadTrack(in, path));
    if (tracks.back().cam_from_world.size() != tracks.back().im_ids.size()) in.Fail("corrupt");
  }
  if (!in.AtEnd()) in.Fail("trailing bytes");
  return tracks;
}

}  // namespace grcpose
