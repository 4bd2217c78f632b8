#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <new>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "grcpose/core/error.h"
#include "grcpose/core/image_header.h"
#include "grcpose/mesh/mesh_internal.h"

namespace grcpose::mesh_internal {

cv::Mat DecodeTextureBytes(std::string_view bytes, const std::filesystem::path& path) {
  if (const std::string why = CheckDeclaredImageSize(bytes); !why.empty()) {
    throw InputError(path, "texture image: " + why);
  }
  if (bytes.empty() || bytes.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    throw InputError(path, "cannot decode texture image (empty or over 2 GiB)");
  }
  cv::Mat image;
  try {
    const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
    image = cv::imdecode(buffer, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot decode texture image: ") + e.what());
  } catch (const std::bad_alloc&) {
    throw InputError(path, "texture image too large for the available memory");
  }
  if (image.empty()) throw InputError(path, "cannot decode texture image");
  return image;
}

cv::Mat ReadTextureImage(const std::filesystem::path& image_path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(image_path, ec)) return {};
  std::ifstream in(image_path, std::ios::binary);
  if (!in) throw InputError(image_path, "cannot open texture image");
  std::string bytes;
  try {
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  } catch (const std::bad_alloc&) {
    throw InputError(image_path, "texture image too large for the available memory");
  }
  return DecodeTextureBytes(bytes, image_path);
}

Vec3 SampleTextureRgb(const cv::Mat& texture, const Eigen::Vector2f& uv) {
  const int width = texture.cols, height = texture.rows;
  const int channels = texture.channels();
  if (width <= 0 || height <= 0 || texture.depth() != CV_8U || !std::isfinite(uv.x()) ||
      !std::isfinite(uv.y())) {
    return Vec3::Constant(0.5);
  }
  // Repeat wrapping outside [0, 1] (1 itself is the right/top edge, not 0); v is up, image
  // rows go down; texel centres at +0.5.
  auto wrap = [](double t) { return (t < 0.0 || t > 1.0) ? t - std::floor(t) : t; };
  const double u = wrap(uv.x());
  const double v = wrap(uv.y());
  const double x = u * width - 0.5;
  const double y = (1.0 - v) * height - 0.5;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0, fy = y - y0;
  auto texel = [&](int col, int row) -> Vec3 {
    col = std::clamp(col, 0, width - 1);
    row = std::clamp(row, 0, height - 1);
    const unsigned char* p = texture.ptr<unsigned char>(row) + static_cast<size_t>(col) * channels;
    if (channels >= 3) return Vec3(p[2], p[1], p[0]);  // BGR(A) -> RGB
    return Vec3::Constant(p[0]);
  };
  const Vec3 top = (1.0 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0);
  const Vec3 bottom = (1.0 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1);
  return ((1.0 - fy) * top + fy * bottom) / 255.0;
}

}  // namespace grcpose::mesh_internal
