#pragma once

// Shared generators and matchers for tests and benchmarks.

#include <gmock/gmock.h>

#include <filesystem>
#include <string>
#include <vector>

#include "grcpose/core/rng.h"
#include "grcpose/geometry/camera.h"
#include "grcpose/geometry/sim3.h"

namespace grcpose::testing {

// Seed for a test: derived from the running test's full name, so each test is reproducible and
// independent of the others.
uint64_t TestSeed();

// Random rotation (uniform), random Sim3 with angle anywhere, |t| <= max_translation and
// scale in [min_scale, max_scale].
Mat3 RandomRotation(Rng& rng);
Sim3d RandomSim3(Rng& rng, double max_translation = 1.0, double min_scale = 0.5,
                 double max_scale = 2.0);
// A random rotation by exactly angle_rad about a random axis.
Mat3 RotationOfAngle(Rng& rng, double angle_rad);
Vec3 RandomUnitVector(Rng& rng);

// Path of a shared asset (../shared/data/<relative>); fails the test naming the path if absent.
std::filesystem::path SharedDataPath(const std::string& relative);

// A fresh empty directory under the system temp dir, unique per test.
std::filesystem::path TempDir();

// 640 x 480, f = 600 px, principal point at the centre.
PinholeCamera VgaCamera();

// Matches a Sim3d within rotation (degrees), translation and relative scale tolerances.
MATCHER_P4(Sim3Near, expected, rot_deg, trans, scale_tol,
           "is within " + ::testing::PrintToString(rot_deg) + " deg, " +
               ::testing::PrintToString(trans) + " translation of " + expected.ToString()) {
  const double rot_err = GeodesicDistanceSo3(arg.rotation, expected.rotation) * 180.0 / M_PI;
  const double trans_err = (arg.translation - expected.translation).norm();
  const double scale_err = std::abs(arg.scale - expected.scale);
  *result_listener << "rotation error " << rot_err << " deg, translation error " << trans_err
                   << ", scale error " << scale_err << " (got " << arg.ToString() << ")";
  return rot_err <= rot_deg && trans_err <= trans && scale_err <= scale_tol;
}

}  // namespace grcpose::testing
