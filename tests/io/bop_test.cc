#include "grcpose/io/bop.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "grcpose/io/io_util.h"
#include "io/io_testing.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;
using testing::ListDir;
using testing::ReadRaw;
using testing::ThrowsInputError;
using testing::WriteRaw;

Mat3 MakeK(double fx, double fy, double cx, double cy) {
  Mat3 k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

TEST(MillimetreConversion, DecimalMillimetresSurviveReadThenWriteBitExactly) {
  Rng rng(testing::TestSeed());
  for (int i = 0; i < 20000; ++i) {
    // Values as BOP files hold them: up to 6 decimals, within +-5 m.
    const double mm =
        static_cast<double>(static_cast<int64_t>(rng.UniformInt(10000000000)) - 5000000000) / 1e6;
    ASSERT_EQ(io_internal::MToMm(io_internal::MmToM(mm)), mm) << mm;
  }
  EXPECT_EQ(io_internal::MmToM(250.5), 0.2505);
  EXPECT_EQ(io_internal::MToMm(0.1), 100.0);
}

TEST(MillimetreConversion, MetresSurviveWriteThenReadWheneverRepresentable) {
  Rng rng(testing::TestSeed());
  int exact = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const double m = rng.Uniform(-3.0, 3.0);
    const double back = io_internal::MmToM(io_internal::MToMm(m));
    ASSERT_LE(std::abs(back - m), 2 * std::abs(std::nextafter(m, 10.0) - m)) << m;
    exact += back == m;
  }
  // A few metre values have no millimetre double that divides back onto them (ulp ratio 1.024;
  // about 5% here); all others must round trip exactly.
  EXPECT_GT(exact, n * 93 / 100);
}

TEST(SceneCamera, RoundTripsAndWritesNumericallySortedKeys) {
  const fs::path path = testing::TempDir() / "scene_camera.json";
  Rng rng(testing::TestSeed());
  SceneCameras cameras;
  for (const int im_id : {10, 2, 1, 100}) {
    BopCamera c;
    c.K = MakeK(572.4114, 573.57043, 325.2611, 242.04899);
    c.depth_scale = im_id == 2 ? 0.1 : 1.0;
    if (im_id != 1) {
      Sim3d cam_from_world;
      cam_from_world.rotation = testing::RandomRotation(rng);
      cam_from_world.translation = Vec3(0.1, -0.2505, 1234.5678 / 1000.0);
      c.cam_from_world = cam_from_world;
    }
    cameras[im_id] = c;
  }
  WriteSceneCamera(cameras, path);
  const SceneCameras read = ReadSceneCamera(path);
  ASSERT_EQ(read.size(), cameras.size());
  for (const auto& [im_id, c] : cameras) {
    const BopCamera& r = read.at(im_id);
    EXPECT_EQ(r.K, c.K);
    EXPECT_EQ(r.depth_scale, c.depth_scale);
    ASSERT_EQ(r.cam_from_world.has_value(), c.cam_from_world.has_value());
    if (c.cam_from_world) {
      EXPECT_EQ(r.cam_from_world->rotation, c.cam_from_world->rotation);
      EXPECT_EQ(r.cam_from_world->translation, c.cam_from_world->translation);
    }
  }
  const std::string text = ReadRaw(path);
  const size_t p1 = text.find("\"1\":"), p2 = text.find("\"2\":"), p10 = text.find("\"10\":"),
               p100 = text.find("\"100\":");
  ASSERT_NE(p100, std::string::npos);
  EXPECT_LT(p1, p2);
  EXPECT_LT(p2, p10);
  EXPECT_LT(p10, p100);
  EXPECT_NE(text.find("\"cam_t_w2c\": [100.0, -250.5, 1234.5678]"), std::string::npos) << text;
  // Deterministic bytes: writing what was read reproduces the file.
  WriteSceneCamera(read, path);
  EXPECT_EQ(ReadRaw(path), text);
}

