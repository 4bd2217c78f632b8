#include "grcpose/features/template_bank.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <utility>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/core/parallel.h"
#include "grcpose/io/image_io.h"

namespace grcpose {

std::string TemplateBankOptions::Validate() const {
  if (icosphere_subdivisions < 0 || icosphere_subdivisions > 5) {
    return "icosphere_subdivisions must be in [0, 5]";
  }
  if (render_size_px < 32) return "render_size_px must be >= 32";
  if (!(distance_in_diameters >= 1.5) || !std::isfinite(distance_in_diameters)) {
    return "distance_in_diameters must be >= 1.5";
  }
  if (!(fill_fraction > 0.1 && fill_fraction <= 1.0)) return "fill_fraction must be in (0.1, 1]";
  if (!(visibility_depth_tolerance > 0.0)) return "visibility_depth_tolerance must be > 0";
  if (!(min_facing_cosine >= 0.0 && min_facing_cosine < 1.0)) {
    return "min_facing_cosine must be in [0, 1)";
  }
  if (silhouette_size_px < 8) return "silhouette_size_px must be >= 8";
  if (!(silhouette_extent > 0.5)) return "silhouette_extent must be > 0.5";
  if (layout_sectors < 1 || layout_sectors > 64) return "layout_sectors must be in [1, 64]";
  if (!(layout_ring_split > 0.0)) return "layout_ring_split must be > 0";
  if (num_threads < 1) return "num_threads must be >= 1";
  return render.Validate();
}

std::vector<Vec3> IcosphereVertices(int subdivisions) {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3> v = {{-1, phi, 0}, {1, phi, 0}, {-1, -phi, 0}, {1, -phi, 0},
                         {0, -1, phi}, {0, 1, phi}, {0, -1, -phi}, {0, 1, -phi},
                         {phi, 0, -1}, {phi, 0, 1}, {-phi, 0, -1}, {-phi, 0, 1}};
  for (Vec3& p : v) p.normalize();
  std::vector<std::array<int, 3>> faces = {
      {0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const std::pair<int, int> key(std::min(a, b), std::max(a, b));
      const auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      const int index = static_cast<int>(v.size()) - 1;
      midpoint.emplace(key, index);
      return index;
    };
    std::vector<std::array<int, 3>> next;
    next.reserve(faces.size() * 4);
    for (const auto& f : faces) {
      const int ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    faces = std::move(next);
  }
  return v;
}

namespace {

Vec3 ObjectCentre(const OnboardedObject& object) {
  if (!object.bbox.isEmpty()) return object.bbox.center();
  return MeshBoundingBox(object.mesh).center();
}

// Radius of the sphere about c_o that holds every vertex.
double BoundingRadius(const Mesh& mesh, const Vec3& centre) {
  double r2 = 0.0;
  for (const Eigen::Vector3f& p : mesh.vertices) {
    r2 = std::max(r2, (p.cast<double>() - centre).squaredNorm());
  }
  return std::sqrt(r2);
}

// A copy shaded grey when the mesh has no appearance (kRenderColor needs some colour).
struct ShadingMesh {
  const Mesh* mesh = nullptr;
  Mesh grey;
  explicit ShadingMesh(const Mesh& source) {
    if (source.HasAppearance()) {
      mesh = &source;
      return;
    }
    grey = source;
    grey.vertex_colors.assign(grey.vertices.size(), Eigen::Vector3f::Constant(0.7f));
    mesh = &grey;
  }
};

RenderBuffers RenderView(const Mesh& mesh, const Sim3d& cam_from_obj, const PinholeCamera& camera,
                         const TemplateBankOptions& options) {
  return RenderMesh(mesh, cam_from_obj, camera, kRenderDepth | kRenderMask | kRenderColor,
                    options.render);
}

void CheckOptions(const TemplateBankOptions& options) {
  const std::string error = options.Validate();
  if (!error.empty()) throw OptionsError("TemplateBankOptions: " + error);
}

}  // namespace

PinholeCamera TemplateCamera(const OnboardedObject& object, const TemplateBankOptions& options,
                             double* canonical_distance_m) {
  const Vec3 centre = ObjectCentre(object);
  const double radius = std::max(BoundingRadius(object.mesh, centre), 1e-9);
  const double diameter = object.diameter_m > 0 ? object.diameter_m : 2.0 * radius;
  const double z0 = std::max(options.distance_in_diameters * diameter, 1.5 * radius);
  // The bounding sphere subtends asin(r / z0); make it span fill_fraction of the image.
  const double half_angle = std::asin(std::min(radius / z0, 0.99));
  const int w = options.render_size_px;
  PinholeCamera camera;
  camera.fx = camera.fy = options.fill_fraction * 0.5 * w / std::tan(half_angle);
  camera.cx = camera.cy = 0.5 * w;
  camera.width = camera.height = w;
  if (canonical_distance_m != nullptr) *canonical_distance_m = z0;
  return camera;
}

RenderBuffers RenderTemplateView(const OnboardedObject& object, const Sim3d& cam_from_obj,
                                 const PinholeCamera& camera, const TemplateBankOptions& options) {
  const ShadingMesh shading(object.mesh);
  return RenderView(*shading.mesh, cam_from_obj, camera, options);
}

namespace {

// One view of the bank, computed on its own (in parallel with others): the view itself and the
// descriptors it lifts onto the visible surface samples, accumulated later in view order.
struct ViewWork {
  TemplateView view;
  bool usable = false;  // something was rendered
  int dim = 0;
  std::vector<int> lifted_points;  // sample indices this view sees
  std::vector<float> lifted;       // lifted_points.size() x dim descriptors
  std::exception_ptr error;        // rethrown in view order
};

struct BankGeometry {
  const SurfaceSamples* samples = nullptr;
  PinholeCamera camera;
  Vec3 centre = Vec3::Zero();
  double z0 = 0, depth_tolerance = 0;
};

// Median rendered depth of the visible surface, as an offset from the canonical distance.
double VisibleDepthOffset(const cv::Mat& depth, double z0) {
  std::vector<float> depths;
  for (int y = 0; y < depth.rows; ++y) {
    const float* row = depth.ptr<float>(y);
    for (int x = 0; x < depth.cols; ++x) {
      if (row[x] > 0.0f) depths.push_back(row[x]);
    }
  }
  if (depths.empty()) return 0.0;
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  return z0 - depths[depths.size() / 2];
}

// Samples seen by the view (in front, not grazing, depth within tolerance of the rendered
// surface in a 3x3 neighbourhood) get the view's descriptor at their projection.
void LiftSamples(const BankGeometry& g, const cv::Mat& depth, const DenseDescriptors& descriptors,
                 const TemplateBankOptions& options, ViewWork& work) {
  const SurfaceSamples& samples = *g.samples;
  const bool has_normals = samples.normals.size() == samples.points.size();
  std::vector<float> sample(work.dim);
  for (int i = 0; i < static_cast<int>(samples.size()); ++i) {
    const Vec3 p = work.view.cam_from_obj * samples.points[i];
    if (p.z() <= 0) continue;
    if (has_normals) {
      const Vec3 n = work.view.cam_from_obj.rotation * samples.normals[i];
      if (std::abs(n.dot(p)) < options.min_facing_cosine * p.norm() * n.norm()) continue;
    }
    const std::optional<Vec2> uv = g.camera.Project(p);
    if (!uv) continue;
    const int px = static_cast<int>(std::floor(uv->x()));
    const int py = static_cast<int>(std::floor(uv->y()));
    if (px < 0 || py < 0 || px >= depth.cols || py >= depth.rows) continue;
    double best = std::numeric_limits<double>::infinity();
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int qx = px + dx, qy = py + dy;
        if (qx < 0 || qy < 0 || qx >= depth.cols || qy >= depth.rows) continue;
        const float d = depth.at<float>(qy, qx);
        if (d > 0.0f) best = std::min(best, std::abs(d - p.z()));
      }
    }
    if (!(best <= g.depth_tolerance)) continue;
    if (!descriptors.Sample(*uv, sample.data())) continue;
    work.lifted_points.push_back(i);
    work.lifted.insert(work.lifted.end(), sample.begin(), sample.end());
  }
}

ViewWork BuildView(const Mesh& shading_mesh, const BankGeometry& g, const Vec3& direction, int v,
                   const DescriptorExtractor& extractor, const TemplateBankOptions& options) {
  ViewWork work;
  TemplateView& view = work.view;
  view.camera_dir_in_obj = direction;
  view.cam_from_obj = LookAtCamFromObj(direction, g.centre, g.z0);
  const RenderBuffers buffers = RenderView(shading_mesh, view.cam_from_obj, g.camera, options);
  const cv::Mat mask = buffers.mask > 0;
  const std::optional<SilhouetteFrame> frame = ComputeSilhouetteFrame(mask, g.camera, false);
  if (!frame) return work;  // nothing rendered (degenerate mesh from this side): unusable
  work.usable = true;
  DenseDescriptors descriptors = extractor.Extract(buffers.color, mask, v);
  work.dim = descriptors.dim;
  view.silhouette_frame = *frame;
  view.bbox_px = frame->bbox;
  view.silhouette = NormalizeSilhouette(mask, g.camera, *frame, options.silhouette_size_px,
                                        options.silhouette_extent);
  view.layout = ComputeDescriptorLayout(descriptors, mask, g.camera, *frame, options.layout_sectors,
                                        options.layout_ring_split);
  view.global_descriptor = view.layout.global;
  view.visible_depth_offset_m = VisibleDepthOffset(buffers.depth, g.z0);
  LiftSamples(g, buffers.depth, descriptors, options, work);
  if (options.keep_view_descriptors) view.descriptors = std::move(descriptors);
  return work;
}

}  // namespace

