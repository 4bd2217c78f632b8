#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string_view>

namespace grcpose {

// Decodes the one PNG layout that depth images use, 16-bit greyscale without interlacing, into
// CV_16UC1 with libdeflate as the inflater. Depth reads dominate the evaluator's VSD cost, and
// libpng and libspng both inflate through zlib, which takes about twice as long as libdeflate on
// these images. Checks the chunk CRCs, the IHDR fields, the exact inflated size and every
// filter type. Returns nullopt for any other layout and for any damage, so that the caller
// falls back to the general decoder (OpenCV), which names the problem.
std::optional<cv::Mat> DecodeGray16Png(std::string_view bytes);

}  // namespace grcpose
