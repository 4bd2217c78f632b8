#include "grcpose/track/object_model.h"

#include <fmt/format.h>

#include <chrono>
#include <fstream>
#include <iterator>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/binary_io.h"
#include "grcpose/core/error.h"
#include "grcpose/core/rng.h"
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
  if (!options.cache_path || options.features_dir) {
    return FromMesh(LoadMesh(mesh_path), options, mesh_path);
  }
  const std::string key = CacheKey(mesh_path, options);
  if (auto cached = LoadCache(options, key)) return cached;
  auto model = FromMesh(LoadMesh(mesh_path), options, mesh_path);
  model->WriteCache(key);
  return model;
}

std::shared_ptr<const ObjectModel> ObjectModel::FromMesh(Mesh mesh,
                                                         const ObjectModelOptions& options,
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
  if (options.kind == MeshKind::kGenerated)
    onboarding.object_diameter_m = options.object_diameter_m;
  model->object_ = OnboardMesh(std::move(mesh), onboarding, source);
  model->model_from_obj_ = model_from_mesh * model->object_.obj_from_mesh.Inverse();

  model->MakeExtractors();
  const DescriptorExtractor& template_extractor =
      model->template_extractor_ ? *model->template_extractor_ : *model->extractor_;
  TemplateBankOptions templates = options.templates;
  templates.num_threads = std::max(templates.num_threads, options.descriptor_threads);
  model->bank_ = TemplateBank::Build(model->object_, template_extractor, templates);
  model->build_seconds_ =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return model;
}

void ObjectModel::MakeExtractors() {
  if (options_.features_dir) {
    extractor_ =
        std::make_unique<NpyDescriptorExtractor>(NpyDescriptorOptions{*options_.features_dir, 0});
    template_extractor_ = std::make_unique<NpyDescriptorExtractor>(
        NpyDescriptorOptions{*options_.template_features_dir, 0});
  } else {
    BuiltinDescriptorOptions descriptor_options;
    descriptor_options.num_threads = options_.descriptor_threads;
    extractor_ = std::make_unique<BuiltinDescriptorExtractor>(descriptor_options);
  }
}

// ---- Cache file: magic, key, payload size and hash, payload (the onboarded object, the
// template bank, model_from_obj). Any mismatch or damage means "build again".

namespace {

// Bump the version whenever onboarding or the template bank compute something else: a cache
// written by an older grcpose must not be read.
constexpr std::string_view kCacheMagic = "grcpose object model cache v1\n";

std::string FileBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void WriteMesh(BinaryWriter& out, const Mesh& m) {
  out.EigenVectors(m.vertices);
  out.EigenVectors(m.faces);
  out.EigenVectors(m.vertex_normals);
  out.EigenVectors(m.vertex_colors);
  out.EigenVectors(m.vertex_uvs);
  const cv::Mat texture = m.texture.isContinuous() ? m.texture : m.texture.clone();
  out.Pod<int32_t>(texture.rows);
  out.Pod<int32_t>(texture.cols);
  out.Pod<int32_t>(texture.type());
  out.Bytes(texture.data, texture.total() * texture.elemSize());
}

Mesh ReadMesh(BinaryReader& in) {
  Mesh m;
  m.vertices = in.EigenVectors<Eigen::Vector3f>();
  m.faces = in.EigenVectors<Eigen::Vector3i>();
  m.vertex_normals = in.EigenVectors<Eigen::Vector3f>();
  m.vertex_colors = in.EigenVectors<Eigen::Vector3f>();
  m.vertex_uvs = in.EigenVectors<Eigen::Vector2f>();
  const int rows = in.Pod<int32_t>(), cols = in.Pod<int32_t>(), type = in.Pod<int32_t>();
  const std::string data = in.String();
  if (rows > 0 && cols > 0) {
    if (type != CV_8UC3 || data.size() != static_cast<size_t>(rows) * cols * 3)
      in.Fail("corrupt (texture)");
    m.texture = cv::Mat(rows, cols, type, const_cast<char*>(data.data())).clone();
  }
  for (const Eigen::Vector3i& f : m.faces) {
    const int n = static_cast<int>(m.vertices.size());
    if ((f.array() < 0).any() || (f.array() >= n).any()) in.Fail("corrupt (face index)");
  }
  return m;
}

}  // namespace

std::string ObjectModel::CacheKey(const std::filesystem::path& mesh_path,
                                  const ObjectModelOptions& o) {
  const TemplateBankOptions& t = o.templates;
  const RenderOptions& r = t.render;
  const Mat4 m = o.model_from_mesh.ToMatrix();
  const std::string mesh_bytes = FileBytes(mesh_path);
  std::string key =
      fmt::format("mesh {:016x} {}\nkind {}\nmodel_from_mesh", HashPurpose(mesh_bytes),
                  mesh_bytes.size(), static_cast<int>(o.kind));
  for (int i = 0; i < 16; ++i) key += fmt::format(" {:a}", m(i / 4, i % 4));
  key +=
      fmt::format("\ndiameter {:a}\nchart {:016x}\nseed {}\n", o.object_diameter_m.value_or(-1.0),
                  o.chart_json ? HashPurpose(FileBytes(*o.chart_json)) : 0, o.seed);
  key += fmt::format("templates {} {} {:a} {:a} {:a} {:a} {} {:a} {} {:a} {}\n",
                     t.icosphere_subdivisions, t.render_size_px, t.distance_in_diameters,
                     t.fill_fraction, t.visibility_depth_tolerance, t.min_facing_cosine,
                     t.silhouette_size_px, t.silhouette_extent, t.layout_sectors,
                     t.layout_ring_split, t.keep_view_descriptors);
  key += fmt::format("render {:a} {} {} {:a} {:a} {:a} {:a}\n", r.z_near_m, r.cull_back_faces,
                     r.closed_surfaces, r.light_dir_in_cam.x(), r.light_dir_in_cam.y(),
                     r.light_dir_in_cam.z(), r.ambient);
  return key;
}

