#include "grcpose/io/bop.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/io/io_util.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using nlohmann::ordered_json;
using namespace io_internal;

std::string Describe(const json& v) {
  std::string text = v.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return std::string(v.type_name()) + " " + text;
}

std::string Join(const std::string& where, const std::string& what) {
  return where.empty() ? what : where + ": " + what;
}

// Typed access to a parsed BOP JSON file; every failure is an InputError naming the file and
// the location inside it ("im_id 3, gt 0: cam_R_m2c must have 9 numbers, got 8").
class JsonReader {
 public:
  explicit JsonReader(const fs::path& path) : path_(path) {}

  [[noreturn]] void Fail(const std::string& where, const std::string& what) const {
    throw InputError(path_, Join(where, what));
  }

  void ExpectObject(const json& v, const std::string& where, const std::string& what) const {
    if (!v.is_object()) Fail(where, "expected " + what + " (a JSON object), got " + Describe(v));
  }

  const json& Member(const json& obj, const char* key, const std::string& where) const {
    ExpectObject(obj, where, "an object");
    const auto it = obj.find(key);
    if (it == obj.end()) Fail(where, std::string("missing key \"") + key + "\"");
    return *it;
  }

  double Number(const json& v, const std::string& name, const std::string& where) const {
    if (!v.is_number()) Fail(where, name + " is not a number (got " + Describe(v) + ")");
    const double d = v.get<double>();
    if (!std::isfinite(d)) Fail(where, name + " is not finite");
    return d;
  }

  int Int(const json& v, const std::string& name, const std::string& where, int min_value) const {
    if (!v.is_number_integer()) Fail(where, name + " must be an integer, got " + Describe(v));
    if (v.is_number_unsigned() && v.get<uint64_t>() > std::numeric_limits<int>::max()) {
      Fail(where, name + " is out of range");
    }
    const int64_t i = v.get<int64_t>();
    if (i < min_value || i > std::numeric_limits<int>::max()) {
      Fail(where, name + " = " + std::to_string(i) + " must be >= " + std::to_string(min_value));
    }
    return static_cast<int>(i);
  }

  std::vector<double> Numbers(const json& v, size_t n, const std::string& name,
                              const std::string& where) const {
    if (!v.is_array())
      Fail(where,
           name + " must be an array of " + std::to_string(n) + " numbers, got " + Describe(v));
    if (v.size() != n) {
      Fail(where,
           name + " must have " + std::to_string(n) + " numbers, got " + std::to_string(v.size()));
    }
    std::vector<double> out(n);
    for (size_t i = 0; i < n; ++i)
      out[i] = Number(v[i], name + "[" + std::to_string(i) + "]", where);
    return out;
  }

  Mat3 Rotation(const json& v, const std::string& name, const std::string& where) const {
    const std::vector<double> e = Numbers(v, 9, name, where);
    Mat3 r;
    r << e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8];  // row-major
    const std::string why = CheckRotation(r);
    if (!why.empty()) Fail(where, name + " " + why);
    return CleanRotation(r);
  }

  Vec3 TranslationMm(const json& v, const std::string& name, const std::string& where) const {
    const std::vector<double> e = Numbers(v, 3, name, where);
    return Vec3(MmToM(e[0]), MmToM(e[1]), MmToM(e[2]));
  }

  // A map key such as "12": an id of decimal digits. kind names it in errors ("im_id").
  int Key(const std::string& key, const std::string& kind) const {
    int id = 0;
    if (!ParseNonNegativeInt(key, &id)) {
      Fail("", "key \"" + key + "\" is not a valid " + kind + " (a non-negative integer)");
    }
    return id;
  }

  // Iterates the members of an id-keyed top-level object, rejecting duplicate ids ("1", "01").
  template <typename Map, typename Fn>
  void ForEachId(const json& root, const std::string& kind, const std::string& what, Map* out,
                 Fn parse) const {
    ExpectObject(root, "", "an object mapping " + kind + " to " + what);
    for (auto it = root.begin(); it != root.end(); ++it) {
      const int id = Key(it.key(), kind);
      if (out->count(id) > 0) Fail("", "duplicate " + kind + " " + std::to_string(id));
      (*out)[id] = parse(it.value(), kind + " " + std::to_string(id));
    }
  }

 private:
  fs::path path_;
};

