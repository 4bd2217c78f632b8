#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "grcpose/geometry/camera.h"
#include "grcpose/geometry/sim3.h"
#include "grcpose/mesh/mesh.h"

namespace grcpose {

// Which buffers a render fills; unrequested buffers stay empty (cheap silhouette/depth renders).
enum RenderOutput : unsigned {
  kRenderDepth = 1u << 0,         // CV_32F, z in metres along the optical axis, 0 = background
  kRenderMask = 1u << 1,          // CV_8U, item id (1..255) of the visible surface, 0 = background
  kRenderNormals = 1u << 2,       // CV_32FC3, unit surface normal in the camera frame
  kRenderObjectCoords = 1u << 3,  // CV_32FC3, surface point in the item's object frame
  kRenderFaceId = 1u << 4,        // CV_32S, face index within its mesh, -1 = background
  kRenderColor = 1u << 5,         // CV_8UC3 BGR: vertex colour or texture, Lambert-shaded
  kRenderDepthMask = kRenderDepth | kRenderMask,
  kRenderAll = 0x3F,
};

struct RenderBuffers {
  cv::Mat depth, mask, normals, object_coords, face_id, color;
};

// One mesh placed in the camera: x_cam = cam_from_obj * x_obj (Sim(3): scale allowed).
struct RenderItem {
  const Mesh* mesh = nullptr;
  Sim3d cam_from_obj;
  uint8_t id = 1;  // written to the mask
};

struct RenderOptions {
  double z_near_m = 1e-3;        // triangles with any vertex closer than this are clipped away
  bool cull_back_faces = false;  // generated meshes are not always consistently oriented
  // Set when every item's mesh passes IsClosedOutwardSurface. Back faces of such a surface are
  // hidden from any camera outside it, so they are skipped for each item whose vertex bounds
  // (camera frame) exclude the camera centre: the same coverage and mask, at about half the cost
  // (depth may differ only where a self-intersecting surface folds inside out).
  bool closed_surfaces = false;
  Vec3 light_dir_in_cam = Vec3(0, 0, -1);  // direction towards the light, for kRenderColor
  double ambient = 0.45;
  std::string Validate() const;
};

// Rasterizes all items into one z-buffer at the camera's resolution. A pixel (x, y) is covered
// by a triangle when its centre (x + 0.5, y + 0.5) lies inside the projected triangle (top-left
// fill rule, as OpenGL); depth is interpolated perspective-correctly. Deterministic.
RenderBuffers Render(const std::vector<RenderItem>& items, const PinholeCamera& camera,
                     unsigned outputs, const RenderOptions& options = {});

// What Render resolves at a covered pixel, from its winning face.
struct SurfaceAttributes {
  cv::Vec3f point_in_obj{0, 0, 0};   // kRenderObjectCoords
  cv::Vec3f normal_in_cam{0, 0, 0};  // kRenderNormals
  cv::Vec3b color{0, 0, 0};          // kRenderColor (BGR)
};
// A pixel of a render and the face that won it (its kRenderFaceId value, >= 0).
struct SurfacePixel {
  int x = 0, y = 0;
  int face = 0;
};

// The attributes that Render(item, camera, outputs, options) writes at each of `pixels`
// (object coordinates, normals, colour: those requested in `outputs`), bit for bit, computed
// for those pixels alone: a render of the mask and face ids, then this for the few pixels a
// caller samples, costs less than resolving every covered pixel. Throws as Render does, and
// OptionsError for a face index outside the mesh.
std::vector<SurfaceAttributes> ResolveSurface(const RenderItem& item, const PinholeCamera& camera,
                                              const std::vector<SurfacePixel>& pixels,
                                              unsigned outputs, const RenderOptions& options = {});

// Convenience: one mesh.
RenderBuffers RenderMesh(const Mesh& mesh, const Sim3d& cam_from_obj, const PinholeCamera& camera,
                         unsigned outputs, const RenderOptions& options = {});

// Region-of-interest render for hypothesis scoring: renders the crop [x0, x0+crop_w) x
// [y0, y0+crop_h) of `camera`'s image at out_w x out_h (camera.CroppedAndScaled).
RenderBuffers RenderRoi(const Mesh& mesh, const Sim3d& cam_from_obj, const PinholeCamera& camera,
                        double x0, double y0, double crop_w, double crop_h, int out_w, int out_h,
                        unsigned outputs, const RenderOptions& options = {});

}  // namespace grcpose