TEST(SceneCamera, WritesTheExactExpectedBytes) {
  const fs::path path = testing::TempDir() / "scene_camera.json";
  SceneCameras cameras;
  cameras[0].K = MakeK(1066.778, 1067.487, 312.9869, 241.3109);
  cameras[0].depth_scale = 0.1;
  WriteSceneCamera(cameras, path);
  EXPECT_EQ(ReadRaw(path),
            "{\n"
            "  \"0\": {\n"
            "    \"cam_K\": [1066.778, 0.0, 312.9869, 0.0, 1067.487, 241.3109, 0.0, 0.0, 1.0],\n"
            "    \"depth_scale\": 0.1\n"
            "  }\n"
            "}\n");
}

TEST(SceneCamera, ReadsBopToolkitStyleFileWithMillimetresConvertedExactly) {
  const fs::path path = testing::TempDir() / "scene_camera.json";
  WriteRaw(path,
           R"({"0": {"cam_K": [572.4114, 0.0, 325.2611, 0.0, 573.57043, 242.04899, 0.0, 0.0, 1.0],
    "cam_R_w2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_w2c": [100, -250.5, 1234.5678],
    "depth_scale": 1.0, "elev": 45, "mode": 0}})");
  const SceneCameras cameras = ReadSceneCamera(path);
  ASSERT_EQ(cameras.count(0), 1u);
  const BopCamera& c = cameras.at(0);
  EXPECT_EQ(c.K(0, 0), 572.4114);
  EXPECT_EQ(c.K(1, 2), 242.04899);
  ASSERT_TRUE(c.cam_from_world.has_value());
  EXPECT_EQ(c.cam_from_world->translation, Vec3(0.1, -0.2505, 1234.5678 / 1000.0));
  EXPECT_EQ(c.cam_from_world->rotation, Mat3::Identity());
}

class SceneCameraMalformed : public ::testing::Test {
 protected:
  void SetUp() override { path_ = testing::TempDir() / "scene_camera.json"; }
  ::testing::AssertionResult Fails(std::string_view json,
                                   std::initializer_list<std::string_view> parts) {
    WriteRaw(path_, json);
    return ThrowsInputError([&] { ReadSceneCamera(path_); }, path_, parts);
  }
  fs::path path_;
};

constexpr std::string_view kGoodK = "[500, 0, 320, 0, 500, 240, 0, 0, 1]";

TEST_F(SceneCameraMalformed, InvalidFramesAreRecordedWhenAsked) {
  WriteRaw(path_,
           std::string(R"({"0": {"cam_K": )") + std::string(kGoodK) +
               R"(, "depth_scale": 1.0}, "1": {"cam_K": [null, 0, 320, 0, 500, 240, 0, 0, 1],)"
               R"( "depth_scale": 1.0}, "2": {"cam_K": )" +
               std::string(kGoodK) + R"(, "depth_scale": -1.0}})");
  EXPECT_TRUE(ThrowsInputError([&] { ReadSceneCamera(path_); }, path_, {"im_id 1"}));
  std::map<int, std::string> invalid;
  const SceneCameras cameras = ReadSceneCamera(path_, &invalid);
  ASSERT_EQ(cameras.size(), 1u);
  EXPECT_EQ(cameras.begin()->first, 0);
  ASSERT_EQ(invalid.size(), 2u);
  EXPECT_NE(invalid.at(1).find("im_id 1: cam_K"), std::string::npos) << invalid.at(1);
  EXPECT_NE(invalid.at(2).find("depth_scale"), std::string::npos) << invalid.at(2);
  // The file's structure must still be valid.
  WriteRaw(path_, "[1, 2]");
  EXPECT_TRUE(ThrowsInputError([&] { ReadSceneCamera(path_, &invalid); }, path_, {"im_id"}));
}