// The writing side: validates what it writes so that the readers accept every file written.
class JsonWriter {
 public:
  explicit JsonWriter(const fs::path& path) : path_(path) {}

  [[noreturn]] void Fail(const std::string& where, const std::string& what) const {
    throw InputError(path_, Join(where, what));
  }

  std::string Key(int id, const std::string& kind) const {
    if (id < 0) Fail("", kind + " " + std::to_string(id) + " is negative");
    return std::to_string(id);
  }

  ordered_json Number(double v, const std::string& name, const std::string& where) const {
    if (!std::isfinite(v)) Fail(where, name + " is not finite");
    return v;
  }

  ordered_json Numbers(const double* v, size_t n, const std::string& name,
                       const std::string& where) const {
    ordered_json a = ordered_json::array();
    for (size_t i = 0; i < n; ++i) a.push_back(Number(v[i], name, where));
    return a;
  }

  ordered_json Rotation(const Mat3& r, const std::string& name, const std::string& where) const {
    const std::string why = CheckRotation(r);
    if (!why.empty()) Fail(where, name + " " + why);
    const double e[9] = {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1),
                         r(1, 2), r(2, 0), r(2, 1), r(2, 2)};
    return Numbers(e, 9, name, where);
  }

  ordered_json TranslationMm(const Vec3& t, const std::string& name,
                             const std::string& where) const {
    if (!t.allFinite()) Fail(where, name + " is not finite");
    const double e[3] = {MToMm(t.x()), MToMm(t.y()), MToMm(t.z())};
    return Numbers(e, 3, name, where);
  }

  void RequireUnitScale(const Sim3d& s, const std::string& name, const std::string& where) const {
    if (!(std::abs(s.scale - 1.0) <= 1e-9)) {
      Fail(where, name + " has scale " + FormatDouble(s.scale) + "; BOP stores rigid transforms");
    }
  }

  void Write(const ordered_json& j) const { WriteFileAtomically(path_, DumpJson(j)); }

 private:
  fs::path path_;
};

}  // namespace

SceneCameras ReadSceneCamera(const fs::path& path, std::map<int, std::string>* invalid_frames) {
  const JsonReader r(path);
  const json root = ReadJsonFile(path);
  SceneCameras cameras;
  auto parse = [&](const json& cam, const std::string& where) {
    r.ExpectObject(cam, where, "a camera");
    BopCamera c;
    const std::vector<double> k = r.Numbers(r.Member(cam, "cam_K", where), 9, "cam_K", where);
    c.K << k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8];
    const std::string why = CheckIntrinsics(c.K);
    if (!why.empty()) r.Fail(where, "cam_K " + why);
    c.depth_scale = r.Number(r.Member(cam, "depth_scale", where), "depth_scale", where);
    if (!(c.depth_scale > 0)) r.Fail(where, "depth_scale must be > 0");
    const bool has_r = cam.contains("cam_R_w2c"), has_t = cam.contains("cam_t_w2c");
    if (has_r != has_t) r.Fail(where, "cam_R_w2c and cam_t_w2c must be given together");
    if (has_r) {
      Sim3d cam_from_world;
      cam_from_world.rotation = r.Rotation(cam["cam_R_w2c"], "cam_R_w2c", where);
      cam_from_world.translation = r.TranslationMm(cam["cam_t_w2c"], "cam_t_w2c", where);
      c.cam_from_world = cam_from_world;
    }
    return c;
  };
  std::vector<int> invalid_ids;
  r.ForEachId(root, "im_id", "cameras", &cameras, [&](const json& cam, const std::string& where) {
    if (invalid_frames == nullptr) return parse(cam, where);
    try {
      return parse(cam, where);
    } catch (const InputError& e) {
      const int im_id = std::stoi(where.substr(where.find(' ') + 1));
      (*invalid_frames)[im_id] = e.reason();
      invalid_ids.push_back(im_id);
      return BopCamera{};
    }
  });
  for (const int im_id : invalid_ids) cameras.erase(im_id);
  return cameras;
}

