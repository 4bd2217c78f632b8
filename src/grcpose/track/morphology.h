#pragma once

#include <opencv2/core.hpp>

namespace grcpose {

// cv::dilate(mask != 0, out, <cv::MORPH_ELLIPSE element of size 2 r + 1>), pixel for pixel, at
// a cost that does not grow with the radius: above 10 px, a row sweep and then a lower envelope
// of parabolas per column, on the mask's bounding box grown by r (cv::dilate costs the
// element's area per pixel: 30 ms at 60 px on 640x480, 1.5 ms this way); up to 10 px,
// cv::dilate itself, which is faster there. Output 0/255; radius_px <= 0 returns mask != 0.
cv::Mat DilateByEllipse(const cv::Mat& mask, int radius_px);

}  // namespace grcpose
