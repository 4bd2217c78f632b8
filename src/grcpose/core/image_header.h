#pragma once

// The size an image file declares, checked before a decoder allocates for it (io/ readers and
// mesh textures). Not a decoder: only the PNG IHDR and the JPEG start-of-frame are read.

#include <cstdint>
#include <string>
#include <string_view>

namespace grcpose {

// Largest image any reader accepts: 2^28 pixels (16384 x 16384), sides of at most 2^16.
inline constexpr uint64_t kMaxImagePixels = uint64_t{1} << 28;
inline constexpr uint64_t kMaxImageSide = uint64_t{1} << 16;

// Empty when the bytes are not PNG or JPEG, or declare a size within the limits that the file
// can encode (PNG: the inflated rows / 1032, deflate's largest ratio; JPEG: 3 bytes per pixel /
// 2000); otherwise the reason, for an InputError.
std::string CheckDeclaredImageSize(std::string_view bytes);

}  // namespace grcpose
