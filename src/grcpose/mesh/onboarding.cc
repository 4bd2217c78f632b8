#include "grcpose/mesh/onboarding.h"

#include <cmath>
#include <fstream>
#include <new>
#include <nlohmann/json.hpp>
#include <string>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"

namespace grcpose {
namespace {

// Largest deviation |R^T R - I| accepted before projecting onto SO(3): tolerates rotations
// printed with ~4 significant digits, rejects anything that is not meant as a rotation.
constexpr double kOrthonormalTolerance = 1e-3;

std::vector<double> ReadNumbers(const nlohmann::json& root, const std::filesystem::path& path,
                                const char* key, size_t expected_size) {
  if (!root.contains(key)) throw InputError(path, std::string("missing key '") + key + "'");
  const nlohmann::json& value = root.at(key);
  if (!value.is_array() || value.size() != expected_size) {
    throw InputError(path, std::string("key '") + key + "' must be an array of " +
                               std::to_string(expected_size) + " numbers");
  }
  std::vector<double> numbers;
  for (const nlohmann::json& item : value) {
    if (!item.is_number()) {
      throw InputError(path, std::string("key '") + key + "' holds a non-number");
    }
    const double x = item.get<double>();
    if (!std::isfinite(x)) {
      throw InputError(path, std::string("key '") + key + "' holds a non-finite number");
    }
    numbers.push_back(x);
  }
  return numbers;
}

}  // namespace

std::string OnboardingOptions::Validate() const {
  if (num_surface_points <= 0) return "num_surface_points must be positive";
  if (object_diameter_m.has_value() &&
      !(std::isfinite(*object_diameter_m) && *object_diameter_m > 0.0)) {
    return "object_diameter_m must be a positive finite number of metres";
  }
  if (chart_json.has_value() && chart_json->empty()) return "chart_json must name a file";
  if (chart_json.has_value() && object_diameter_m.has_value()) {
    // The chart file fixes the scale; a diameter prior on top would be silently ignored.
    return "set at most one of object_diameter_m and chart_json (the chart carries the scale)";
  }
  return {};
}

Sim3d DefaultOnboardingChart(const Mesh& mesh, const OnboardingOptions& options) {
  const Eigen::AlignedBox3d box = MeshBoundingBox(mesh);
  if (box.isEmpty()) throw InputError({}, "cannot build an onboarding chart: mesh has no vertices");
  Sim3d obj_from_mesh;
  if (options.object_diameter_m.has_value()) {
    const double diameter = MeshDiameter(mesh);
    if (!(diameter > 0.0)) {
      throw InputError({}, "cannot scale the onboarding chart: mesh diameter is zero");
    }
    obj_from_mesh.scale = *options.object_diameter_m / diameter;
  }
  // Eq. A1 with R_on = I: the bounding-box centre goes to the object origin.
  obj_from_mesh.translation = -obj_from_mesh.scale * box.center();
  return obj_from_mesh;
}

Sim3d ReadSimilarityJson(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open similarity JSON");
  // The file is a flat object; deeper nesting is damage (and printing it would recurse).
  constexpr int kMaxDepth = 8;
  const auto limit_depth = [&path](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
    if (depth > kMaxDepth) throw InputError(path, "invalid JSON: nested too deeply");
    return true;
  };
  nlohmann::json root;
  try {
    root = nlohmann::json::parse(in, limit_depth);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("invalid JSON: ") + e.what());
  } catch (const std::bad_alloc&) {
    throw InputError(path, "similarity JSON too large for the available memory");
  }
  if (!root.is_object()) throw InputError(path, "similarity JSON must be an object");

  Sim3d b_from_a;
  if (!root.contains("scale")) throw InputError(path, "missing key 'scale'");
  const nlohmann::json& scale = root.at("scale");
  if (!scale.is_number()) throw InputError(path, "key 'scale' must be a number");
  b_from_a.scale = scale.get<double>();
  if (!std::isfinite(b_from_a.scale) || !(b_from_a.scale > 0.0)) {
    throw InputError(path, "key 'scale' must be positive and finite");
  }

  const std::vector<double> r = ReadNumbers(root, path, "rotation", 9);
  Mat3 rotation;
  rotation << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];  // row-major
  const double deviation =
      (rotation.transpose() * rotation - Mat3::Identity()).cwiseAbs().maxCoeff();
  if (deviation > kOrthonormalTolerance) {
    throw InputError(path, "key 'rotation' is not orthonormal (|R^T R - I| = " +
                               std::to_string(deviation) + ")");
  }
  if (rotation.determinant() < 0.0) {
    throw InputError(path, "key 'rotation' is a reflection (det < 0), not a rotation");
  }
  b_from_a.rotation = ProjectToSo3(rotation);

  const std::vector<double> t = ReadNumbers(root, path, "translation_m", 3);
  b_from_a.translation = Vec3(t[0], t[1], t[2]);
  return b_from_a;
}

void WriteSimilarityJson(const Sim3d& b_from_a, const std::filesystem::path& path) {
  if (!b_from_a.AllFinite() || !(b_from_a.scale > 0.0)) {
    throw InputError(path, "refusing to write a non-finite or non-positive-scale similarity");
  }
  nlohmann::json root;
  root["scale"] = b_from_a.scale;
  nlohmann::json rotation = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rotation.push_back(b_from_a.rotation(r, c));
  }
  root["rotation"] = rotation;
  root["translation_m"] = {b_from_a.translation.x(), b_from_a.translation.y(),
                           b_from_a.translation.z()};
  // nlohmann prints doubles with round-trip precision.
  WriteFileAtomically(path, root.dump(2) + "\n");
}

OnboardedObject OnboardMesh(Mesh mesh, const OnboardingOptions& options,
                            const std::filesystem::path& source) {
  if (const std::string error = options.Validate(); !error.empty()) {
    throw OptionsError("onboarding options: " + error);
  }
  OnboardedObject object;
  object.cleaning = CleanMesh(mesh, source);
  object.obj_from_mesh = options.chart_json.has_value() ? ReadSimilarityJson(*options.chart_json)
                                                        : DefaultOnboardingChart(mesh, options);
  // x_i = s_on R_on x~_i + t_on (eq. A1).
  TransformMesh(mesh, object.obj_from_mesh);
  if (mesh.vertex_normals.size() != mesh.vertices.size()) ComputeVertexNormals(mesh);
  Rng rng(options.seed, 0, "onboarding.surface_samples");
  object.samples = SampleSurface(mesh, options.num_surface_points, rng);
  object.diameter_m = MeshDiameter(mesh);
  object.bbox = MeshBoundingBox(mesh);
  object.mesh = std::move(mesh);
  return object;
}

}  // namespace grcpose
