#include "grcpose/features/descriptor.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "grcpose/core/error.h"
#include "grcpose/core/parallel.h"
#include "grcpose/io/npy.h"

namespace grcpose {

bool DenseDescriptors::CellValid(int row, int col) const {
  const float* cell = Cell(row, col);
  for (int k = 0; k < dim; ++k) {
    if (cell[k] != 0.0f) return true;
  }
  return false;
}

bool DenseDescriptors::Sample(const Vec2& uv_image, float* out) const {
  if (empty()) return false;
  std::fill(out, out + dim, 0.0f);
  const Vec2 g = ToGrid(uv_image);
  if (!(g.x() >= 0.0 && g.x() <= grid_w && g.y() >= 0.0 && g.y() <= grid_h)) return false;
  // Cell centres sit at half-integers of g; interpolate between the four around g.
  const double fx = g.x() - 0.5, fy = g.y() - 0.5;
  const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
  const double tx = fx - x0, ty = fy - y0;
  double weight_sum = 0.0;
  for (int dy = 0; dy < 2; ++dy) {
    for (int dx = 0; dx < 2; ++dx) {
      const double w = (dx ? tx : 1.0 - tx) * (dy ? ty : 1.0 - ty);
      if (w <= 0.0) continue;
      const int col = std::clamp(x0 + dx, 0, grid_w - 1);
      const int row = std::clamp(y0 + dy, 0, grid_h - 1);
      if (!CellValid(row, col)) continue;
      const float* cell = Cell(row, col);
      const float wf = static_cast<float>(w);
      for (int k = 0; k < dim; ++k) out[k] += wf * cell[k];
      weight_sum += w;
    }
  }
  if (weight_sum <= 1e-9) return false;
  double norm2 = 0.0;
  for (int k = 0; k < dim; ++k) norm2 += static_cast<double>(out[k]) * out[k];
  if (norm2 < 1e-18) {
    std::fill(out, out + dim, 0.0f);
    return false;
  }
  const float inv = static_cast<float>(1.0 / std::sqrt(norm2));
  for (int k = 0; k < dim; ++k) out[k] *= inv;
  return true;
}

void DenseDescriptors::NormalizeCells() {
  const size_t cells = static_cast<size_t>(grid_w) * grid_h;
  for (size_t c = 0; c < cells; ++c) {
    float* cell = data.data() + c * dim;
    double norm2 = 0.0;
    bool finite = true;
    for (int k = 0; k < dim; ++k) {
      if (!std::isfinite(cell[k])) finite = false;
      norm2 += static_cast<double>(cell[k]) * cell[k];
    }
    if (!finite || !(norm2 >= 1e-24)) {
      std::fill(cell, cell + dim, 0.0f);
      continue;
    }
    const float inv = static_cast<float>(1.0 / std::sqrt(norm2));
    for (int k = 0; k < dim; ++k) cell[k] *= inv;
  }
}

float DescriptorDot(const float* a, const float* b, int dim) {
  float s = 0.0f;
  for (int k = 0; k < dim; ++k) s += a[k] * b[k];
  return s;
}

MaskCrop ComputeMaskCrop(const cv::Mat& mask, cv::Size image_size, double enlargement) {
  MaskCrop crop;
  cv::Rect box;
  if (!mask.empty()) box = cv::boundingRect(mask);
  if (box.width > 0 && box.height > 0) {
    // The bbox covers pixels [x, x+w): its continuous centre is x + w/2.
    const double cx = box.x + 0.5 * box.width, cy = box.y + 0.5 * box.height;
    crop.side = enlargement * std::max(box.width, box.height);
    crop.x0 = cx - 0.5 * crop.side;
    crop.y0 = cy - 0.5 * crop.side;
  } else {
    crop.side = std::max(image_size.width, image_size.height);
    crop.x0 = 0.5 * (image_size.width - crop.side);
    crop.y0 = 0.5 * (image_size.height - crop.side);
  }
  return crop;
}

cv::Mat WarpCrop(const cv::Mat& image, const MaskCrop& crop, int out_size, int interpolation) {
  const double k = crop.side / out_size;  // source pixels per output pixel
  // Work on the part of the image the crop touches (plus a filter margin).
  const double sigma = k > 1.5 ? 0.5 * std::sqrt(k * k - 1.0) : 0.0;
  const int pad = static_cast<int>(std::ceil(3.0 * sigma)) + 2;
  const cv::Rect want(static_cast<int>(std::floor(crop.x0)) - pad,
                      static_cast<int>(std::floor(crop.y0)) - pad,
                      static_cast<int>(std::ceil(crop.side)) + 2 * pad + 1,
                      static_cast<int>(std::ceil(crop.side)) + 2 * pad + 1);
  const cv::Rect roi = want & cv::Rect(0, 0, image.cols, image.rows);
  cv::Mat out(out_size, out_size, image.type(), cv::Scalar::all(0));
  if (roi.width <= 0 || roi.height <= 0) return out;
  cv::Mat src = image(roi);
  if (sigma > 0.0) {
    cv::Mat blurred;
    cv::GaussianBlur(src, blurred, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
    src = blurred;
  }
  // Output pixel index j has centre j + 0.5, i.e. source coordinate x0 + (j + 0.5) k, whose
  // OpenCV index (centres at integers) is that minus 0.5.
  cv::Matx23d m(k, 0, crop.x0 - roi.x + 0.5 * k - 0.5, 0, k, crop.y0 - roi.y + 0.5 * k - 0.5);
  cv::warpAffine(src, out, m, out.size(), interpolation | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT,
                 cv::Scalar::all(0));
  return out;
}

std::string BuiltinDescriptorOptions::Validate() const {
  if (num_threads < 1) return "num_threads must be >= 1";
  if (cell_size_px < 4 || cell_size_px % 2 != 0) return "cell_size_px must be even and >= 4";
  if (crop_size_px < 2 * cell_size_px || crop_size_px % cell_size_px != 0) {
    return "crop_size_px must be a multiple of cell_size_px (at least two cells)";
  }
  if (!(crop_enlargement >= 1.0) || !std::isfinite(crop_enlargement)) {
    return "crop_enlargement must be >= 1";
  }
  if (!(gradient_blur_sigma_px >= 0.0) || !std::isfinite(gradient_blur_sigma_px)) {
    return "gradient_blur_sigma_px must be >= 0";
  }
  if (!(flat_gradient_threshold > 0.0) || !std::isfinite(flat_gradient_threshold)) {
    return "flat_gradient_threshold must be > 0";
  }
  if (!(color_weight >= 0.0) || !std::isfinite(color_weight)) return "color_weight must be >= 0";
  return {};
}

BuiltinDescriptorExtractor::BuiltinDescriptorExtractor(const BuiltinDescriptorOptions& options)
    : options_(options) {
  const std::string error = options_.Validate();
  if (!error.empty()) throw OptionsError("BuiltinDescriptorOptions: " + error);
}

namespace {

void CheckImageAndMask(const cv::Mat& bgr, const cv::Mat& mask, int index) {
  const std::string name = fmt::format("image {}", index);
  if (bgr.empty() || bgr.type() != CV_8UC3) throw InputError(name, "expected a CV_8UC3 BGR image");
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != bgr.size())) {
    throw InputError(name, "mask must be CV_8U with the image's size");
  }
}

// [1 2 1] / 4 along both axes of a (rows x cols x channels) block grid, zero outside. Spreads
// each block over its neighbours, like SIFT's bilinear spatial binning.
std::vector<float> SmoothBlocks(const std::vector<float>& in, int rows, int cols, int channels) {
  std::vector<float> tmp(in.size(), 0.0f), out(in.size(), 0.0f);
  auto at = [&](int r, int c) { return (static_cast<size_t>(r) * cols + c) * channels; };
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      float* o = &tmp[at(r, c)];
      const float* m = &in[at(r, c)];
      for (int k = 0; k < channels; ++k) o[k] = 0.5f * m[k];
      if (c > 0) {
        const float* l = &in[at(r, c - 1)];
        for (int k = 0; k < channels; ++k) o[k] += 0.25f * l[k];
      }
      if (c + 1 < cols) {
        const float* rr = &in[at(r, c + 1)];
        for (int k = 0; k < channels; ++k) o[k] += 0.25f * rr[k];
      }
    }
  }
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      float* o = &out[at(r, c)];
      const float* m = &tmp[at(r, c)];
      for (int k = 0; k < channels; ++k) o[k] = 0.5f * m[k];
      if (r > 0) {
        const float* u = &tmp[at(r - 1, c)];
        for (int k = 0; k < channels; ++k) o[k] += 0.25f * u[k];
      }
      if (r + 1 < rows) {
        const float* d = &tmp[at(r + 1, c)];
        for (int k = 0; k < channels; ++k) o[k] += 0.25f * d[k];
      }
    }
  }
  return out;
}