void WriteSceneCamera(const SceneCameras& cameras, const fs::path& path) {
  const JsonWriter w(path);
  ordered_json root = ordered_json::object();
  for (const auto& [im_id, c] : cameras) {
    const std::string key = w.Key(im_id, "im_id");
    const std::string where = "im_id " + key;
    const std::string why = CheckIntrinsics(c.K);
    if (!why.empty()) w.Fail(where, "cam_K " + why);
    if (!(std::isfinite(c.depth_scale) && c.depth_scale > 0)) {
      w.Fail(where, "depth_scale must be finite and > 0");
    }
    ordered_json cam = ordered_json::object();
    const Mat3& k = c.K;
    const double e[9] = {k(0, 0), k(0, 1), k(0, 2), k(1, 0), k(1, 1),
                         k(1, 2), k(2, 0), k(2, 1), k(2, 2)};
    cam["cam_K"] = w.Numbers(e, 9, "cam_K", where);
    if (c.cam_from_world) {
      w.RequireUnitScale(*c.cam_from_world, "cam_from_world", where);
      cam["cam_R_w2c"] = w.Rotation(c.cam_from_world->rotation, "cam_R_w2c", where);
      cam["cam_t_w2c"] = w.TranslationMm(c.cam_from_world->translation, "cam_t_w2c", where);
    }
    cam["depth_scale"] = c.depth_scale;
    root[key] = std::move(cam);
  }
  w.Write(root);
}

SceneGt ReadSceneGt(const fs::path& path) {
  const JsonReader r(path);
  const json root = ReadJsonFile(path);
  SceneGt gt;
  r.ForEachId(root, "im_id", "GT lists", &gt, [&](const json& list, const std::string& where) {
    if (!list.is_array()) r.Fail(where, "expected a list of GT instances, got " + Describe(list));
    std::vector<BopGtInstance> instances;
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string at = where + ", gt " + std::to_string(i);
      const json& g = list[i];
      r.ExpectObject(g, at, "a GT instance");
      BopGtInstance inst;
      inst.obj_id = r.Int(r.Member(g, "obj_id", at), "obj_id", at, 0);
      inst.cam_from_obj.rotation = r.Rotation(r.Member(g, "cam_R_m2c", at), "cam_R_m2c", at);
      inst.cam_from_obj.translation =
          r.TranslationMm(r.Member(g, "cam_t_m2c", at), "cam_t_m2c", at);
      instances.push_back(inst);
    }
    return instances;
  });
  return gt;
}

void WriteSceneGt(const SceneGt& gt, const fs::path& path) {
  const JsonWriter w(path);
  ordered_json root = ordered_json::object();
  for (const auto& [im_id, instances] : gt) {
    const std::string key = w.Key(im_id, "im_id");
    ordered_json list = ordered_json::array();
    for (size_t i = 0; i < instances.size(); ++i) {
      const std::string at = "im_id " + key + ", gt " + std::to_string(i);
      const BopGtInstance& inst = instances[i];
      if (inst.obj_id < 0) w.Fail(at, "obj_id is negative");
      w.RequireUnitScale(inst.cam_from_obj, "cam_from_obj", at);
      ordered_json g = ordered_json::object();
      g["cam_R_m2c"] = w.Rotation(inst.cam_from_obj.rotation, "cam_R_m2c", at);
      g["cam_t_m2c"] = w.TranslationMm(inst.cam_from_obj.translation, "cam_t_m2c", at);
      g["obj_id"] = inst.obj_id;
      list.push_back(std::move(g));
    }
    root[key] = std::move(list);
  }
  w.Write(root);
}

