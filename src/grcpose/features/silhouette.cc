#include "grcpose/features/silhouette.h"

#include <bit>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace grcpose {

Mat3 RotationFromOpticalAxis(const Vec3& direction) {
  return Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), direction.normalized())
      .toRotationMatrix();
}

std::optional<SilhouetteFrame> ComputeSilhouetteFrame(const cv::Mat& mask,
                                                      const PinholeCamera& camera,
                                                      bool align_virtual_axis) {
  if (mask.empty()) return std::nullopt;
  CV_Assert(mask.type() == CV_8UC1);
  double sum_u = 0, sum_v = 0, count = 0;
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* row = mask.ptr<uint8_t>(y);
    for (int x = 0; x < mask.cols; ++x) {
      if (row[x] == 0) continue;
      sum_u += x + 0.5;
      sum_v += y + 0.5;
      count += 1;
    }
  }
  if (count == 0) return std::nullopt;
  SilhouetteFrame frame;
  frame.area_px = count;
  frame.bbox = cv::boundingRect(mask);
  if (align_virtual_axis) {
    const Vec2 mean_uv(sum_u / count, sum_v / count);
    frame.cam_from_virtual = RotationFromOpticalAxis(camera.Ray(mean_uv));
  }
  // Second pass in the virtual camera: a pixel's area there is dA_n / w_z^3 with
  // w = R^T (n, 1) (Jacobian of the rotation homography), dA_n = 1 / (fx fy).
  const Mat3 virtual_from_cam = frame.cam_from_virtual.transpose();
  double area = 0;
  Vec2 moment = Vec2::Zero();
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* row = mask.ptr<uint8_t>(y);
    const double ny = (y + 0.5 - camera.cy) / camera.fy;
    for (int x = 0; x < mask.cols; ++x) {
      if (row[x] == 0) continue;
      const double nx = (x + 0.5 - camera.cx) / camera.fx;
      const Vec3 w = virtual_from_cam * Vec3(nx, ny, 1.0);
      if (w.z() <= 1e-9) continue;
      const double da = 1.0 / (w.z() * w.z() * w.z());
      area += da;
      moment += da * Vec2(w.x() / w.z(), w.y() / w.z());
    }
  }
  if (!(area > 0)) return std::nullopt;
  frame.centroid = moment / area;
  frame.size = std::sqrt(area / (camera.fx * camera.fy));
  return frame;
}

NormalizedSilhouette NormalizeSilhouette(const cv::Mat& mask, const PinholeCamera& camera,
                                         const SilhouetteFrame& frame, int side, double extent,
                                         double inplane_angle_rad) {
  NormalizedSilhouette out;
  out.side = side;
  out.bits.assign((static_cast<size_t>(side) * side + 63) / 64, 0);
  if (mask.empty() || side <= 0) return out;
  // Output index (x, y) -> offset o -> virtual point v -> camera ray -> source pixel index.
  const double scale = frame.size * 2.0 * extent / side;
  const double c = std::cos(inplane_angle_rad), s = std::sin(inplane_angle_rad);
  Mat3 a;
  const double c0 = 0.5 - 0.5 * side;
  a << scale * c, -scale * s, frame.centroid.x() + scale * (c * c0 - s * c0),  //
      scale * s, scale * c, frame.centroid.y() + scale * (s * c0 + c * c0),    //
      0, 0, 1;
  Mat3 k_index;
  k_index << camera.fx, 0, camera.cx - 0.5, 0, camera.fy, camera.cy - 0.5, 0, 0, 1;
  const Mat3 h = k_index * frame.cam_from_virtual * a;
  cv::Matx33d hm;
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) hm(r, col) = h(r, col);
  }
  const cv::Mat binary = mask > 0;
  cv::Mat warped;
  cv::warpPerspective(binary, warped, hm, cv::Size(side, side),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  for (int y = 0; y < side; ++y) {
    const uint8_t* row = warped.ptr<uint8_t>(y);
    for (int x = 0; x < side; ++x) {
      if (row[x] >= 128) {
        const size_t i = static_cast<size_t>(y) * side + x;
        out.bits[i / 64] |= uint64_t{1} << (i % 64);
        ++out.count;
      }
    }
  }
  return out;
}

cv::Mat NormalizedSilhouette::Image() const {
  cv::Mat image(side, side, CV_8U, cv::Scalar(0));
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) {
      const size_t i = static_cast<size_t>(y) * side + x;
      if ((bits[i / 64] >> (i % 64)) & 1u) image.at<uint8_t>(y, x) = 255;
    }
  }
  return image;
}