TemplateBank TemplateBank::Build(const OnboardedObject& object,
                                 const DescriptorExtractor& extractor,
                                 const TemplateBankOptions& options) {
  CheckOptions(options);
  if (object.mesh.vertices.empty() || object.mesh.faces.empty()) {
    throw InputError("onboarded object", "the mesh has no faces to render templates from");
  }
  TemplateBank bank;
  bank.options_ = options;
  bank.camera_ = TemplateCamera(object, options, &bank.canonical_distance_m_);
  bank.object_centre_ = ObjectCentre(object);
  bank.diameter_m_ = object.diameter_m > 0 ? object.diameter_m
                                           : 2.0 * BoundingRadius(object.mesh, bank.object_centre_);
  bank.extractor_name_ = extractor.Name();
  bank.dim_ = extractor.Dim();
  const ShadingMesh shading(object.mesh);
  const int num_points = static_cast<int>(object.samples.size());
  bank.point_views_.assign(num_points, {});
  const BankGeometry geometry{&object.samples, bank.camera_, bank.object_centre_,
                              bank.canonical_distance_m_,
                              options.visibility_depth_tolerance * bank.diameter_m_};

  // Views in parallel, a chunk at a time (bounded memory); their lifted descriptors are summed
  // in view order, in double (up to ~100 views per point), so the bank does not depend on the
  // thread count.
  const std::vector<Vec3> directions = IcosphereVertices(options.icosphere_subdivisions);
  const int num_views = static_cast<int>(directions.size());
  const int chunk = std::max(1, 8 * options.num_threads);
  std::vector<double> point_sums;
  bank.views_.reserve(num_views);
  for (int first = 0; first < num_views; first += chunk) {
    const int count = std::min(chunk, num_views - first);
    std::vector<ViewWork> works(count);
    ParallelFor(count, options.num_threads, [&](int k) {
      try {
        works[k] = BuildView(*shading.mesh, geometry, directions[first + k], first + k, extractor,
                             options);
      } catch (...) {
        works[k].error = std::current_exception();
      }
    });
    for (int k = 0; k < count; ++k) {
      ViewWork& work = works[k];
      if (work.error) std::rethrow_exception(work.error);
      if (work.usable) {
        if (bank.dim_ == 0) bank.dim_ = work.dim;
        if (work.dim != bank.dim_) {
          throw InputError(extractor.Name(),
                           fmt::format("template view {} has {}-d descriptors, expected {}",
                                       first + k, work.dim, bank.dim_));
        }
        const int dim = bank.dim_;
        if (point_sums.empty()) point_sums.assign(static_cast<size_t>(num_points) * dim, 0.0);
        for (size_t j = 0; j < work.lifted_points.size(); ++j) {
          const int i = work.lifted_points[j];
          double* dst = &point_sums[static_cast<size_t>(i) * dim];
          const float* src = &work.lifted[j * dim];
          for (int c = 0; c < dim; ++c) dst[c] += src[c];
          bank.point_views_[i].push_back(first + k);
        }
      }
      bank.views_.push_back(std::move(work.view));
    }
  }

  const int dim = std::max(bank.dim_, 0);
  bank.point_descriptors_ = Eigen::MatrixXf::Zero(num_points, dim);
  for (int i = 0; i < num_points && !point_sums.empty(); ++i) {
    const double* src = &point_sums[static_cast<size_t>(i) * dim];
    double n2 = 0.0;
    for (int k = 0; k < dim; ++k) n2 += src[k] * src[k];
    if (n2 <= 1e-24) continue;
    const double inv = 1.0 / std::sqrt(n2);
    for (int k = 0; k < dim; ++k) bank.point_descriptors_(i, k) = static_cast<float>(src[k] * inv);
  }
  return bank;
}