std::shared_ptr<const ObjectModel> ObjectModel::LoadCache(const ObjectModelOptions& options,
                                                          const std::string& key) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string bytes = FileBytes(*options.cache_path);
  if (bytes.size() < kCacheMagic.size() || bytes.compare(0, kCacheMagic.size(), kCacheMagic) != 0) {
    return nullptr;
  }
  try {
    BinaryReader header(std::string_view(bytes).substr(kCacheMagic.size()), *options.cache_path);
    if (header.String() != key) return nullptr;
    const uint64_t payload_hash = header.Pod<uint64_t>();
    const std::string payload = header.String();
    if (!header.AtEnd() || HashPurpose(payload) != payload_hash) return nullptr;
    BinaryReader in(payload, *options.cache_path);
    std::shared_ptr<ObjectModel> model(new ObjectModel());
    model->options_ = options;
    OnboardedObject& object = model->object_;
    object.mesh = ReadMesh(in);
    object.samples.points = in.EigenVectors<Vec3>();
    object.samples.normals = in.EigenVectors<Vec3>();
    object.samples.colors = in.EigenVectors<Vec3>();
    object.diameter_m = in.Pod<double>();
    Vec3 lo, hi;
    in.Matrix(lo);
    in.Matrix(hi);
    object.bbox = Eigen::AlignedBox3d(lo, hi);
    object.obj_from_mesh = ReadSim3(in);
    MeshCleaningReport& c = object.cleaning;
    c.dropped_nonfinite_vertices = in.Pod<int32_t>();
    c.dropped_out_of_range_faces = in.Pod<int32_t>();
    c.dropped_degenerate_faces = in.Pod<int32_t>();
    c.dropped_unreferenced_vertices = in.Pod<int32_t>();
    c.built_convex_hull = in.Pod<uint8_t>() != 0;
    model->model_from_obj_ = ReadSim3(in);
    model->bank_ = TemplateBank::Read(in, options.templates);
    if (!in.AtEnd() || model->bank_.NumPoints() != static_cast<int>(object.samples.size())) {
      return nullptr;
    }
    model->MakeExtractors();
    model->loaded_from_cache_ = true;
    model->build_seconds_ =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return model;
  } catch (const InputError&) {
    return nullptr;  // damaged: rebuilt and rewritten by the caller
  }
}

void ObjectModel::WriteCache(const std::string& key) const {
  BinaryWriter out;
  WriteMesh(out, object_.mesh);
  out.EigenVectors(object_.samples.points);
  out.EigenVectors(object_.samples.normals);
  out.EigenVectors(object_.samples.colors);
  out.Pod(object_.diameter_m);
  out.Matrix(Vec3(object_.bbox.min()));
  out.Matrix(Vec3(object_.bbox.max()));
  WriteSim3(out, object_.obj_from_mesh);
  const MeshCleaningReport& c = object_.cleaning;
  for (const int v : {c.dropped_nonfinite_vertices, c.dropped_out_of_range_faces,
                      c.dropped_degenerate_faces, c.dropped_unreferenced_vertices}) {
    out.Pod<int32_t>(v);
  }
  out.Pod<uint8_t>(c.built_convex_hull ? 1 : 0);
  WriteSim3(out, model_from_obj_);
  bank_.Write(out);
  BinaryWriter file;
  file.String(key);
  file.Pod<uint64_t>(HashPurpose(out.bytes()));
  file.String(out.bytes());
  WriteFileAtomically(*options_.cache_path, std::string(kCacheMagic) + file.bytes());
}

Sim3d ObjectModel::CamFromModel(const Sim3d& cam_from_obj) const {
  const Sim3d cam_from_model = cam_from_obj * model_from_obj_.Inverse();
  return Sim3d{cam_from_model.rotation, cam_from_model.translation, 1.0};
}

TrackerOptions DeriveTrackerOptions(const ObjectModel& model, DepthKind depth,
                                    const TrackerOptions& base) {
  TrackerOptions options = base;
  // Proxy depth has its own global scale: even metric CAD takes a free scale there, which then
  // measures the depth's scale (ProxyDepthScale in the command line's output stage).
  options.frame.metric_scale =
      depth == DepthKind::kNone || (model.metric() && depth != DepthKind::kProxy);
  options.frame.seed = model.options().seed;
  options.motion.seed = model.options().seed;
  return options;
}

}  // namespace grcpose
