#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "grcpose/core/binary_io.h"
#include "grcpose/features/descriptor.h"
#include "grcpose/features/silhouette.h"
#include "grcpose/mesh/onboarding.h"
#include "grcpose/render/rasterizer.h"

namespace grcpose {

struct TemplateBankOptions {
  int icosphere_subdivisions = 2;  // 2 -> 162 viewpoints
  int render_size_px = 256;        // square template image
  // Canonical camera distance z0 from the object centre, in object diameters d_o: a tabletop-like
  // perspective. The focal length is then chosen so the bounding sphere spans fill_fraction of
  // the image; the extractor takes its own 1.35x mask-centred crop from there.
  double distance_in_diameters = 4.0;
  double fill_fraction = 0.9;
  // Lifting: a sample is visible in a view when its depth is within this many d_o of the
  // rendered depth (3x3 neighbourhood) and its normal is not grazing (|cos| >= min_facing_cosine;
  // absolute value because generated meshes are not always consistently oriented).
  double visibility_depth_tolerance = 0.01;
  double min_facing_cosine = 0.15;
  int silhouette_size_px = 128;    // normalised silhouette side
  double silhouette_extent = 1.6;  // half-width of the normalised silhouette, in sqrt(area)
  int layout_sectors = 12;         // angular sectors of the descriptor layout
  double layout_ring_split = 0.4;  // inner/outer ring boundary, in sqrt(area) (disk: equal areas)
  bool keep_view_descriptors = false;  // keep each view's DenseDescriptors (memory heavy)
  int num_threads = 1;                 // views rendered and described in parallel (same bank)
  RenderOptions render;
  std::string Validate() const;
};

// One rendered viewpoint. Its camera looks at the object centre c_o from distance z0:
// x_cam = R_view (x_obj - c_o) + (0, 0, z0).
struct TemplateView {
  Sim3d cam_from_obj;
  Vec3 camera_dir_in_obj = Vec3::UnitZ();  // unit, from c_o towards the camera
  SilhouetteFrame silhouette_frame;        // in the template camera's own (unrotated) axes
  NormalizedSilhouette silhouette;
  cv::Rect bbox_px;                     // silhouette bounding box at the canonical distance
  double visible_depth_offset_m = 0.0;  // z0 minus the median rendered depth of the visible surface
  std::vector<float> global_descriptor;  // L2-normalised mean of the cells inside the mask
  DescriptorLayout layout;
  DenseDescriptors descriptors;  // only with keep_view_descriptors
};

// The template bank of paper §3.2 / App. A: the object rendered from icosphere viewpoints, with
// silhouettes and descriptors for retrieval (H_retr), and the descriptors f_i^o lifted onto the
// surface samples x_i (the object side of the matcher).
class TemplateBank {
 public:
  // Renders every view and runs `extractor` on it with index = view index (so an NPY template
  // extractor reads DIR/{view:06d}.npy, maps computed on the images ExportTemplateImages wrote).
  // The template extractor may differ from the frame extractor but must give descriptors of
  // the same kind and dimension. Throws OptionsError on invalid options, InputError when the
  // mesh has no faces or the extractor fails.
  static TemplateBank Build(const OnboardedObject& object, const DescriptorExtractor& extractor,
                            const TemplateBankOptions& options = {});

  const TemplateBankOptions& options() const { return options_; }
  const PinholeCamera& camera() const { return camera_; }                // the templates' camera
  double canonical_distance_m() const { return canonical_distance_m_; }  // z0
  // c_o, the look-at point: the object's bounding-box centre in the object frame.
  const Vec3& object_centre() const { return object_centre_; }
  double diameter_m() const { return diameter_m_; }
  int dim() const { return dim_; }
  const std::string& extractor_name() const { return extractor_name_; }
  const std::vector<TemplateView>& views() const { return views_; }
  int NumViews() const { return static_cast<int>(views_.size()); }
  // f_i^o: N_o x dim, row i the L2-normalised mean of the view descriptors sampled at sample i's
  // projections; a zero row for samples no view sees.
  const Eigen::MatrixXf& point_descriptors() const { return point_descriptors_; }
  // The views each sample was lifted from (visible: depth test and non-grazing normal).
  const std::vector<std::vector<int>>& point_views() const { return point_views_; }
  int NumPoints() const { return static_cast<int>(point_views_.size()); }
  int PointViewCount(int i) const { return static_cast<int>(point_views_[i].size()); }

  // The bank as bytes for a cache file, and back (bit-identical). `options` are those the bank
  // was built with (the cache key covers them). Read throws InputError on a damaged file.
  void Write(BinaryWriter& out) const;
  static TemplateBank Read(BinaryReader& in, const TemplateBankOptions& options);

 private:
  TemplateBankOptions options_;
  PinholeCamera camera_;
  double canonical_distance_m_ = 0.0;
  Vec3 object_centre_ = Vec3::Zero();
  double diameter_m_ = 0.0;
  int dim_ = 0;
  std::string extractor_name_;
  std::vector<TemplateView> views_;
  Eigen::MatrixXf point_descriptors_;
  std::vector<std::vector<int>> point_views_;
};

// The templates' viewpoints: the vertices of an icosahedron subdivided `subdivisions` times
// (12, 42, 162, 642, ...), unit vectors in a fixed order.
std::vector<Vec3> IcosphereVertices(int subdivisions);

// The templates' camera and distance for an object (same as Build).
PinholeCamera TemplateCamera(const OnboardedObject& object, const TemplateBankOptions& options,
                             double* canonical_distance_m = nullptr);

// Renders one template view (colour, depth, mask) exactly as Build does. Meshes without
// appearance are shaded grey.
RenderBuffers RenderTemplateView(const OnboardedObject& object, const Sim3d& cam_from_obj,
                                 const PinholeCamera& camera, const TemplateBankOptions& options);

// Writes the template images for an external descriptor model: DIR/{view:06d}.png (BGR colour),
// DIR/{view:06d}_mask.png and DIR/templates.json (camera K, image size, canonical distance,
// cam_from_obj per view). Atomic per file. The directory is created when missing.
void ExportTemplateImages(const OnboardedObject& object, const TemplateBankOptions& options,
                          const std::filesystem::path& dir);

}  // namespace grcpose
