#pragma once

#include <opencv2/core.hpp>

namespace grcpose {

// cv::dilate(mask != 0, out, <cv::MORPH_ELLIPSE element of size 2 r + 1>), pixel for pixel, at
// a cost that does not grow with the radius: a row sweep, then a lower envelope of parabolas
// per column. cv::dilate costs the element's area per pixel: tens of ms at the radii the mask
// prediction grows silhouettes by. Output 0/255; radius_px <= 0 returns mask != 0.
cv::Mat DilateByEllipse(const cv::Mat& mask, int radius_px);

}  // namespace grcpose