TEST_F(SceneCameraMalformed, MissingFile) {
  EXPECT_TRUE(ThrowsInputError([&] { ReadSceneCamera(path_); }, path_, {"file not found"}));
}
TEST_F(SceneCameraMalformed, InvalidJson) {
  EXPECT_TRUE(Fails(R"({"0": {"cam_K": [1, 2,}})", {"invalid JSON"}));
}
TEST_F(SceneCameraMalformed, TopLevelNotAnObject) {
  EXPECT_TRUE(Fails("[1, 2]", {"expected an object mapping im_id"}));
}
TEST_F(SceneCameraMalformed, MissingCamK) {
  EXPECT_TRUE(Fails(R"({"3": {"depth_scale": 1.0}})", {"im_id 3", "missing key \"cam_K\""}));
}
TEST_F(SceneCameraMalformed, MissingDepthScale) {
  EXPECT_TRUE(Fails(std::string(R"({"3": {"cam_K": )") + std::string(kGoodK) + "}}",
                    {"im_id 3", "missing key \"depth_scale\""}));
}
TEST_F(SceneCameraMalformed, CamKWithEightNumbers) {
  EXPECT_TRUE(Fails(R"({"0": {"cam_K": [500, 0, 320, 0, 500, 240, 0, 0], "depth_scale": 1}})",
                    {"im_id 0", "cam_K must have 9 numbers, got 8"}));
}
TEST_F(SceneCameraMalformed, CamKWithNanString) {
  EXPECT_TRUE(Fails(R"({"0": {"cam_K": ["NaN", 0, 320, 0, 500, 240, 0, 0, 1], "depth_scale": 1}})",
                    {"cam_K[0] is not a number", "string"}));
}
TEST_F(SceneCameraMalformed, CamKWithNull) {
  EXPECT_TRUE(Fails(R"({"0": {"cam_K": [500, 0, 320, 0, null, 240, 0, 0, 1], "depth_scale": 1}})",
                    {"cam_K[4] is not a number", "null"}));
}
TEST_F(SceneCameraMalformed, NanLiteralIsInvalidJson) {
  EXPECT_TRUE(Fails(R"({"0": {"cam_K": [NaN, 0, 320, 0, 500, 240, 0, 0, 1], "depth_scale": 1}})",
                    {"invalid JSON"}));
}
TEST_F(SceneCameraMalformed, NonPositiveFocalLength) {
  EXPECT_TRUE(Fails(R"({"0": {"cam_K": [0, 0, 320, 0, 500, 240, 0, 0, 1], "depth_scale": 1}})",
                    {"im_id 0", "fx = 0 must be > 0"}));
  EXPECT_TRUE(Fails(R"({"0": {"cam_K": [500, 0, 320, 0, -5, 240, 0, 0, 1], "depth_scale": 1}})",
                    {"fy = -5 must be > 0"}));
}
TEST_F(SceneCameraMalformed, BadLastRowOfK) {
  EXPECT_TRUE(Fails(R"({"0": {"cam_K": [500, 0, 320, 0, 500, 240, 0, 0, 2], "depth_scale": 1}})",
                    {"last row must be [0, 0, 1]"}));
}
TEST_F(SceneCameraMalformed, NonPositiveDepthScale) {
  EXPECT_TRUE(
      Fails(std::string(R"({"0": {"cam_K": )") + std::string(kGoodK) + R"(, "depth_scale": 0}})",
            {"depth_scale must be > 0"}));
}
TEST_F(SceneCameraMalformed, NonIntegerImIdKey) {
  EXPECT_TRUE(
      Fails(std::string(R"({"abc": {"cam_K": )") + std::string(kGoodK) + R"(, "depth_scale": 1}})",
            {"key \"abc\" is not a valid im_id"}));
  EXPECT_TRUE(
      Fails(std::string(R"({"1.5": {"cam_K": )") + std::string(kGoodK) + R"(, "depth_scale": 1}})",
            {"key \"1.5\""}));
  EXPECT_TRUE(
      Fails(std::string(R"({"-1": {"cam_K": )") + std::string(kGoodK) + R"(, "depth_scale": 1}})",
            {"key \"-1\""}));
}
TEST_F(SceneCameraMalformed, DuplicateImIdAfterParsing) {
  const std::string cam =
      std::string(R"({"cam_K": )") + std::string(kGoodK) + R"(, "depth_scale": 1})";
  EXPECT_TRUE(Fails("{\"1\": " + cam + ", \"01\": " + cam + "}", {"duplicate im_id 1"}));
}
TEST_F(SceneCameraMalformed, RotationWithoutTranslation) {
  EXPECT_TRUE(Fails(std::string(R"({"0": {"cam_K": )") + std::string(kGoodK) +
                        R"(, "depth_scale": 1, "cam_R_w2c": [1, 0, 0, 0, 1, 0, 0, 0, 1]}})",
                    {"cam_R_w2c and cam_t_w2c must be given together"}));
}
TEST_F(SceneCameraMalformed, NonOrthonormalWorldRotation) {
  EXPECT_TRUE(Fails(std::string(R"({"0": {"cam_K": )") + std::string(kGoodK) +
                        R"(, "depth_scale": 1, "cam_R_w2c": [1, 0.2, 0, 0, 1, 0, 0, 0, 1],
                        "cam_t_w2c": [0, 0, 0]}})",
                    {"cam_R_w2c is not a rotation"}));
}

