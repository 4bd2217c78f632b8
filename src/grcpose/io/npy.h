#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace grcpose {

// A NumPy .npy array (format 1.0/2.0, little-endian, C order). dtype is one of "f4", "f8",
// "u1"; data holds the raw little-endian bytes.
struct NpyArray {
  std::string dtype;
  std::vector<int64_t> shape;
  std::vector<uint8_t> data;

  int64_t NumElements() const;
  // Element access converted to float/double (any supported dtype), in C order.
  std::vector<float> AsFloat() const;
  std::vector<double> AsDouble() const;
};

// Reads format 1.0/2.0 with descr '<f4', '<f8', '|u1' (or '<u1'), fortran_order False; the
// data length must match the shape exactly. InputError (naming path): magic, version, header,
// dtype, order, size. Writes format 1.0 (2.0 only for headers over 64 KiB), atomically.
NpyArray ReadNpy(const std::filesystem::path& path);
// The same on the bytes of a file already in memory; path names it in errors.
NpyArray ParseNpy(std::string_view bytes, const std::filesystem::path& path);
void WriteNpy(const NpyArray& array, const std::filesystem::path& path);
// std::invalid_argument when the values do not fill the shape.
NpyArray MakeNpyFloat32(const std::vector<float>& values, std::vector<int64_t> shape);
NpyArray MakeNpyFloat64(const std::vector<double>& values, std::vector<int64_t> shape);
NpyArray MakeNpyUint8(const std::vector<uint8_t>& values, std::vector<int64_t> shape);

}  // namespace grcpose