SceneGtInfo ReadSceneGtInfo(const fs::path& path) {
  const JsonReader r(path);
  const json root = ReadJsonFile(path);
  SceneGtInfo info;
  r.ForEachId(
      root, "im_id", "GT info lists", &info, [&](const json& list, const std::string& where) {
        if (!list.is_array()) r.Fail(where, "expected a list of GT info, got " + Describe(list));
        std::vector<BopGtInfo> out;
        for (size_t i = 0; i < list.size(); ++i) {
          const std::string at = where + ", gt " + std::to_string(i);
          const json& g = list[i];
          r.ExpectObject(g, at, "GT info");
          BopGtInfo gi;
          for (const auto& [name, box] :
               {std::pair<const char*, std::array<int, 4>*>{"bbox_obj", &gi.bbox_obj},
                {"bbox_visib", &gi.bbox_visib}}) {
            const json& b = r.Member(g, name, at);
            if (!b.is_array() || b.size() != 4) {
              r.Fail(at, std::string(name) + " must be an array of 4 integers, got " + Describe(b));
            }
            for (size_t c = 0; c < 4; ++c) {
              (*box)[c] = r.Int(b[c], std::string(name) + "[" + std::to_string(c) + "]", at,
                                std::numeric_limits<int>::min());
            }
          }
          gi.px_count_all = r.Int(r.Member(g, "px_count_all", at), "px_count_all", at, 0);
          gi.px_count_valid = r.Int(r.Member(g, "px_count_valid", at), "px_count_valid", at, 0);
          gi.px_count_visib = r.Int(r.Member(g, "px_count_visib", at), "px_count_visib", at, 0);
          gi.visib_fract = r.Number(r.Member(g, "visib_fract", at), "visib_fract", at);
          if (gi.visib_fract < 0 || gi.visib_fract > 1) r.Fail(at, "visib_fract must be in [0, 1]");
          out.push_back(gi);
        }
        return out;
      });
  return info;
}

void WriteSceneGtInfo(const SceneGtInfo& info, const fs::path& path) {
  const JsonWriter w(path);
  ordered_json root = ordered_json::object();
  for (const auto& [im_id, list] : info) {
    const std::string key = w.Key(im_id, "im_id");
    ordered_json out = ordered_json::array();
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string at = "im_id " + key + ", gt " + std::to_string(i);
      const BopGtInfo& gi = list[i];
      if (gi.px_count_all < 0 || gi.px_count_valid < 0 || gi.px_count_visib < 0) {
        w.Fail(at, "pixel counts must be >= 0");
      }
      if (!(gi.visib_fract >= 0 && gi.visib_fract <= 1)) w.Fail(at, "visib_fract not in [0, 1]");
      ordered_json g = ordered_json::object();
      g["bbox_obj"] = gi.bbox_obj;
      g["bbox_visib"] = gi.bbox_visib;
      g["px_count_all"] = gi.px_count_all;
      g["px_count_valid"] = gi.px_count_valid;
      g["px_count_visib"] = gi.px_count_visib;
      g["visib_fract"] = gi.visib_fract;
      out.push_back(std::move(g));
    }
    root[key] = std::move(out);
  }
  w.Write(root);
}

ModelsInfo ReadModelsInfo(const fs::path& path) {
  const JsonReader r(path);
  const json root = ReadJsonFile(path);
  ModelsInfo models;
  r.ForEachId(root, "obj_id", "model info", &models, [&](const json& m, const std::string& where) {
    r.ExpectObject(m, where, "model info");
    ModelInfo info;
    info.diameter_m = MmToM(r.Number(r.Member(m, "diameter", where), "diameter", where));
    if (!(info.diameter_m > 0)) r.Fail(where, "diameter must be > 0");
    const char* axes[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a) {
      const std::string min_key = std::string("min_") + axes[a];
      const std::string size_key = std::string("size_") + axes[a];
      info.min_m[a] = MmToM(r.Number(r.Member(m, min_key.c_str(), where), min_key, where));
      info.size_m[a] = MmToM(r.Number(r.Member(m, size_key.c_str(), where), size_key, where));
      if (info.size_m[a] < 0) r.Fail(where, size_key + " must be >= 0");
    }
    if (m.contains("symmetries_discrete")) {
      const json& list = m["symmetries_discrete"];
      if (!list.is_array()) {
        r.Fail(where, "symmetries_discrete must be a list, got " + Describe(list));
      }
      for (size_t i = 0; i < list.size(); ++i) {
        const std::string name = "symmetries_discrete[" + std::to_string(i) + "]";
        // Row-major 4x4 [R t; 0 0 0 1], t in mm.
        const std::vector<double> e = r.Numbers(list[i], 16, name, where);
        if (e[12] != 0 || e[13] != 0 || e[14] != 0 || e[15] != 1) {
          r.Fail(where, name + " last row must be [0, 0, 0, 1]");
        }
        Mat3 rot;
        rot << e[0], e[1], e[2], e[4], e[5], e[6], e[8], e[9], e[10];
        const std::string why = CheckRotation(rot);
        if (!why.empty()) r.Fail(where, name + " rotation " + why);
        Sim3d s;
        s.rotation = CleanRotation(rot);
        s.translation = Vec3(MmToM(e[3]), MmToM(e[7]), MmToM(e[11]));
        info.symmetries_discrete.push_back(s);
      }
    }
    if (m.contains("symmetries_continuous")) {
      const json& list = m["symmetries_continuous"];
      if (!list.is_array()) {
        r.Fail(where, "symmetries_continuous must be a list, got " + Describe(list));
      }
      for (size_t i = 0; i < list.size(); ++i) {
        const std::string at = where + ", symmetries_continuous[" + std::to_string(i) + "]";
        ContinuousSymmetry c;
        const std::vector<double> axis = r.Numbers(r.Member(list[i], "axis", at), 3, "axis", at);
        c.axis = Vec3(axis[0], axis[1], axis[2]);
        if (!(c.axis.norm() > 0)) r.Fail(at, "axis must be non-zero");
        c.offset_m = r.TranslationMm(r.Member(list[i], "offset", at), "offset", at);
        info.symmetries_continuous.push_back(c);
      }
    }
    return info;
  });
  return models;
}

