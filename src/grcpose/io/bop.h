#pragma once

// BOP dataset files (https://github.com/thodan/bop_toolkit conventions, see
// ../shared/docs/METRICS.md). Everything in memory is metres; millimetres are converted here.
// Every malformed file throws InputError naming the file and what is wrong.

#include <array>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "grcpose/geometry/camera.h"
#include "grcpose/geometry/sim3.h"

namespace grcpose {

struct BopCamera {
  Mat3 K = Mat3::Identity();
  double depth_scale = 1.0;             // depth in mm = png value * depth_scale
  std::optional<Sim3d> cam_from_world;  // cam_R_w2c / cam_t_w2c (t converted to metres)
};
using SceneCameras = std::map<int, BopCamera>;  // im_id -> camera

struct BopGtInstance {
  int obj_id = 0;
  Sim3d cam_from_obj;  // cam_R_m2c / cam_t_m2c (metres), scale 1
};
using SceneGt = std::map<int, std::vector<BopGtInstance>>;  // im_id -> instances (gt_id = index)

struct BopGtInfo {
  std::array<int, 4> bbox_obj{-1, -1, -1, -1};  // x, y, w, h (pixels)
  std::array<int, 4> bbox_visib{-1, -1, -1, -1};
  int px_count_all = 0, px_count_valid = 0, px_count_visib = 0;
  double visib_fract = 0.0;
};
using SceneGtInfo = std::map<int, std::vector<BopGtInfo>>;

struct ContinuousSymmetry {
  Vec3 axis = Vec3::UnitZ();
  Vec3 offset_m = Vec3::Zero();
};
struct ModelInfo {
  double diameter_m = 0.0;
  Vec3 min_m = Vec3::Zero(), size_m = Vec3::Zero();
  std::vector<Sim3d> symmetries_discrete;  // 4x4 rigid transforms, t in metres
  std::vector<ContinuousSymmetry> symmetries_continuous;
  bool IsSymmetric() const {
    return !symmetries_discrete.empty() || !symmetries_continuous.empty();
  }
};
using ModelsInfo = std::map<int, ModelInfo>;  // obj_id -> info

struct TestTarget {
  int scene_id = 0, im_id = 0, obj_id = 0, inst_count = 1;
};

// One row of a BOP results CSV: scene_id,im_id,obj_id,score,R,t,time.
struct PoseEstimate {
  int scene_id = 0, im_id = 0, obj_id = 0;
  double score = 0.0;
  Sim3d cam_from_obj;  // metres; scale 1 when written
  double time_s = -1.0;
};

// Throws InputError for any malformed entry; with `invalid_frames`, an entry whose values are
// invalid (intrinsics, depth_scale, pose) is left out and its error recorded there instead
// (the file's structure must still be valid), so one bad frame does not lose the scene.
// The recorded error is the reason only ("im_id 5: cam_K ..."); the path is the file.
SceneCameras ReadSceneCamera(const std::filesystem::path& path,
                             std::map<int, std::string>* invalid_frames = nullptr);
void WriteSceneCamera(const SceneCameras& cameras, const std::filesystem::path& path);
SceneGt ReadSceneGt(const std::filesystem::path& path);
void WriteSceneGt(const SceneGt& gt, const std::filesystem::path& path);
SceneGtInfo ReadSceneGtInfo(const std::filesystem::path& path);
void WriteSceneGtInfo(const SceneGtInfo& info, const std::filesystem::path& path);
ModelsInfo ReadModelsInfo(const std::filesystem::path& path);
void WriteModelsInfo(const ModelsInfo& info, const std::filesystem::path& path);
std::vector<TestTarget> ReadTestTargets(const std::filesystem::path& path);
void WriteTestTargets(const std::vector<TestTarget>& targets, const std::filesystem::path& path);

// Results CSV. Reading validates every line (7 fields, numeric values, R = 9 numbers, t = 3,
// one time per image, no blank line) and names the line number in the InputError. Times of one
// image (scene_id, im_id) must agree within 1 ms, the BOP toolkit's tolerance. Writing writes
// the rigid part (rotation, translation) of cam_from_obj; its scale is not representable.
//
// All readers check rotations (||R^T R - I||_F <= 1e-2, det > 0) and snap them onto SO(3);
// all writers refuse what the readers would reject (non-finite numbers, bad K, negative ids,
// non-unit scale in GT, camera and symmetry transforms) and write atomically.
std::vector<PoseEstimate> ReadResultsCsv(const std::filesystem::path& path);
// The same on the text of a file already in memory; path names it in errors.
std::vector<PoseEstimate> ParseResultsCsv(std::string_view text, const std::filesystem::path& path);
void WriteResultsCsv(const std::vector<PoseEstimate>& estimates, const std::filesystem::path& path);

// Layout of one BOP split: <root>/<split>/<scene_id:06d>/{rgb,depth,mask,mask_visib}/...
struct BopPaths {
  std::filesystem::path root;  // dataset folder holding models/, models_info.json, <split>/
  std::string split = "test";
  std::filesystem::path SceneDir(int scene_id) const;
  std::filesystem::path SceneCameraPath(int scene_id) const;  // scene_camera.json
  std::filesystem::path SceneGtPath(int scene_id) const;      // scene_gt.json
  std::filesystem::path SceneGtInfoPath(int scene_id) const;  // scene_gt_info.json
  std::filesystem::path RgbPath(int scene_id,
                                int im_id) const;  // rgb/{im:06d}.png (or .jpg if present)
  std::filesystem::path DepthPath(int scene_id, int im_id, const std::string& dir = "depth") const;
  std::filesystem::path MaskPath(int scene_id, int im_id, int gt_id) const;       // mask/
  std::filesystem::path MaskVisibPath(int scene_id, int im_id, int gt_id) const;  // mask_visib/
  std::filesystem::path ModelPath(int obj_id, const std::string& models_dir = "models") const;
  std::filesystem::path ModelsInfoPath(const std::string& models_dir = "models") const;
  std::filesystem::path TestTargetsPath() const;  // <root>/test_targets_bop19.json
  // Sorted ids of the scene folders of the split (names of exactly 6 digits); InputError when
  // <root>/<split> is not a folder.
  std::vector<int> SceneIds() const;
};

}  // namespace grcpose