// The crop's colour (CV_32FC3 in [0, 1], premultiplied by the support when masking the
// background), support weight and gradient magnitude and angle (in [0, 2 pi)).
struct CropImages {
  cv::Mat color, weight, magnitude, angle;
};

CropImages PrepareCrop(const BuiltinDescriptorOptions& options, const cv::Mat& bgr,
                       const cv::Mat& mask, const MaskCrop& crop, int n) {
  cv::Mat support8;  // where the crop has object (mask) or at least image content
  if (mask.empty()) {
    support8 = cv::Mat(bgr.size(), CV_8U, cv::Scalar(255));
  } else {
    support8 = mask > 0;
  }
  const cv::Mat crop_bgr = WarpCrop(bgr, crop, n, cv::INTER_LINEAR);
  const cv::Mat crop_support = WarpCrop(support8, crop, n, cv::INTER_LINEAR);

  cv::Mat color;  // CV_32FC3 in [0, 1], premultiplied by the support when masking the background
  crop_bgr.convertTo(color, CV_32F, 1.0 / 255.0);
  cv::Mat weight;
  crop_support.convertTo(weight, CV_32F, 1.0 / 255.0);
  if (options.mask_background && !mask.empty()) {
    cv::Mat weight3;
    cv::merge(std::vector<cv::Mat>{weight, weight, weight}, weight3);
    color = color.mul(weight3);
  }
  cv::Mat grey;
  cv::cvtColor(color, grey, cv::COLOR_BGR2GRAY);
  if (options.gradient_blur_sigma_px > 0.0) {
    cv::GaussianBlur(grey, grey, cv::Size(0, 0), options.gradient_blur_sigma_px);
  }
  cv::Mat gx, gy, magnitude, angle;
  cv::Sobel(grey, gx, CV_32F, 1, 0, 1);  // central differences I(x+1) - I(x-1)
  cv::Sobel(grey, gy, CV_32F, 0, 1, 1);
  cv::cartToPolar(gx, gy, magnitude, angle, false);  // angle in [0, 2 pi)

  return CropImages{color, weight, magnitude, angle};
}