TEST(SceneGt, RoundTripsInstancesInOrder) {
  const fs::path path = testing::TempDir() / "scene_gt.json";
  Rng rng(testing::TestSeed());
  SceneGt gt;
  for (const int im_id : {0, 7, 12}) {
    for (int g = 0; g < 3; ++g) {
      BopGtInstance inst;
      inst.obj_id = 1 + g * 5 + im_id;
      inst.cam_from_obj.rotation = testing::RandomRotation(rng);
      inst.cam_from_obj.translation =
          Vec3(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3), rng.Uniform(0.3, 2.0));
      gt[im_id].push_back(inst);
    }
  }
  WriteSceneGt(gt, path);
  const SceneGt read = ReadSceneGt(path);
  ASSERT_EQ(read.size(), gt.size());
  for (const auto& [im_id, instances] : gt) {
    ASSERT_EQ(read.at(im_id).size(), instances.size());
    for (size_t g = 0; g < instances.size(); ++g) {
      const BopGtInstance& a = instances[g];
      const BopGtInstance& b = read.at(im_id)[g];
      EXPECT_EQ(b.obj_id, a.obj_id);
      EXPECT_EQ(b.cam_from_obj.rotation, a.cam_from_obj.rotation);
      EXPECT_EQ(b.cam_from_obj.scale, 1.0);
      for (int k = 0; k < 3; ++k) {
        EXPECT_DOUBLE_EQ(b.cam_from_obj.translation[k], a.cam_from_obj.translation[k]);
      }
    }
  }
  const std::string text = ReadRaw(path);
  WriteSceneGt(read, path);
  EXPECT_EQ(ReadRaw(path), text);
}

TEST(SceneGt, ProjectsSlightlyNonOrthonormalRotationsOntoSo3) {
  const fs::path path = testing::TempDir() / "scene_gt.json";
  // 8-digit rotation as in BOP files: ||R^T R - I|| about 1e-8.
  WriteRaw(path, R"({"0": [{"cam_R_m2c": [0.0963063, 0.99404401, 0.0510079, 0.57332098,
    -0.0135081, -0.81922001, -0.81365103, 0.10814, -0.57120699],
    "cam_t_m2c": [-105.3577515, -117.52119142, 1014.8770132], "obj_id": 1}]})");
  const SceneGt gt = ReadSceneGt(path);
  const Mat3& r = gt.at(0)[0].cam_from_obj.rotation;
  EXPECT_LT((r.transpose() * r - Mat3::Identity()).norm(), 1e-14);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-14);
  EXPECT_NEAR(r(0, 1), 0.99404401, 1e-6);
  EXPECT_EQ(gt.at(0)[0].cam_from_obj.translation.z(), 1014.8770132 / 1000.0);
}

class SceneGtMalformed : public ::testing::Test {
 protected:
  void SetUp() override { path_ = testing::TempDir() / "scene_gt.json"; }
  ::testing::AssertionResult Fails(std::string_view json,
                                   std::initializer_list<std::string_view> parts) {
    WriteRaw(path_, json);
    return ThrowsInputError([&] { ReadSceneGt(path_); }, path_, parts);
  }
  fs::path path_;
};

