#include "grcpose/track/object_model.h"

#include <chrono>

#include "grcpose/core/error.h"
#include "grcpose/track/tracker.h"

namespace grcpose {

std::string ObjectModelOptions::Validate() const {
  if (!model_from_mesh.AllFinite() || !(model_from_mesh.scale > 0)) {
    return "model_from_mesh must be a finite similarity with positive scale";
  }
  if (object_diameter_m && !(*object_diameter_m > 0)) {
    return "object_diameter_m must be a positive number of metres";
  }
  if (features_dir.has_value() != template_features_dir.has_value()) {
    return "features_dir and template_features_dir must be given together";
  }
  if (descriptor_threads < 1) return "descriptor_threads must be >= 1";
  return templates.Validate();
}

std::shared_ptr<const ObjectModel> ObjectModel::FromMesh(const std::filesystem::path& mesh_path,
                                                         const ObjectModelOptions& options) {
  if (const std::string e = options.Validate(); !e.empty()) throw OptionsError(e);
  return FromMesh(LoadMesh(mesh_path), options, mesh_path);
}

std::shared_ptr<const ObjectModel> ObjectModel::FromMesh(Mesh mesh, const ObjectModelOptions& options,
                                                         const std::filesystem::path& source) {
  if (const std::string e = options.Validate(); !e.empty()) throw OptionsError(e);
  const auto t0 = std::chrono::steady_clock::now();
  std::shared_ptr<ObjectModel> model(new ObjectModel());
  model->options_ = options;
  // Metric CAD is converted to metres first; a generated mesh keeps its own units.
  Sim3d model_from_mesh = options.model_from_mesh;
  if (options.kind == MeshKind::kMetricCad) {
    TransformMesh(mesh, Sim3d{Mat3::Identity(), Vec3::Zero(), model_from_mesh.scale});
    model_from_mesh = Sim3d{model_from_mesh.rotation, model_from_mesh.translation, 1.0};
  }
  OnboardingOptions onboarding;
  onboarding.seed = options.seed;
  onboarding.chart_json = options.chart_json;
  if (options.kind == MeshKind::kGenerated) onboarding.object_diameter_m = options.object_diameter_m;
  model->object_ = OnboardMesh(std::move(mesh), onboarding, source);
  model->model_from_obj_ = model_from_mesh * model->object_.obj_from_mesh.Inverse();

  if (options.features_dir) {
    model->extractor_ =
        std::make_unique<NpyDescriptorExtractor>(NpyDescriptorOptions{*options.features_dir, 0});
    model->template_extractor_ = std::make_unique<NpyDescriptorExtractor>(
        NpyDescriptorOptions{*options.template_features_dir, 0});
  } else {
    BuiltinDescriptorOptions descriptor_options;
    descriptor_options.num_threads = options.descriptor_threads;
    model->extractor_ = std::make_unique<BuiltinDescriptorExtractor>(descriptor_options);
  }
  const DescriptorExtractor& template_extractor =
      model->template_extractor_ ? *model->template_extractor_ : *model->extractor_;
  model->bank_ = TemplateBank::Build(model->object_, template_extractor, options.templates);
  model->build_seconds_ =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return model;
}

Sim3d ObjectModel::CamFromModel(const Sim3d& cam_from_obj) const {
  const Sim3d cam_from_model = cam_from_obj * model_from_obj_.Inverse();
  return Sim3d{cam_from_model.rotation, cam_from_model.translation, 1.0};
}

TrackerOptions DeriveTrackerOptions(const ObjectModel& model, DepthKind depth,
                                    const TrackerOptions& base) {
  TrackerOptions options = base;
  options.frame.metric_scale = model.metric() || depth == DepthKind::kNone;
  options.frame.seed = model.options().seed;
  options.motion.seed = model.options().seed;
  return options;
}

}  // namespace grcpose