// Per block: 8 orientation bins (linear interpolation in angle), colour sums (c1 w, c2 w, w)
// and mask coverage.
struct BlockSums {
  std::vector<float> orient, chroma, coverage;
};

// Each block row is accumulated by exactly one worker, pixel rows in order, so the sums do not
// depend on the number of workers.
BlockSums AccumulateBlocks(const CropImages& images, int n, int block, int num_threads) {
  constexpr int kBins = 8;
  const int nb = n / block;
  BlockSums sums;
  std::vector<float>& orient = sums.orient;
  std::vector<float>& chroma = sums.chroma;
  std::vector<float>& coverage = sums.coverage;
  orient.assign(static_cast<size_t>(nb) * nb * kBins, 0.0f);
  chroma.assign(static_cast<size_t>(nb) * nb * 3, 0.0f);
  coverage.assign(static_cast<size_t>(nb) * nb, 0.0f);
  const cv::Mat& magnitude = images.magnitude;
  const cv::Mat& angle = images.angle;
  const cv::Mat& color = images.color;
  const cv::Mat& weight = images.weight;
  const float bins_per_radian = static_cast<float>(kBins / (2.0 * M_PI));
  const float inv_sqrt2 = static_cast<float>(1.0 / std::sqrt(2.0));
  const float inv_sqrt6 = static_cast<float>(1.0 / std::sqrt(6.0));
  auto accumulate_block_row = [&](int by0) {
    for (int y = by0 * block; y < (by0 + 1) * block; ++y) {
      const float* mag_row = magnitude.ptr<float>(y);
      const float* ang_row = angle.ptr<float>(y);
      const cv::Vec3f* col_row = color.ptr<cv::Vec3f>(y);
      const float* w_row = weight.ptr<float>(y);
      const int by = y / block;
      for (int x = 0; x < n; ++x) {
        const int bx = x / block;
        const size_t b = static_cast<size_t>(by) * nb + bx;
        const float m = mag_row[x];
        if (m > 0.0f) {
          float f = ang_row[x] * bins_per_radian;
          int b0 = static_cast<int>(f);
          const float w1 = f - b0;
          b0 = b0 % kBins;
          const int b1 = (b0 + 1) % kBins;
          orient[b * kBins + b0] += m * (1.0f - w1);
          orient[b * kBins + b1] += m * w1;
        }
        const float wm = w_row[x];
        coverage[b] += wm;
        const cv::Vec3f& c = col_row[x];  // B, G, R
        const float sum = c[0] + c[1] + c[2];
        if (wm > 0.0f && sum > 1e-4f) {
          // Opponent chromaticity: invariant to intensity scaling (and to premultiplication by
          // the soft mask, which scales all channels alike); dark pixels count less.
          const float w = wm * std::min(1.0f, sum / 0.15f);
          const float inv = 1.0f / sum;
          chroma[b * 3 + 0] += w * (c[2] - c[1]) * inv * inv_sqrt2;
          chroma[b * 3 + 1] += w * (c[2] + c[1] - 2.0f * c[0]) * inv * inv_sqrt6;
          chroma[b * 3 + 2] += w;
        }
      }
    }
  };
  ParallelFor(nb, num_threads, accumulate_block_row);
  return sums;
}