TEST_F(SceneGtMalformed, RotationWithEightNumbers) {
  EXPECT_TRUE(Fails(R"({"0": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0], "cam_t_m2c": [0, 0, 500],
                       "obj_id": 1}]})",
                    {"im_id 0, gt 0", "cam_R_m2c must have 9 numbers, got 8"}));
}
TEST_F(SceneGtMalformed, TranslationWithTwoNumbers) {
  EXPECT_TRUE(Fails(R"({"0": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 500],
                       "obj_id": 1}]})",
                    {"cam_t_m2c must have 3 numbers, got 2"}));
}
TEST_F(SceneGtMalformed, NonOrthonormalRotation) {
  // ||R^T R - I||_F = 0.0201 for a 1 % stretch of one axis: just beyond the 1e-2 tolerance.
  EXPECT_TRUE(Fails(R"({"5": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 0, 1],
                       "obj_id": 1}, {"cam_R_m2c": [1.01, 0, 0, 0, 1, 0, 0, 0, 1],
                       "cam_t_m2c": [0, 0, 1], "obj_id": 2}]})",
                    {"im_id 5, gt 1", "cam_R_m2c is not a rotation"}));
}
TEST_F(SceneGtMalformed, ReflectionIsNotARotation) {
  EXPECT_TRUE(Fails(R"({"0": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, -1], "cam_t_m2c": [0, 0, 1],
                       "obj_id": 1}]})",
                    {"reflection"}));
}
TEST_F(SceneGtMalformed, MissingObjId) {
  EXPECT_TRUE(
      Fails(R"({"0": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 0, 1]}]})",
            {"missing key \"obj_id\""}));
}
TEST_F(SceneGtMalformed, NonIntegerObjId) {
  EXPECT_TRUE(Fails(R"({"0": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 0, 1],
                       "obj_id": 1.5}]})",
                    {"obj_id must be an integer"}));
}
TEST_F(SceneGtMalformed, NonIntegerImIdKey) {
  EXPECT_TRUE(Fails(R"({"x1": []})", {"key \"x1\" is not a valid im_id"}));
}
TEST_F(SceneGtMalformed, InstancesNotAList) {
  EXPECT_TRUE(Fails(R"({"0": {"obj_id": 1}})", {"im_id 0", "expected a list of GT instances"}));
}

TEST(SceneGtInfo, RoundTrips) {
  const fs::path path = testing::TempDir() / "scene_gt_info.json";
  SceneGtInfo info;
  BopGtInfo a;
  a.bbox_obj = {10, 20, 30, 40};
  a.bbox_visib = {12, 22, 28, 35};
  a.px_count_all = 1200;
  a.px_count_valid = 1100;
  a.px_count_visib = 900;
  a.visib_fract = 0.75;
  BopGtInfo hidden;  // invisible instance: bbox_visib -1s, counts 0
  info[3] = {a, hidden};
  info[1] = {a};
  WriteSceneGtInfo(info, path);
  const SceneGtInfo read = ReadSceneGtInfo(path);
  ASSERT_EQ(read.size(), 2u);
  ASSERT_EQ(read.at(3).size(), 2u);
  EXPECT_EQ(read.at(3)[0].bbox_obj, a.bbox_obj);
  EXPECT_EQ(read.at(3)[0].bbox_visib, a.bbox_visib);
  EXPECT_EQ(read.at(3)[0].px_count_all, 1200);
  EXPECT_EQ(read.at(3)[0].px_count_valid, 1100);
  EXPECT_EQ(read.at(3)[0].px_count_visib, 900);
  EXPECT_EQ(read.at(3)[0].visib_fract, 0.75);
  EXPECT_EQ(read.at(3)[1].bbox_visib, (std::array<int, 4>{-1, -1, -1, -1}));
  EXPECT_EQ(read.at(1)[0].px_count_visib, 900);
}

TEST(SceneGtInfo, RejectsMissingCountAndBadBox) {
  const fs::path path = testing::TempDir() / "scene_gt_info.json";
  WriteRaw(path, R"({"0": [{"bbox_obj": [1, 2, 3, 4], "bbox_visib": [1, 2, 3, 4],
    "px_count_all": 10, "px_count_valid": 10, "visib_fract": 1.0}]})");
  EXPECT_TRUE(ThrowsInputError([&] { ReadSceneGtInfo(path); }, path,
                               {"im_id 0, gt 0", "missing key \"px_count_visib\""}));
  WriteRaw(path, R"({"0": [{"bbox_obj": [1, 2, 3], "bbox_visib": [1, 2, 3, 4],
    "px_count_all": 10, "px_count_valid": 10, "px_count_visib": 10, "visib_fract": 1.0}]})");
  EXPECT_TRUE(ThrowsInputError([&] { ReadSceneGtInfo(path); }, path,
                               {"bbox_obj must be an array of 4 integers"}));
  WriteRaw(path, R"({"0": [{"bbox_obj": [1, 2, 3, 4], "bbox_visib": [1, 2, 3, 4],
    "px_count_all": 10, "px_count_valid": 10, "px_count_visib": 10, "visib_fract": 1.5}]})");
  EXPECT_TRUE(ThrowsInputError([&] { ReadSceneGtInfo(path); }, path, {"visib_fract"}));
}