void WriteModelsInfo(const ModelsInfo& models, const fs::path& path) {
  const JsonWriter w(path);
  ordered_json root = ordered_json::object();
  for (const auto& [obj_id, info] : models) {
    const std::string key = w.Key(obj_id, "obj_id");
    const std::string where = "obj_id " + key;
    if (!(std::isfinite(info.diameter_m) && info.diameter_m > 0)) {
      w.Fail(where, "diameter must be finite and > 0");
    }
    if (!info.min_m.allFinite() || !info.size_m.allFinite() || (info.size_m.array() < 0).any()) {
      w.Fail(where, "min and size must be finite, size >= 0");
    }
    ordered_json m = ordered_json::object();
    m["diameter"] = MToMm(info.diameter_m);
    m["min_x"] = MToMm(info.min_m.x());
    m["min_y"] = MToMm(info.min_m.y());
    m["min_z"] = MToMm(info.min_m.z());
    m["size_x"] = MToMm(info.size_m.x());
    m["size_y"] = MToMm(info.size_m.y());
    m["size_z"] = MToMm(info.size_m.z());
    if (!info.symmetries_continuous.empty()) {
      ordered_json list = ordered_json::array();
      for (size_t i = 0; i < info.symmetries_continuous.size(); ++i) {
        const std::string at = where + ", symmetries_continuous[" + std::to_string(i) + "]";
        const ContinuousSymmetry& c = info.symmetries_continuous[i];
        if (!c.axis.allFinite() || !(c.axis.norm() > 0)) w.Fail(at, "axis must be non-zero");
        ordered_json s = ordered_json::object();
        s["axis"] = w.Numbers(c.axis.data(), 3, "axis", at);
        s["offset"] = w.TranslationMm(c.offset_m, "offset", at);
        list.push_back(std::move(s));
      }
      m["symmetries_continuous"] = std::move(list);
    }
    if (!info.symmetries_discrete.empty()) {
      ordered_json list = ordered_json::array();
      for (size_t i = 0; i < info.symmetries_discrete.size(); ++i) {
        const std::string name = "symmetries_discrete[" + std::to_string(i) + "]";
        const Sim3d& s = info.symmetries_discrete[i];
        w.RequireUnitScale(s, name, where);
        const std::string why = CheckRotation(s.rotation);
        if (!why.empty()) w.Fail(where, name + " rotation " + why);
        if (!s.translation.allFinite()) w.Fail(where, name + " translation is not finite");
        const Mat3& rot = s.rotation;
        const double e[16] = {rot(0, 0), rot(0, 1), rot(0, 2), MToMm(s.translation.x()),
                              rot(1, 0), rot(1, 1), rot(1, 2), MToMm(s.translation.y()),
                              rot(2, 0), rot(2, 1), rot(2, 2), MToMm(s.translation.z()),
                              0.0,       0.0,       0.0,       1.0};
        list.push_back(w.Numbers(e, 16, name, where));
      }
      m["symmetries_discrete"] = std::move(list);
    }
    root[key] = std::move(m);
  }
  w.Write(root);
}