// The descriptor of every cell from its 4x4 smoothed blocks (SIFT layout, Lowe's
// normalisation) and its quadrants' chromaticity.
void FillCells(const BuiltinDescriptorOptions& options, const BlockSums& sums,
               const std::vector<float>& smooth, int nb, int block, DenseDescriptors& out) {
  constexpr int kBins = 8;
  constexpr int kDim = BuiltinDescriptorExtractor::kDim;
  constexpr int kGradientDim = BuiltinDescriptorExtractor::kGradientDim;
  const int nc = out.grid_w;
  const std::vector<float>& coverage = sums.coverage;
  const std::vector<float>& chroma = sums.chroma;
  // SIFT's Gaussian window (sigma = half the descriptor width) at bin offsets -1.5..1.5 bins.
  std::array<float, 4> window;
  for (int a = 0; a < 4; ++a) {
    const double o = a - 1.5;
    window[a] = static_cast<float>(std::exp(-o * o / 8.0));
  }
  const double window_sum = window[0] + window[1] + window[2] + window[3];
  const double mass_per_unit_gradient = block * block * window_sum * window_sum;
  const double flat_mass = options.flat_gradient_threshold * mass_per_unit_gradient;
  const float color_scale = static_cast<float>(0.5 * options.color_weight);
  const float min_coverage = 0.01f * options.cell_size_px * options.cell_size_px;

  std::array<float, kGradientDim> g;
  for (int ci = 0; ci < nc; ++ci) {
    for (int cj = 0; cj < nc; ++cj) {
      // The cell's own 2x2 blocks decide validity.
      float cover = 0.0f;
      for (int a = 1; a <= 2; ++a) {
        for (int b = 1; b <= 2; ++b) {
          const int by = 2 * ci - 1 + a, bx = 2 * cj - 1 + b;
          cover += coverage[static_cast<size_t>(by) * nb + bx];
        }
      }
      if (cover < min_coverage) continue;
      double mass = 0.0;
      std::array<double, 4> chroma_sum{};  // per quadrant: c1 w, c2 w; weights separately
      std::array<double, 4> chroma1{}, chroma2{};
      for (int a = 0; a < 4; ++a) {
        const int by = 2 * ci - 1 + a;
        for (int b = 0; b < 4; ++b) {
          const int bx = 2 * cj - 1 + b;
          float* dst = &g[(a * 4 + b) * kBins];
          if (by < 0 || by >= nb || bx < 0 || bx >= nb) {
            std::fill(dst, dst + kBins, 0.0f);
            continue;
          }
          const size_t blk = static_cast<size_t>(by) * nb + bx;
          const float w = window[a] * window[b];
          for (int k = 0; k < kBins; ++k) {
            dst[k] = w * smooth[blk * kBins + k];
            mass += dst[k];
          }
          const int q = (a / 2) * 2 + (b / 2);
          chroma1[q] += chroma[blk * 3 + 0];
          chroma2[q] += chroma[blk * 3 + 1];
          chroma_sum[q] += chroma[blk * 3 + 2];
        }
      }
      float* cell = out.Cell(ci, cj);
      // Lowe's normalisation: L2, clip at 0.2, L2; then fade out when the cell is flat.
      double norm2 = 0.0;
      for (float v : g) norm2 += static_cast<double>(v) * v;
      const double fade = std::min(1.0, mass / flat_mass);
      if (norm2 > 0.0) {
        float inv = static_cast<float>(1.0 / std::sqrt(norm2));
        double norm2_clipped = 0.0;
        for (float& v : g) {
          v = std::min(v * inv, 0.2f);
          norm2_clipped += static_cast<double>(v) * v;
        }
        inv = static_cast<float>(fade / std::sqrt(norm2_clipped));
        for (int k = 0; k < kGradientDim; ++k) cell[k] = g[k] * inv;
      }
      for (int q = 0; q < 4; ++q) {
        if (chroma_sum[q] > 0.5) {
          cell[kGradientDim + 2 * q] = color_scale * static_cast<float>(chroma1[q] / chroma_sum[q]);
          cell[kGradientDim + 2 * q + 1] =
              color_scale * static_cast<float>(chroma2[q] / chroma_sum[q]);
        }
      }
      cell[kDim - 1] = static_cast<float>(1.0 - fade);
    }
  }
}

}  // namespace