TEST(ModelsInfo, RoundTripsWithSymmetriesInMetres) {
  const fs::path path = testing::TempDir() / "models_info.json";
  ModelsInfo models;
  ModelInfo plain;
  plain.diameter_m = 102.09865663 / 1000.0;  // as read from a BOP file
  plain.min_m = Vec3(-37.9343, -38.7996, -45.8845) / 1000.0;
  plain.size_m = Vec3(75.8686, 77.5992, 91.769) / 1000.0;
  ModelInfo sym = plain;
  Sim3d flip;
  flip.rotation << -1, 0, 0, 0, -1, 0, 0, 0, 1;
  flip.translation = Vec3(0, 0, 0.0125);
  sym.symmetries_discrete.push_back(flip);
  ContinuousSymmetry axis;
  axis.axis = Vec3(0, 0, 1);
  axis.offset_m = Vec3(0.001, 0, 0);
  sym.symmetries_continuous.push_back(axis);
  models[1] = plain;
  models[11] = sym;
  WriteModelsInfo(models, path);
  const ModelsInfo read = ReadModelsInfo(path);
  ASSERT_EQ(read.size(), 2u);
  EXPECT_FALSE(read.at(1).IsSymmetric());
  EXPECT_EQ(read.at(1).diameter_m, plain.diameter_m);
  EXPECT_EQ(read.at(1).min_m, plain.min_m);
  EXPECT_EQ(read.at(1).size_m, plain.size_m);
  const ModelInfo& s = read.at(11);
  EXPECT_TRUE(s.IsSymmetric());
  ASSERT_EQ(s.symmetries_discrete.size(), 1u);
  EXPECT_EQ(s.symmetries_discrete[0].rotation, flip.rotation);
  EXPECT_EQ(s.symmetries_discrete[0].translation, flip.translation);
  ASSERT_EQ(s.symmetries_continuous.size(), 1u);
  EXPECT_EQ(s.symmetries_continuous[0].axis, axis.axis);
  EXPECT_EQ(s.symmetries_continuous[0].offset_m, axis.offset_m);
  const std::string text = ReadRaw(path);
  EXPECT_NE(text.find("[-1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 12.5, 0.0, 0.0, "
                      "0.0, 1.0]"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("\"diameter\": 102.09865663"), std::string::npos) << text;
  EXPECT_LT(text.find("\"1\":"), text.find("\"11\":"));
}

TEST(ModelsInfo, RejectsMalformedSymmetries) {
  const fs::path path = testing::TempDir() / "models_info.json";
  const std::string base =
      R"("diameter": 100, "min_x": -1, "min_y": -1, "min_z": -1, "size_x": 2, "size_y": 2, "size_z": 2)";
  WriteRaw(path,
           "{\"4\": {" + base +
               R"(, "symmetries_discrete": [[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0]]}})");
  EXPECT_TRUE(
      ThrowsInputError([&] { ReadModelsInfo(path); }, path,
                       {"obj_id 4", "symmetries_discrete[0] must have 16 numbers, got 15"}));
  WriteRaw(path,
           "{\"4\": {" + base +
               R"(, "symmetries_discrete": [[2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]]}})");
  EXPECT_TRUE(ThrowsInputError([&] { ReadModelsInfo(path); }, path, {"is not a rotation"}));
  WriteRaw(path, "{\"4\": {" + base + R"(, "symmetries_continuous": [{"axis": [0, 0, 0],
    "offset": [0, 0, 0]}]}})");
  EXPECT_TRUE(ThrowsInputError([&] { ReadModelsInfo(path); }, path, {"axis must be non-zero"}));
  WriteRaw(path, R"({"4": {"min_x": -1, "min_y": -1, "min_z": -1, "size_x": 2, "size_y": 2,
    "size_z": 2}})");
  EXPECT_TRUE(ThrowsInputError([&] { ReadModelsInfo(path); }, path, {"missing key \"diameter\""}));
  WriteRaw(path, "{\"obj\": {" + base + "}}");
  EXPECT_TRUE(
      ThrowsInputError([&] { ReadModelsInfo(path); }, path, {"key \"obj\" is not a valid obj_id"}));
}

