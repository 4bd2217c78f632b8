#include "grcpose/track/observation.h"

#include <algorithm>
#include <cmath>

#include "grcpose/features/descriptor.h"

namespace grcpose {

const char* DepthKindName(DepthKind kind) {
  switch (kind) {
    case DepthKind::kNone:
      return "none";
    case DepthKind::kMeasured:
      return "measured";
    case DepthKind::kProxy:
      return "proxy";
  }
  return "?";
}

std::string ObservationOptions::Validate() const {
  if (num_samples < 8) return "observation.num_samples must be >= 8";
  if (min_mask_pixels < 1) return "observation.min_mask_pixels must be >= 1";
  return {};
}

std::string ValidateFrame(const FrameInput& frame) {
  if (const std::string e = frame.camera.Validate(); !e.empty()) return e;
  const cv::Size size(frame.camera.width, frame.camera.height);
  if (frame.bgr.empty() || frame.bgr.type() != CV_8UC3)
    return "colour image missing or not 8-bit BGR";
  if (frame.bgr.size() != size) return "colour image size does not match the camera";
  if (!frame.mask.empty() && (frame.mask.type() != CV_8U || frame.mask.size() != size)) {
    return "mask must be 8-bit single channel of the image size";
  }
  if (!frame.occluded.empty() &&
      (frame.occluded.type() != CV_8U || frame.occluded.size() != size)) {
    return "occlusion mask must be 8-bit single channel of the image size";
  }
  if (!frame.depth.empty() && (frame.depth.type() != CV_32F || frame.depth.size() != size)) {
    return "depth must be float metres of the image size";
  }
  if (!frame.points_in_world.empty() &&
      (frame.points_in_world.type() != CV_32FC3 || frame.points_in_world.size() != size)) {
    return "point map must be 3-channel float of the image size";
  }
  if (!frame.cam_from_world.AllFinite()) return "camera pose is not finite";
  return {};
}

Observation BuildObservation(const FrameInput& frame, const DenseDescriptors& descriptors,
                             const ObservationOptions& options, Rng& rng) {
  Observation obs;
  obs.camera = frame.camera;
  obs.cam_from_world = frame.cam_from_world;
  obs.world_from_cam = frame.cam_from_world.Inverse();
  obs.depth_kind =
      frame.depth.empty() && frame.points_in_world.empty() ? DepthKind::kNone : frame.depth_kind;
  const int width = frame.camera.width, height = frame.camera.height;
  obs.mask = cv::Mat::zeros(height, width, CV_8U);
  if (!frame.mask.empty()) obs.mask.setTo(255, frame.mask > 0);

  // Mask statistics.
  double sum_x = 0, sum_y = 0;
  int x_min = width, y_min = height, x_max = -1, y_max = -1;
  for (int y = 0; y < height; ++y) {
    const uint8_t* row = obs.mask.ptr<uint8_t>(y);
    for (int x = 0; x < width; ++x) {
      if (!row[x]) continue;
      ++obs.mask_area;
      sum_x += x + 0.5;
      sum_y += y + 0.5;
      x_min = std::min(x_min, x);
      x_max = std::max(x_max, x);
      y_min = std::min(y_min, y);
      y_max = std::max(y_max, y);
    }
  }
  obs.visible = obs.mask_area >= options.min_mask_pixels;
  if (obs.mask_area == 0) return obs;
  obs.mask_bbox = cv::Rect(x_min, y_min, x_max - x_min + 1, y_max - y_min + 1);
  obs.mask_centroid = Vec2(sum_x / obs.mask_area, sum_y / obs.mask_area);
  if (!obs.visible) return obs;

  // Stratified samples: a grid over the mask bbox with about num_samples occupied cells.
  const double cell =
      std::max(1.0, std::sqrt(static_cast<double>(obs.mask_area) / options.num_samples));
  const int cells_x = static_cast<int>(std::ceil(obs.mask_bbox.width / cell));
  const int cells_y = static_cast<int>(std::ceil(obs.mask_bbox.height / cell));
  std::vector<cv::Point> in_cell;
  for (int cy = 0; cy < cells_y; ++cy) {
    for (int cx = 0; cx < cells_x; ++cx) {
      const int x0 = obs.mask_bbox.x + static_cast<int>(cx * cell);
      const int y0 = obs.mask_bbox.y + static_cast<int>(cy * cell);
      const int x1 = std::min(obs.mask_bbox.x + static_cast<int>((cx + 1) * cell), x_max + 1);
      const int y1 = std::min(obs.mask_bbox.y + static_cast<int>((cy + 1) * cell), y_max + 1);
      in_cell.clear();
      for (int y = y0; y < y1; ++y) {
        const uint8_t* row = obs.mask.ptr<uint8_t>(y);
        for (int x = x0; x < x1; ++x) {
          if (row[x]) in_cell.emplace_back(x, y);
        }
      }
      if (in_cell.empty()) continue;
      const cv::Point p = in_cell[rng.UniformInt(in_cell.size())];
      obs.pixels.emplace_back(p.x + 0.5, p.y + 0.5);
    }
  }

  const size_t n = obs.pixels.size();
  obs.points_in_cam.assign(n, Vec3::Zero());
  obs.points_in_world.assign(n, Vec3::Zero());
  obs.depths_m.assign(n, 0.0);
  obs.valid.assign(n, 0);
  std::vector<double> valid_depths;
  for (size_t j = 0; j < n; ++j) {
    const int x = static_cast<int>(obs.pixels[j].x()), y = static_cast<int>(obs.pixels[j].y());
    if (!frame.depth.empty()) {
      const float z = frame.depth.at<float>(y, x);
      if (std::isfinite(z) && z > 0) {
        obs.depths_m[j] = z;
        obs.points_in_cam[j] = frame.camera.Unproject(obs.pixels[j], z);
        obs.points_in_world[j] = obs.world_from_cam * obs.points_in_cam[j];
        obs.valid[j] = 1;
      }
    } else if (!frame.points_in_world.empty()) {
      const cv::Vec3f p = frame.points_in_world.at<cv::Vec3f>(y, x);
      const Vec3 p_w(p[0], p[1], p[2]);
      if (p_w.allFinite() && p_w.squaredNorm() > 0) {
        obs.points_in_world[j] = p_w;
        obs.points_in_cam[j] = frame.cam_from_world * p_w;
        if (obs.points_in_cam[j].z() > 0) {
          obs.depths_m[j] = obs.points_in_cam[j].z();
          obs.valid[j] = 1;
        }
      }
    }
    if (obs.valid[j]) valid_depths.push_back(obs.depths_m[j]);
  }
  obs.num_valid = static_cast<int>(valid_depths.size());
  if (!valid_depths.empty()) {
    std::nth_element(valid_depths.begin(), valid_depths.begin() + valid_depths.size() / 2,
                     valid_depths.end());
    obs.median_depth_m = valid_depths[valid_depths.size() / 2];
  }

  obs.descriptors = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(n), descriptors.dim);
  std::vector<float> f(descriptors.dim);
  for (size_t j = 0; j < n; ++j) {
    if (descriptors.Sample(obs.pixels[j], f.data())) {
      obs.descriptors.row(static_cast<Eigen::Index>(j)) =
          Eigen::Map<const Eigen::RowVectorXf>(f.data(), descriptors.dim);
    }
  }
  return obs;
}

}  // namespace grcpose