DenseDescriptors BuiltinDescriptorExtractor::Extract(const cv::Mat& bgr, const cv::Mat& mask,
                                                     int index) const {
  CheckImageAndMask(bgr, mask, index);
  constexpr int kBins = 8;
  const int n = options_.crop_size_px;
  const int block = options_.cell_size_px / 2;  // one SIFT spatial bin
  const int nb = n / block;                     // blocks per side
  const int nc = n / options_.cell_size_px;     // cells per side

  const MaskCrop crop = ComputeMaskCrop(mask, bgr.size(), options_.crop_enlargement);
  const CropImages images = PrepareCrop(options_, bgr, mask, crop, n);
  const BlockSums sums = AccumulateBlocks(images, n, block, options_.num_threads);
  const std::vector<float> smooth = SmoothBlocks(sums.orient, nb, nb, kBins);
  DenseDescriptors out;
  out.dim = kDim;
  out.grid_w = out.grid_h = nc;
  out.data.assign(static_cast<size_t>(nc) * nc * kDim, 0.0f);
  out.origin = Vec2(crop.x0, crop.y0);
  out.cell_size = Vec2::Constant(crop.side / nc);
  FillCells(options_, sums, smooth, nb, block, out);
  out.NormalizeCells();
  return out;
}

std::string NpyDescriptorOptions::Validate() const {
  if (directory.empty()) return "directory must be set";
  if (dim < 0) return "dim must be >= 0";
  return {};
}

NpyDescriptorExtractor::NpyDescriptorExtractor(NpyDescriptorOptions options)
    : options_(std::move(options)) {
  const std::string error = options_.Validate();
  if (!error.empty()) throw OptionsError("NpyDescriptorOptions: " + error);
}

std::filesystem::path NpyDescriptorExtractor::MapPath(int index) const {
  return options_.directory / fmt::format("{:06d}.npy", index);
}

DenseDescriptors NpyDescriptorExtractor::Extract(const cv::Mat& bgr, const cv::Mat& /*mask*/,
                                                 int index) const {
  if (index < 0) throw InputError(options_.directory, fmt::format("negative map index {}", index));
  const std::filesystem::path path = MapPath(index);
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError(path, "descriptor map not found");
  }
  const NpyArray array = ReadNpy(path);
  if (array.shape.size() != 3) {
    throw InputError(
        path, fmt::format("expected an H x W x C descriptor map, got rank {}", array.shape.size()));
  }
  if (array.dtype != "f4" && array.dtype != "f8") {
    throw InputError(path, "descriptor map must be float32 or float64, got " + array.dtype);
  }
  const int64_t h = array.shape[0], w = array.shape[1], c = array.shape[2];
  if (h <= 0 || w <= 0 || c <= 0) throw InputError(path, "descriptor map has an empty axis");
  if (options_.dim > 0 && c != options_.dim) {
    throw InputError(path,
                     fmt::format("descriptor map has {} channels, expected {}", c, options_.dim));
  }
  if (bgr.empty()) throw InputError(path, "the image is empty, so the map's extent is unknown");
  DenseDescriptors out;
  out.dim = static_cast<int>(c);
  out.grid_w = static_cast<int>(w);
  out.grid_h = static_cast<int>(h);
  out.data = array.AsFloat();
  out.origin = Vec2::Zero();
  out.cell_size = Vec2(static_cast<double>(bgr.cols) / w, static_cast<double>(bgr.rows) / h);
  out.NormalizeCells();
  return out;
}

}  // namespace grcpose