TEST(TestTargets, RoundTripsOneTargetPerLine) {
  const fs::path path = testing::TempDir() / "test_targets_bop19.json";
  const std::vector<TestTarget> targets = {{48, 1, 1, 1}, {48, 1, 15, 2}, {49, 3, 5, 1}};
  WriteTestTargets(targets, path);
  const std::vector<TestTarget> read = ReadTestTargets(path);
  ASSERT_EQ(read.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(read[i].scene_id, targets[i].scene_id);
    EXPECT_EQ(read[i].im_id, targets[i].im_id);
    EXPECT_EQ(read[i].obj_id, targets[i].obj_id);
    EXPECT_EQ(read[i].inst_count, targets[i].inst_count);
  }
  EXPECT_EQ(ReadRaw(path),
            "[\n"
            "  {\"im_id\": 1, \"inst_count\": 1, \"obj_id\": 1, \"scene_id\": 48},\n"
            "  {\"im_id\": 1, \"inst_count\": 2, \"obj_id\": 15, \"scene_id\": 48},\n"
            "  {\"im_id\": 3, \"inst_count\": 1, \"obj_id\": 5, \"scene_id\": 49}\n"
            "]\n");
}

TEST(TestTargets, RejectsMalformedTargets) {
  const fs::path path = testing::TempDir() / "test_targets_bop19.json";
  WriteRaw(path, R"([{"im_id": 1, "inst_count": 1, "obj_id": 1, "scene_id": 48},
                     {"im_id": 2, "inst_count": 0, "obj_id": 1, "scene_id": 48}])");
  EXPECT_TRUE(ThrowsInputError([&] { ReadTestTargets(path); }, path,
                               {"target 1", "inst_count = 0 must be >= 1"}));
  WriteRaw(path, R"([{"im_id": "2", "inst_count": 1, "obj_id": 1, "scene_id": 48}])");
  EXPECT_TRUE(ThrowsInputError([&] { ReadTestTargets(path); }, path,
                               {"target 0", "im_id must be an integer"}));
  WriteRaw(path, R"({"im_id": 1})");
  EXPECT_TRUE(ThrowsInputError([&] { ReadTestTargets(path); }, path, {"expected a list"}));
}

TEST(BopWriters, FailedWriteLeavesExistingFileAndNoTemporary) {
  const fs::path dir = testing::TempDir();
  const fs::path path = dir / "scene_gt.json";
  SceneGt good;
  good[0].push_back(BopGtInstance{1, Sim3d::Identity()});
  WriteSceneGt(good, path);
  const std::string before = ReadRaw(path);
  SceneGt bad = good;
  bad[1].push_back(BopGtInstance{2, Sim3d::Identity()});
  bad[1][0].cam_from_obj.translation.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(ThrowsInputError([&] { WriteSceneGt(bad, path); }, path,
                               {"im_id 1, gt 0", "cam_t_m2c is not finite"}));
  EXPECT_EQ(ReadRaw(path), before);
  EXPECT_EQ(ListDir(dir), std::vector<std::string>{"scene_gt.json"});
  // A target that cannot be replaced (a non-empty directory): the temporary is cleaned up.
  const fs::path blocked = dir / "blocked.json";
  fs::create_directories(blocked / "child");
  EXPECT_TRUE(ThrowsInputError([&] { WriteSceneGt(good, blocked); }, blocked, {"rename"}));
  EXPECT_EQ(ListDir(dir), (std::vector<std::string>{"blocked.json", "scene_gt.json"}));
  const fs::path missing_dir = dir / "no_such_dir" / "scene_gt.json";
  EXPECT_TRUE(ThrowsInputError([&] { WriteSceneGt(good, missing_dir); }, missing_dir,
                               {"output directory does not exist"}));
}

