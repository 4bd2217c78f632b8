#include "testing/testing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <numbers>

#include "grcpose/geometry/so3.h"

namespace grcpose::testing {

uint64_t TestSeed() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = "no-test";
  if (info != nullptr) name = std::string(info->test_suite_name()) + "." + info->name();
  return HashPurpose(name);
}

Mat3 RandomRotation(Rng& rng) {
  const double u1 = rng.Uniform(), u2 = rng.Uniform(), u3 = rng.Uniform();
  return RotationFromUniforms(u1, u2, u3);
}

Vec3 RandomUnitVector(Rng& rng) {
  Vec3 v(rng.Normal(), rng.Normal(), rng.Normal());
  while (v.norm() < 1e-9) v = Vec3(rng.Normal(), rng.Normal(), rng.Normal());
  return v.normalized();
}

Mat3 RotationOfAngle(Rng& rng, double angle_rad) {
  return So3Exp(RandomUnitVector(rng) * angle_rad);
}

Sim3d RandomSim3(Rng& rng, double max_translation, double min_scale, double max_scale) {
  Sim3d s;
  s.rotation = RandomRotation(rng);
  s.translation = RandomUnitVector(rng) * rng.Uniform(0.0, max_translation);
  s.scale = rng.Uniform(min_scale, max_scale);
  return s;
}

std::filesystem::path SharedDataPath(const std::string& relative) {
  const char* env = std::getenv("GRCPOSE_SHARED_DATA_DIR");
  const std::filesystem::path root = env != nullptr ? env : "../shared/data";
  const std::filesystem::path path = root / relative;
  if (!std::filesystem::exists(path)) {
    ADD_FAILURE() << "shared test asset missing: " << path
                  << " (CI expects ../shared beside the checkout)";
  }
  return path;
}

std::filesystem::path TempDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = "grcpose-test";
  if (info != nullptr) name += std::string("-") + info->test_suite_name() + "-" + info->name();
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

PinholeCamera VgaCamera() {
  PinholeCamera camera;
  camera.fx = camera.fy = 600.0;
  camera.cx = 320.0;
  camera.cy = 240.0;
  camera.width = 640;
  camera.height = 480;
  return camera;
}

}  // namespace grcpose::testing
