#include "nn/nn_testing.h"

#include "grcpose/core/rng.h"
#include "grcpose/geometry/chart.h"
#include "grcpose/geometry/so3.h"
#include "testing/testing.h"

namespace grcpose::testing {
namespace {
constexpr double kDiameter = 0.2;
}  // namespace

CandidateBank SyntheticBank(uint64_t seed, int frames, int k) {
  Rng rng(seed);
  CandidateBank bank;
  Sim3d truth;
  const Mat3 step = So3Exp(Vec3(0.0, 0.05, 0.01));
  for (int t = 0; t < frames; ++t) {
    FrameSlice s;
    s.object_diameter_m = kDiameter;
    if (t > 0) {
      truth.rotation = step * truth.rotation;
      truth.translation += Vec3(0.004, 0.0, 0.0);
      s.edge_from_prev.rotation = step;
      s.edge_from_prev.translation = Vec3(0.004, 0.0, 0.0);
      s.edge_from_prev.quality = t == 5 ? 0.0 : 1.0;
    }
    const int kt = t == 8 ? 0 : k - (t % 2);
    for (int h = 0; h < kt; ++h) {
      const double angle = h < kt - 2 ? 0.02 * h : 1.0 + 0.3 * h;
      Sim3d pose = truth;
      pose.rotation = RotationOfAngle(rng, angle) * truth.rotation;
      pose.translation += Vec3(rng.Normal(0, 0.003), rng.Normal(0, 0.003), 0.0);
      s.world_from_obj.push_back(pose);
      s.emission.push_back(rng.Normal(h < kt - 2 ? 1.0 - 0.3 * h : 0.5, 0.5));
      EvidenceRow row{};
      for (double& v : row) v = rng.Normal(0, 1);
      row[kEvFused] = s.emission.back();
      s.evidence.push_back(row);
      s.chart.push_back(PoseChart(pose, kDiameter));
    }
    bank.Add(std::move(s));
  }
  return bank;
}

std::vector<const FrameSlice*> Pointers(const CandidateBank& bank) {
  std::vector<const FrameSlice*> out;
  for (const FrameSlice& s : bank.frames()) out.push_back(&s);
  return out;
}

}  // namespace grcpose::testing