TEST(BopWriters, RefuseWhatReadersWouldReject) {
  const fs::path path = testing::TempDir() / "out.json";
  SceneCameras cameras;
  cameras[0].K = MakeK(-1, 500, 320, 240);
  EXPECT_TRUE(ThrowsInputError([&] { WriteSceneCamera(cameras, path); }, path, {"fx = -1"}));
  SceneGt gt;
  BopGtInstance scaled{1, Sim3d::Identity()};
  scaled.cam_from_obj.scale = 2.0;
  gt[0] = {scaled};
  EXPECT_TRUE(ThrowsInputError([&] { WriteSceneGt(gt, path); }, path, {"scale 2"}));
  gt[0][0].cam_from_obj.scale = 1.0;
  gt[0][0].cam_from_obj.rotation(0, 1) = 0.5;
  EXPECT_TRUE(ThrowsInputError([&] { WriteSceneGt(gt, path); }, path, {"not a rotation"}));
  gt.clear();
  gt[-1] = {};
  EXPECT_TRUE(ThrowsInputError([&] { WriteSceneGt(gt, path); }, path, {"im_id -1 is negative"}));
  EXPECT_FALSE(fs::exists(path));
}

TEST(BopPaths, BuildsBopLayoutPaths) {
  BopPaths paths;
  paths.root = "/data/lmo";
  paths.split = "test";
  EXPECT_EQ(paths.SceneDir(2), fs::path("/data/lmo/test/000002"));
  EXPECT_EQ(paths.SceneGtPath(2), fs::path("/data/lmo/test/000002/scene_gt.json"));
  EXPECT_EQ(paths.SceneCameraPath(2), fs::path("/data/lmo/test/000002/scene_camera.json"));
  EXPECT_EQ(paths.SceneGtInfoPath(2), fs::path("/data/lmo/test/000002/scene_gt_info.json"));
  EXPECT_EQ(paths.DepthPath(2, 13), fs::path("/data/lmo/test/000002/depth/000013.png"));
  EXPECT_EQ(paths.DepthPath(2, 13, "depth_vggt"),
            fs::path("/data/lmo/test/000002/depth_vggt/000013.png"));
  EXPECT_EQ(paths.MaskPath(2, 13, 4), fs::path("/data/lmo/test/000002/mask/000013_000004.png"));
  EXPECT_EQ(paths.MaskVisibPath(2, 13, 4),
            fs::path("/data/lmo/test/000002/mask_visib/000013_000004.png"));
  EXPECT_EQ(paths.ModelPath(5), fs::path("/data/lmo/models/obj_000005.ply"));
  EXPECT_EQ(paths.ModelPath(5, "models_eval"), fs::path("/data/lmo/models_eval/obj_000005.ply"));
  EXPECT_EQ(paths.ModelsInfoPath(), fs::path("/data/lmo/models/models_info.json"));
  EXPECT_EQ(paths.TestTargetsPath(), fs::path("/data/lmo/test_targets_bop19.json"));
  EXPECT_EQ(paths.RgbPath(2, 13), fs::path("/data/lmo/test/000002/rgb/000013.png"));
}

TEST(BopPaths, PrefersPngThenJpgAndListsSceneFolders) {
  BopPaths paths;
  paths.root = testing::TempDir();
  paths.split = "test_primesense";
  const fs::path split = paths.root / "test_primesense";
  for (const char* name : {"000010", "000002", "000001", "00003", "abcdef", "0000011"}) {
    fs::create_directories(split / name / "rgb");
  }
  WriteRaw(split / "000123", "a file, not a scene");
  EXPECT_EQ(paths.SceneIds(), (std::vector<int>{1, 2, 10}));
  WriteRaw(split / "000001" / "rgb" / "000005.jpg", "x");
  EXPECT_EQ(paths.RgbPath(1, 5), split / "000001" / "rgb" / "000005.jpg");
  WriteRaw(split / "000001" / "rgb" / "000005.png", "x");
  EXPECT_EQ(paths.RgbPath(1, 5), split / "000001" / "rgb" / "000005.png");
  paths.split = "val";
  EXPECT_TRUE(
      ThrowsInputError([&] { paths.SceneIds(); }, paths.root / "val", {"split folder not found"}));
}

}  // namespace
}  // namespace grcpose
