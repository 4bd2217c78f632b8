#include "grcpose/track/morphology.h"

#include <algorithm>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace grcpose {

namespace {

constexpr double kNoPixel = 1e30;

// d[i] = min_j cost[j] + (i - j)^2 over the j with a cost below kNoPixel (kNoPixel if none): the
// lower envelope of the parabolas rooted at those j (Felzenszwalb and Huttenlocher's 1-D
// squared distance transform). `root` and `from` are scratch of n and n + 1 entries.
void SquaredDistance1d(const double* cost, int n, double* d, std::vector<int>& root,
                       std::vector<double>& from) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  int k = -1;  // index of the last parabola on the envelope
  for (int q = 0; q < n; ++q) {
    if (cost[q] >= kNoPixel) continue;
    double s = -kInf;
    while (k >= 0) {
      const int p = root[k];
      s = ((cost[q] + double(q) * q) - (cost[p] + double(p) * p)) / (2.0 * (q - p));
      if (s > from[k]) break;
      --k;
    }
    ++k;
    root[k] = q;
    from[k] = k == 0 ? -kInf : s;
    from[k + 1] = kInf;
  }
  if (k < 0) {
    std::fill(d, d + n, kNoPixel);
    return;
  }
  for (int i = 0, j = 0; i < n; ++i) {
    while (from[j + 1] < i) ++j;
    d[i] = double(i - root[j]) * (i - root[j]) + cost[root[j]];
  }
}

// The envelope on the mask's bounding box grown by the radius (nothing beyond it is reached).
cv::Mat EnvelopeDilation(const cv::Mat& mask, int radius_px) {
  // The element's row dy spans |dx| <= round(sqrt(r^2 - dy^2)), that is (no ties: the left
  // side is an integer plus 1/4) g(|dx|)^2 + dy^2 <= r^2 with g(0) = 0, g(h) = h - 1/2 else.
  // Row pass: g(h)^2 of the horizontal distance h to the nearest mask pixel of the row, stored
  // column-major for the column pass, which minimises it plus dy^2 over the rows.
  const int rows = mask.rows, cols = mask.cols;
  std::vector<double> cost(static_cast<size_t>(rows) * cols, kNoPixel);
  std::vector<int> nearest(cols);
  for (int y = 0; y < rows; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    int last = -1;
    for (int x = 0; x < cols; ++x) {
      if (m[x]) last = x;
      nearest[x] = last < 0 ? -1 : x - last;
    }
    last = -1;
    for (int x = cols - 1; x >= 0; --x) {
      if (m[x]) last = x;
      if (last >= 0 && (nearest[x] < 0 || last - x < nearest[x])) nearest[x] = last - x;
      if (nearest[x] < 0) continue;
      const double g = nearest[x] == 0 ? 0.0 : nearest[x] - 0.5;
      cost[static_cast<size_t>(x) * rows + y] = g * g;
    }
  }
  cv::Mat out(mask.size(), CV_8U, cv::Scalar(0));
  std::vector<double> d(rows), from(rows + 1);
  std::vector<int> root(rows);
  const double r2 = double(radius_px) * radius_px;
  for (int x = 0; x < cols; ++x) {
    SquaredDistance1d(cost.data() + static_cast<size_t>(x) * rows, rows, d.data(), root, from);
    for (int y = 0; y < rows; ++y) {
      if (d[y] <= r2) out.at<uint8_t>(y, x) = 255;
    }
  }
  return out;
}

}  // namespace

cv::Mat DilateByEllipse(const cv::Mat& mask, int radius_px) {
  CV_Assert(mask.type() == CV_8U);
  const cv::Mat binary = mask != 0;
  if (radius_px <= 0) return binary;
  // Up to about this radius cv::dilate is the faster of the two (0.1 ms at 3 px on 640x480,
  // against 1.5 ms for the envelope on the whole image).
  constexpr int kMaxDirectRadius = 10;
  if (radius_px <= kMaxDirectRadius) {
    cv::Mat out;
    cv::dilate(binary, out,
               cv::getStructuringElement(cv::MORPH_ELLIPSE,
                                         cv::Size(2 * radius_px + 1, 2 * radius_px + 1)));
    return out;
  }
  const cv::Rect box = cv::boundingRect(binary);
  cv::Mat out(mask.size(), CV_8U, cv::Scalar(0));
  if (box.empty()) return out;
  const cv::Rect reach = cv::Rect(box.x - radius_px, box.y - radius_px, box.width + 2 * radius_px,
                                  box.height + 2 * radius_px) &
                         cv::Rect(0, 0, mask.cols, mask.rows);
  EnvelopeDilation(binary(reach), radius_px).copyTo(out(reach));
  return out;
}

}  // namespace grcpose
