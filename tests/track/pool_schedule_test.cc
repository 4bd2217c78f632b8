#include "grcpose/track/pool_schedule.h"

#include <gtest/gtest.h>

#include "grcpose/geometry/so3.h"

namespace grcpose {
namespace {

PoolScheduleOptions EveryFive() {
  PoolScheduleOptions options;
  options.full_pool_every = 5;
  return options;
}

PoolScheduleState EasyTrack() {
  PoolScheduleState s;
  s.has_previous = true;
  s.last_visible = true;
  s.frames_since_full = 1;
  s.last_mode_mass = 0.95;
  s.last_confidence = 0.8;
  s.previous_confidence = 0.82;
  return s;
}

TEST(PoolSchedule, FullPoolEveryFrameWhenEveryIsOne) {
  PoolScheduleOptions options;
  options.full_pool_every = 1;
  EXPECT_FALSE(options.Enabled());
  EXPECT_EQ(ChoosePool(options, EasyTrack(), true), PoolKind::kFull);
  EXPECT_TRUE(PoolScheduleOptions{}.Enabled());
}

TEST(PoolSchedule, ReducedOnlyWhileTheTrackIsEasy) {
  const PoolScheduleOptions options = EveryFive();
  EXPECT_EQ(ChoosePool(options, EasyTrack(), true), PoolKind::kReduced);
  EXPECT_EQ(ChoosePool(options, EasyTrack(), false), PoolKind::kFull);  // invalid motion edge
  auto with = [&](auto change) {
    PoolScheduleState s = EasyTrack();
    change(s);
    return ChoosePool(options, s, true);
  };
  EXPECT_EQ(with([](PoolScheduleState& s) { s.has_previous = false; }), PoolKind::kFull);
  EXPECT_EQ(with([](PoolScheduleState& s) { s.last_reset = true; }), PoolKind::kFull);
  EXPECT_EQ(with([](PoolScheduleState& s) { s.last_visible = false; }), PoolKind::kFull);
  EXPECT_EQ(with([](PoolScheduleState& s) { s.last_mode_mass = 0.5; }), PoolKind::kFull);
  EXPECT_EQ(with([](PoolScheduleState& s) { s.last_confidence = 0.2; }), PoolKind::kFull);
  // A drop of confidence by more than 20% (0.8 after 1.0).
  EXPECT_EQ(with([](PoolScheduleState& s) { s.previous_confidence = 1.0 + 1e-9; }),
            PoolKind::kFull);
  EXPECT_EQ(with([](PoolScheduleState& s) { s.previous_confidence = 0.95; }), PoolKind::kReduced);
}

TEST(PoolSchedule, FullPoolComesBackEveryNFrames) {
  const PoolScheduleOptions options = EveryFive();
  PoolScheduleState s = EasyTrack();
  int reduced = 0;
  std::vector<PoolKind> kinds;
  s.frames_since_full = 0;
  for (int t = 0; t < 20; ++t) {
    const PoolKind kind = ChoosePool(options, s, true);
    kinds.push_back(kind);
    if (kind == PoolKind::kReduced) ++reduced;
    s.frames_since_full = kind == PoolKind::kFull ? 0 : s.frames_since_full + 1;
  }
  // Four reduced frames, then a full one: 16 of 20.
  EXPECT_EQ(reduced, 16);
  for (int t = 4; t < 20; t += 5) EXPECT_EQ(kinds[t], PoolKind::kFull) << t;
}

TEST(PoolSchedule, DisagreementSendsTheFrameToTheFullPool) {
  const PoolScheduleOptions options = EveryFive();
  const Sim3d predicted{Mat3::Identity(), Vec3(0, 0, 1), 1.0};
  Sim3d close = predicted;
  close.rotation = So3Exp(Vec3(0.05, 0, 0));
  close.translation += Vec3(0.005, 0, 0);
  EXPECT_TRUE(ReducedPoolAgrees(options, predicted, close, 0.1, 0.9));
  EXPECT_FALSE(ReducedPoolAgrees(options, predicted, close, 0.1, 0.2));  // low confidence
  Sim3d turned = predicted;
  turned.rotation = So3Exp(Vec3(0.3, 0, 0));
  EXPECT_FALSE(ReducedPoolAgrees(options, predicted, turned, 0.1, 0.9));
  Sim3d moved = predicted;
  moved.translation += Vec3(0.02, 0, 0);  // 0.2 diameters
  EXPECT_FALSE(ReducedPoolAgrees(options, predicted, moved, 0.1, 0.9));
}

TEST(PoolSchedule, ValidatesOptions) {
  PoolScheduleOptions options;
  EXPECT_TRUE(options.Validate().empty());
  options.full_pool_every = 0;
  EXPECT_FALSE(options.Validate().empty());
}

}  // namespace
}  // namespace grcpose