void ExportTemplateImages(const OnboardedObject& object, const TemplateBankOptions& options,
                          const std::filesystem::path& dir) {
  CheckOptions(options);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw InputError(dir, "cannot create the directory: " + ec.message());
  double z0 = 0.0;
  const PinholeCamera camera = TemplateCamera(object, options, &z0);
  const Vec3 centre = ObjectCentre(object);
  const ShadingMesh shading(object.mesh);
  nlohmann::json json;
  json["width"] = camera.width;
  json["height"] = camera.height;
  json["K"] = {camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0};
  json["canonical_distance_m"] = z0;
  json["object_centre_m"] = {centre.x(), centre.y(), centre.z()};
  json["views"] = nlohmann::json::array();
  const std::vector<Vec3> directions = IcosphereVertices(options.icosphere_subdivisions);
  for (size_t v = 0; v < directions.size(); ++v) {
    const Sim3d cam_from_obj = LookAtCamFromObj(directions[v], centre, z0);
    const RenderBuffers buffers = RenderView(*shading.mesh, cam_from_obj, camera, options);
    WriteColorImage(buffers.color, dir / fmt::format("{:06d}.png", v));
    WriteMaskImage(buffers.mask > 0, dir / fmt::format("{:06d}_mask.png", v));
    nlohmann::json entry;
    entry["index"] = v;
    entry["camera_dir_in_obj"] = {directions[v].x(), directions[v].y(), directions[v].z()};
    std::vector<double> r;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r.push_back(cam_from_obj.rotation(i, j));
    }
    entry["cam_R_m2c"] = r;  // row-major
    entry["cam_t_m2c_m"] = {cam_from_obj.translation.x(), cam_from_obj.translation.y(),
                            cam_from_obj.translation.z()};
    json["views"].push_back(entry);
  }
  WriteFileAtomically(dir / "templates.json", json.dump(1));
}