std::vector<TestTarget> ReadTestTargets(const fs::path& path) {
  const JsonReader r(path);
  const json root = ReadJsonFile(path);
  if (!root.is_array()) r.Fail("", "expected a list of targets, got " + Describe(root));
  std::vector<TestTarget> targets;
  targets.reserve(root.size());
  for (size_t i = 0; i < root.size(); ++i) {
    const std::string at = "target " + std::to_string(i);
    const json& t = root[i];
    r.ExpectObject(t, at, "a target");
    TestTarget target;
    target.scene_id = r.Int(r.Member(t, "scene_id", at), "scene_id", at, 0);
    target.im_id = r.Int(r.Member(t, "im_id", at), "im_id", at, 0);
    target.obj_id = r.Int(r.Member(t, "obj_id", at), "obj_id", at, 0);
    target.inst_count = r.Int(r.Member(t, "inst_count", at), "inst_count", at, 1);
    targets.push_back(target);
  }
  return targets;
}

void WriteTestTargets(const std::vector<TestTarget>& targets, const fs::path& path) {
  const JsonWriter w(path);
  ordered_json root = ordered_json::array();
  for (size_t i = 0; i < targets.size(); ++i) {
    const TestTarget& t = targets[i];
    if (t.scene_id < 0 || t.im_id < 0 || t.obj_id < 0 || t.inst_count < 1) {
      w.Fail("target " + std::to_string(i), "ids must be >= 0 and inst_count >= 1");
    }
    ordered_json o = ordered_json::object();
    o["im_id"] = t.im_id;
    o["inst_count"] = t.inst_count;
    o["obj_id"] = t.obj_id;
    o["scene_id"] = t.scene_id;
    root.push_back(std::move(o));
  }
  w.Write(root);
}

namespace {

std::string Id6(int id) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d", id);
  return buf;
}

}  // namespace

fs::path BopPaths::SceneDir(int scene_id) const { return root / split / Id6(scene_id); }
fs::path BopPaths::SceneCameraPath(int scene_id) const {
  return SceneDir(scene_id) / "scene_camera.json";
}
fs::path BopPaths::SceneGtPath(int scene_id) const { return SceneDir(scene_id) / "scene_gt.json"; }
fs::path BopPaths::SceneGtInfoPath(int scene_id) const {
  return SceneDir(scene_id) / "scene_gt_info.json";
}

fs::path BopPaths::RgbPath(int scene_id, int im_id) const {
  const fs::path png = SceneDir(scene_id) / "rgb" / (Id6(im_id) + ".png");
  if (fs::exists(png)) return png;
  const fs::path jpg = SceneDir(scene_id) / "rgb" / (Id6(im_id) + ".jpg");
  if (fs::exists(jpg)) return jpg;
  return png;  // neither exists: the reader reports the .png as missing
}

fs::path BopPaths::DepthPath(int scene_id, int im_id, const std::string& dir) const {
  return SceneDir(scene_id) / dir / (Id6(im_id) + ".png");
}

fs::path BopPaths::MaskPath(int scene_id, int im_id, int gt_id) const {
  return SceneDir(scene_id) / "mask" / (Id6(im_id) + "_" + Id6(gt_id) + ".png");
}

fs::path BopPaths::MaskVisibPath(int scene_id, int im_id, int gt_id) const {
  return SceneDir(scene_id) / "mask_visib" / (Id6(im_id) + "_" + Id6(gt_id) + ".png");
}

fs::path BopPaths::ModelPath(int obj_id, const std::string& models_dir) const {
  return root / models_dir / ("obj_" + Id6(obj_id) + ".ply");
}

fs::path BopPaths::ModelsInfoPath(const std::string& models_dir) const {
  return root / models_dir / "models_info.json";
}

fs::path BopPaths::TestTargetsPath() const { return root / "test_targets_bop19.json"; }

std::vector<int> BopPaths::SceneIds() const {
  const fs::path dir = root / split;
  if (!fs::is_directory(dir)) throw InputError(dir, "split folder not found");
  std::vector<int> ids;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_directory()) continue;
    const std::string name = entry.path().filename().string();
    int id = 0;
    if (name.size() == 6 && ParseNonNegativeInt(name, &id)) ids.push_back(id);
  }
  std::sort(ids.begin(), ids.end());
  return ids;
}

}  // namespace grcpose
