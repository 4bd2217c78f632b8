#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "grcpose/core/error.h"
#include "grcpose/geometry/so3.h"
#include "grcpose/nn/adapter.h"
#include "grcpose/nn/adapter_backend.h"
#include "grcpose/nn/bank_io.h"
#include "nn/nn_testing.h"
#include "testing/testing.h"

// The parts of nn/ that need no torch (built with and without GRCPOSE_WITH_TORCH).
namespace grcpose {
namespace {

using testing::RotationOfAngle;
using testing::SyntheticBank;
using testing::TestSeed;

TEST(AdapterFusion, ReturnsTheParentWhenSupportIsInsufficient) {
  Rng rng(TestSeed());
  AdaptedFrame f;
  f.has_pose = true;
  f.parent_supported = true;
  f.world_from_obj_release.translation = Vec3(0.1, 0.0, 0.5);
  f.world_from_obj_parent = testing::RandomSim3(rng);  // the geometric parent: not the release's
  f.world_from_obj_update = f.world_from_obj_release;
  f.world_from_obj_update.rotation = RotationOfAngle(rng, 0.05);
  f.world_from_obj_update.translation += Vec3(0.01, 0, 0);
  f.fusion_confidence = 1.0;
  f.support_radius_rad = 0.02;
  AdaptOptions options;
  options.min_support_radius_rad = 0.03;  // eta_t below the lane minimum
  const Sim3d cam_from_world = testing::RandomSim3(rng);
  const Sim3d parent = cam_from_world * f.world_from_obj_release;
  auto same = [](const Sim3d& a, const Sim3d& b) {
    return a.rotation == b.rotation && a.translation == b.translation && a.scale == b.scale;
  };
  EXPECT_TRUE(same(FuseAdaptedPose(f, cam_from_world, options), parent));
  options.min_support_radius_rad = 0.0;
  f.parent_supported = false;  // parent outside the retained support
  EXPECT_TRUE(same(FuseAdaptedPose(f, cam_from_world, options), parent));
  f.parent_supported = true;  // now supported: rotation moves (<= eta), translation stays
  const Sim3d fused = FuseAdaptedPose(f, cam_from_world, options);
  EXPECT_GT(GeodesicDistanceSo3(fused.rotation, parent.rotation), 0.01);
  EXPECT_LE(GeodesicDistanceSo3(fused.rotation, parent.rotation), 0.02 + 1e-9);
  EXPECT_EQ(fused.translation, parent.translation);
}

TEST(AdapterTraining, WindowInRowsHoldsTheRowsPerStep) {
  AdapterTraining t;
  EXPECT_EQ(t.FramesPerStep(128), t.window_frames);  // window_rows = 0: frames as given
  t.window_rows = 2048;
  EXPECT_EQ(t.FramesPerStep(64), 32);
  EXPECT_EQ(t.FramesPerStep(128), 16);
  EXPECT_EQ(t.FramesPerStep(1024), 8);  // never below 8 frames
  t.window_frames = 0;                  // the whole sequence stays the whole sequence
  EXPECT_EQ(t.FramesPerStep(128), 0);
  t.window_rows = -1;
  EXPECT_FALSE(t.Validate().empty());
}

TEST(BankFile, RoundTripsAndRejectsDamage) {
  StoredTrack track;
  track.scene_id = 3;
  track.obj_id = 1;
  track.bank = SyntheticBank(TestSeed(), 4, 3);
  for (size_t t = 0; t < track.bank.size(); ++t) {
    track.im_ids.push_back(static_cast<int>(t));
    track.has_pose.push_back(1);
    track.cam_from_world.push_back(Sim3d::Identity());
    track.row_confidence.emplace_back(track.bank[t].size(), 0.5);
  }
  track.smoothed_log_q = ForwardBackward(track.bank);
  const std::filesystem::path path = testing::TempDir() / "bank.bin";
  WriteBankFile({track}, path);
  const std::vector<StoredTrack> read = ReadBankFile(path);
  ASSERT_EQ(read.size(), 1u);
  EXPECT_EQ(read[0].smoothed_log_q, track.smoothed_log_q);
  EXPECT_EQ(read[0].bank[1].emission, track.bank[1].emission);
  EXPECT_EQ(read[0].bank[1].evidence, track.bank[1].evidence);
  EXPECT_EQ(read[0].bank[1].world_from_obj[0].rotation, track.bank[1].world_from_obj[0].rotation);
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 9);
  EXPECT_THROW(ReadBankFile(path), InputError);
  EXPECT_THROW(ReadBankFile(testing::TempDir() / "missing.bin"), InputError);
}

// Runs where no torch module can be loaded: a build without libtorch, and the ctest
// Adapter.WithoutTheTorchModule, which points GRCPOSE_TORCH_MODULE at a missing file.
TEST(Adapter, WithoutTheTorchModuleAdaptIsAClearOptionsError) {
  if (AdapterAvailable()) GTEST_SKIP() << "the torch module loaded: " << AdapterModule().path;
  const CandidateBank bank = SyntheticBank(TestSeed());
  try {
    AdaptSequence({&bank, ForwardBackward(bank)}, AdaptOptions{});
    FAIL() << "no error";
  } catch (const OptionsError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("libtorch"), std::string::npos) << what;
    EXPECT_NE(what.find("libgrcpose_torch.so"), std::string::npos) << what;
    if (const char* chosen = std::getenv("GRCPOSE_TORCH_MODULE"); chosen != nullptr) {
      EXPECT_NE(what.find(chosen), std::string::npos) << "names the file it tried: " << what;
    }
  }
}

TEST(Adapter, AModuleFileThatCannotBeUsedIsNamedWithTheReason) {
  const std::filesystem::path dir = testing::TempDir();
  EXPECT_EQ(TryAdapterModule(dir / "missing.so"), "no such file");
  const std::filesystem::path text = dir / "not_a_library.so";
  std::ofstream(text) << "not an ELF file\n";
  EXPECT_FALSE(TryAdapterModule(text).empty());
  // A real shared library without the entry points.
  const std::filesystem::path libm = "/lib/x86_64-linux-gnu/libm.so.6";
  if (std::filesystem::exists(libm)) {
    const std::string why = TryAdapterModule(libm);
    EXPECT_NE(why.find("no entry points"), std::string::npos) << why;
  }
  if (AdapterAvailable()) {
    EXPECT_EQ(TryAdapterModule(AdapterModule().path), "");
  }
}

}  // namespace
}  // namespace grcpose