namespace {

void WriteRect(BinaryWriter& out, const cv::Rect& r) {
  for (const int v : {r.x, r.y, r.width, r.height}) out.Pod<int32_t>(v);
}
cv::Rect ReadRect(BinaryReader& in) {
  cv::Rect r;
  r.x = in.Pod<int32_t>();
  r.y = in.Pod<int32_t>();
  r.width = in.Pod<int32_t>();
  r.height = in.Pod<int32_t>();
  return r;
}

void WriteView(BinaryWriter& out, const TemplateView& v) {
  WriteSim3(out, v.cam_from_obj);
  out.Matrix(v.camera_dir_in_obj);
  const SilhouetteFrame& f = v.silhouette_frame;
  out.Matrix(f.cam_from_virtual);
  out.Matrix(f.centroid);
  out.Pod(f.size);
  out.Pod(f.area_px);
  WriteRect(out, f.bbox);
  out.Pod<int32_t>(v.silhouette.side);
  out.PodVector(v.silhouette.bits);
  out.Pod<int32_t>(v.silhouette.count);
  WriteRect(out, v.bbox_px);
  out.Pod(v.visible_depth_offset_m);
  out.PodVector(v.global_descriptor);
  out.Pod<int32_t>(v.layout.dim);
  out.Pod<int32_t>(v.layout.sectors);
  out.PodVector(v.layout.pools);
  out.PodVector(v.layout.valid);
  out.PodVector(v.layout.global);
  out.Pod<int32_t>(v.layout.cells);
  const DenseDescriptors& d = v.descriptors;
  for (const int x : {d.dim, d.grid_w, d.grid_h}) out.Pod<int32_t>(x);
  out.PodVector(d.data);
  out.Matrix(d.origin);
  out.Matrix(d.cell_size);
}

TemplateView ReadView(BinaryReader& in) {
  TemplateView v;
  v.cam_from_obj = ReadSim3(in);
  in.Matrix(v.camera_dir_in_obj);
  SilhouetteFrame& f = v.silhouette_frame;
  in.Matrix(f.cam_from_virtual);
  in.Matrix(f.centroid);
  f.size = in.Pod<double>();
  f.area_px = in.Pod<double>();
  f.bbox = ReadRect(in);
  v.silhouette.side = in.Pod<int32_t>();
  v.silhouette.bits = in.PodVector<uint64_t>();
  v.silhouette.count = in.Pod<int32_t>();
  v.bbox_px = ReadRect(in);
  v.visible_depth_offset_m = in.Pod<double>();
  v.global_descriptor = in.PodVector<float>();
  v.layout.dim = in.Pod<int32_t>();
  v.layout.sectors = in.Pod<int32_t>();
  v.layout.pools = in.PodVector<float>();
  v.layout.valid = in.PodVector<uint8_t>();
  v.layout.global = in.PodVector<float>();
  v.layout.cells = in.Pod<int32_t>();
  DenseDescriptors& d = v.descriptors;
  d.dim = in.Pod<int32_t>();
  d.grid_w = in.Pod<int32_t>();
  d.grid_h = in.Pod<int32_t>();
  d.data = in.PodVector<float>();
  in.Matrix(d.origin);
  in.Matrix(d.cell_size);
  return v;
}

}  // namespace