// Cloned for CPUs with POPCNT (chosen at load time): Debian's baseline x86-64 has none, and
// std::popcount then calls libgcc's bit-twiddling __popcountdi2 per word.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
[[gnu::target_clones("popcnt", "default")]]
#endif
double
SilhouetteIoU(const NormalizedSilhouette& a, const NormalizedSilhouette& b) {
  if (a.side != b.side || a.bits.size() != b.bits.size()) return 0.0;
  int inter = 0, uni = 0;
  for (size_t i = 0; i < a.bits.size(); ++i) {
    inter += std::popcount(a.bits[i] & b.bits[i]);
    uni += std::popcount(a.bits[i] | b.bits[i]);
  }
  return uni > 0 ? static_cast<double>(inter) / uni : 0.0;
}

Vec2 SilhouetteOffset(const Vec2& uv, const PinholeCamera& camera, const SilhouetteFrame& frame,
                      double inplane_angle_rad) {
  const Vec3 n((uv.x() - camera.cx) / camera.fx, (uv.y() - camera.cy) / camera.fy, 1.0);
  const Vec3 w = frame.cam_from_virtual.transpose() * n;
  const Vec2 d = (Vec2(w.x() / w.z(), w.y() / w.z()) - frame.centroid) / frame.size;
  const double c = std::cos(inplane_angle_rad), s = std::sin(inplane_angle_rad);
  return Vec2(c * d.x() + s * d.y(), -s * d.x() + c * d.y());
}

DescriptorLayout ComputeDescriptorLayout(const DenseDescriptors& descriptors, const cv::Mat& mask,
                                         const PinholeCamera& camera, const SilhouetteFrame& frame,
                                         int sectors, double ring_split, double inplane_angle_rad) {
  DescriptorLayout layout;
  layout.dim = descriptors.dim;
  layout.sectors = sectors;
  if (descriptors.empty() || sectors <= 0 || mask.empty() || !(frame.size > 0)) return layout;
  const int dim = descriptors.dim;
  layout.pools.assign(static_cast<size_t>(2 * sectors) * dim, 0.0f);
  layout.valid.assign(2 * sectors, 0);
  layout.global.assign(dim, 0.0f);
  for (int r = 0; r < descriptors.grid_h; ++r) {
    for (int c = 0; c < descriptors.grid_w; ++c) {
      const Vec2 uv = descriptors.CellCentre(r, c);
      const int px = static_cast<int>(std::floor(uv.x())),
                py = static_cast<int>(std::floor(uv.y()));
      if (px < 0 || py < 0 || px >= mask.cols || py >= mask.rows) continue;
      if (mask.at<uint8_t>(py, px) == 0 || !descriptors.CellValid(r, c)) continue;
      const Vec2 o = SilhouetteOffset(uv, camera, frame, inplane_angle_rad);
      // Sector k spans angles [-pi + 2 pi k / sectors, -pi + 2 pi (k + 1) / sectors).
      int sector =
          static_cast<int>(std::floor((std::atan2(o.y(), o.x()) + M_PI) / (2.0 * M_PI) * sectors));
      sector = ((sector % sectors) + sectors) % sectors;
      const int ring = o.norm() < ring_split ? 0 : 1;
      const int pool = ring * sectors + sector;
      const float* cell = descriptors.Cell(r, c);
      float* dst = &layout.pools[static_cast<size_t>(pool) * dim];
      for (int k = 0; k < dim; ++k) {
        dst[k] += cell[k];
        layout.global[k] += cell[k];
      }
      layout.valid[pool] = 1;
      ++layout.cells;
    }
  }
  auto normalize = [dim](float* v) {
    double n2 = 0;
    for (int k = 0; k < dim; ++k) n2 += static_cast<double>(v[k]) * v[k];
    if (n2 <= 1e-24) return false;
    const float inv = static_cast<float>(1.0 / std::sqrt(n2));
    for (int k = 0; k < dim; ++k) v[k] *= inv;
    return true;
  };
  for (int p = 0; p < 2 * sectors; ++p) {
    if (layout.valid[p]) layout.valid[p] = normalize(&layout.pools[static_cast<size_t>(p) * dim]);
  }
  if (layout.cells == 0 || !normalize(layout.global.data())) layout.global.clear();
  return layout;
}

double LayoutSimilarity(const DescriptorLayout& a, const DescriptorLayout& b) {
  if (a.dim != b.dim || a.dim <= 0 || a.global.empty() || b.global.empty()) return 0.0;
  double sum = 0.0;
  int shared = 0;
  if (a.sectors == b.sectors) {
    for (int p = 0; p < a.NumPools(); ++p) {
      if (!a.valid[p] || !b.valid[p]) continue;
      sum += DescriptorDot(&a.pools[static_cast<size_t>(p) * a.dim],
                           &b.pools[static_cast<size_t>(p) * b.dim], a.dim);
      ++shared;
    }
  }
  if (shared == 0) return DescriptorDot(a.global.data(), b.global.data(), a.dim);
  return sum / shared;
}

}  // namespace grcpose
