#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "grcpose/features/descriptor.h"
#include "grcpose/features/template_bank.h"
#include "grcpose/mesh/onboarding.h"
#include "grcpose/track/observation.h"

namespace grcpose {

struct TrackerOptions;

// What the mesh is (paper: the generated-mesh lane against the metric-CAD control lane).
enum class MeshKind {
  kMetricCad,  // metric model: poses have scale 1 (model_from_mesh's scale converts its units)
  kGenerated,  // image-to-3D mesh in an arbitrary frame and scale: scale estimated from depth
};

struct ObjectModelOptions {
  MeshKind kind = MeshKind::kGenerated;
  // x_model (metres) = s R x_mesh + t: the frame output poses are expressed in (cam_from_model).
  // For metric CAD its scale converts the file's units to metres (0.001 for BOP millimetres).
  Sim3d model_from_mesh;
  // RGB-only scale prior for a generated mesh: the onboarding chart makes the object's diameter
  // this many metres (without it, the mesh's own size is read as metres).
  std::optional<double> object_diameter_m;
  std::optional<std::filesystem::path> chart_json;  // obj_from_mesh from a file (OnboardingOptions)
  // Descriptors: the built-in extractor, or .npy maps written by an external model (both
  // directories: the frames' maps {im:06d}.npy and the template views' maps {view:06d}.npy).
  std::optional<std::filesystem::path> features_dir, template_features_dir;
  // Workers of the built-in extractor and of the template bank build (results do not depend on it).
  int descriptor_threads = 1;
  TemplateBankOptions templates;
  uint64_t seed = 0;
  // When set, FromMesh(path) loads the model from this file if it was written for the same mesh
  // bytes and options (else, or when it is damaged, it builds and rewrites it). Not used with
  // .npy descriptor maps (their files are not part of the key).
  std::optional<std::filesystem::path> cache_path;
  std::string Validate() const;
};

// An object ready to be tracked, built once and shared (immutable) by any number of trackers
// and threads: the onboarded mesh, its template bank and the descriptor extractor.
class ObjectModel {
 public:
  // Loads, cleans and onboards the mesh, then renders its template bank. Throws InputError
  // (bad mesh or descriptor files) or OptionsError.
  static std::shared_ptr<const ObjectModel> FromMesh(const std::filesystem::path& mesh_path,
                                                     const ObjectModelOptions& options = {});
  // The same from a mesh already in memory (`source` only names it in errors).
  static std::shared_ptr<const ObjectModel> FromMesh(Mesh mesh, const ObjectModelOptions& options,
                                                     const std::filesystem::path& source = {});

  const OnboardedObject& object() const { return object_; }
  const TemplateBank& bank() const { return bank_; }
  const DescriptorExtractor& extractor() const { return *extractor_; }
  const ObjectModelOptions& options() const { return options_; }
  bool metric() const { return options_.kind == MeshKind::kMetricCad; }
  // x_model = model_from_obj * x_obj: output poses cam_from_model = cam_from_obj * obj_from_model.
  const Sim3d& model_from_obj() const { return model_from_obj_; }
  Sim3d CamFromModel(const Sim3d& cam_from_obj) const;
  double build_seconds() const { return build_seconds_; }  // the one-off cost of FromMesh
  bool loaded_from_cache() const { return loaded_from_cache_; }

 private:
  ObjectModel() = default;
  void MakeExtractors();
  static std::string CacheKey(const std::filesystem::path& mesh_path,
                              const ObjectModelOptions& options);
  static std::shared_ptr<const ObjectModel> LoadCache(const ObjectModelOptions& options,
                                                      const std::string& key);
  void WriteCache(const std::string& key) const;

  ObjectModelOptions options_;
  OnboardedObject object_;
  std::unique_ptr<DescriptorExtractor> extractor_, template_extractor_;
  TemplateBank bank_;
  Sim3d model_from_obj_;
  double build_seconds_ = 0;
  bool loaded_from_cache_ = false;
};

// The lane policy: tracker options for a model and the scene geometry its frames carry. Metric
// CAD, or any mesh without depth, keeps the scale fixed (RGB only: scale from the prior); a
// generated mesh with measured or proxy depth estimates it. Seeds come from the model options.
TrackerOptions DeriveTrackerOptions(const ObjectModel& model, DepthKind depth,
                                    const TrackerOptions& base);

}  // namespace grcpose