void TemplateBank::Write(BinaryWriter& out) const {
  for (const double v : {camera_.fx, camera_.fy, camera_.cx, camera_.cy}) out.Pod(v);
  out.Pod<int32_t>(camera_.width);
  out.Pod<int32_t>(camera_.height);
  out.Pod(canonical_distance_m_);
  out.Matrix(object_centre_);
  out.Pod(diameter_m_);
  out.Pod<int32_t>(dim_);
  out.String(extractor_name_);
  out.Pod<uint64_t>(views_.size());
  for (const TemplateView& v : views_) WriteView(out, v);
  out.Matrix(point_descriptors_);
  out.Pod<uint64_t>(point_views_.size());
  for (const std::vector<int>& v : point_views_) out.PodVector(v);
}

TemplateBank TemplateBank::Read(BinaryReader& in, const TemplateBankOptions& options) {
  TemplateBank bank;
  bank.options_ = options;
  bank.camera_.fx = in.Pod<double>();
  bank.camera_.fy = in.Pod<double>();
  bank.camera_.cx = in.Pod<double>();
  bank.camera_.cy = in.Pod<double>();
  bank.camera_.width = in.Pod<int32_t>();
  bank.camera_.height = in.Pod<int32_t>();
  bank.canonical_distance_m_ = in.Pod<double>();
  in.Matrix(bank.object_centre_);
  bank.diameter_m_ = in.Pod<double>();
  bank.dim_ = in.Pod<int32_t>();
  bank.extractor_name_ = in.String();
  const uint64_t num_views = in.Pod<uint64_t>();
  if (num_views > 100000) in.Fail("corrupt (view count)");
  for (uint64_t i = 0; i < num_views; ++i) bank.views_.push_back(ReadView(in));
  in.Matrix(bank.point_descriptors_);
  const uint64_t num_points = in.Pod<uint64_t>();
  if (num_points != static_cast<uint64_t>(bank.point_descriptors_.rows()))
    in.Fail("corrupt (points)");
  for (uint64_t i = 0; i < num_points; ++i) {
    bank.point_views_.push_back(in.PodVector<int>());
    for (const int v : bank.point_views_.back()) {
      if (v < 0 || static_cast<uint64_t>(v) >= num_views) in.Fail("corrupt (view index)");
    }
  }
  return bank;
}

}  // namespace grcpose
