#pragma once

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "grcpose/core/error.h"

namespace grcpose {

// Little helpers for the project's binary cache files (ObjectModel caches): values are written
// in the machine's own byte order (a cache is local to the machine that wrote it).
class BinaryWriter {
 public:
  template <typename T>
  void Pod(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  template <typename T>
  void PodVector(const std::vector<T>& values) {
    static_assert(std::is_trivially_copyable_v<T>);
    Pod<uint64_t>(values.size());
    bytes_.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
  }
  void Bytes(const void* data, size_t size) {
    Pod<uint64_t>(size);
    bytes_.append(static_cast<const char*>(data), size);
  }
  void String(std::string_view s) { Bytes(s.data(), s.size()); }
  // A vector of fixed-size Eigen vectors (contiguous scalars, as Eigen lays them out).
  template <typename V>
  void EigenVectors(const std::vector<V>& values) {
    Pod<uint64_t>(values.size());
    bytes_.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(V));
  }
  // An Eigen matrix or vector (any scalar; column-major data).
  template <typename M>
  void Matrix(const M& m) {
    Pod<int64_t>(m.rows());
    Pod<int64_t>(m.cols());
    bytes_.append(reinterpret_cast<const char*>(m.data()),
                  static_cast<size_t>(m.size()) * sizeof(typename M::Scalar));
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

// Reads what BinaryWriter wrote; every read is bounds-checked and a short or inconsistent file
// throws InputError(path, ...), so a damaged cache never allocates from a bad count.
class BinaryReader {
 public:
  BinaryReader(std::string_view bytes, std::filesystem::path path)
      : bytes_(bytes), path_(std::move(path)) {}
  template <typename T>
  T Pod() {
    static_assert(std::is_trivially_copyable_v<T>);
    T value;
    std::memcpy(&value, Take(sizeof(T)), sizeof(T));
    return value;
  }
  template <typename T>
  std::vector<T> PodVector() {
    const uint64_t n = Count(sizeof(T));
    std::vector<T> values(n);
    if (n > 0) std::memcpy(values.data(), Take(n * sizeof(T)), n * sizeof(T));
    return values;
  }
  template <typename V>
  std::vector<V> EigenVectors() {
    const uint64_t n = Count(sizeof(V));
    std::vector<V> values(n);
    if (n > 0) std::memcpy(static_cast<void*>(values.data()), Take(n * sizeof(V)), n * sizeof(V));
    return values;
  }
  std::string String() {
    const uint64_t n = Count(1);
    return std::string(Take(n), n);
  }
  // Reads into `m`: a fixed-size matrix must match the stored shape, a dynamic one is resized.
  template <typename M>
  void Matrix(M& m) {
    const int64_t rows = Pod<int64_t>(), cols = Pod<int64_t>();
    if (rows < 0 || cols < 0) Fail("truncated or corrupt");
    const uint64_t n = static_cast<uint64_t>(rows) * static_cast<uint64_t>(cols);
    if (cols > 0 && n / static_cast<uint64_t>(cols) != static_cast<uint64_t>(rows)) Fail("corrupt");
    if (n > (bytes_.size() - offset_) / sizeof(typename M::Scalar)) Fail("truncated or corrupt");
    if constexpr (M::RowsAtCompileTime < 0 || M::ColsAtCompileTime < 0) {
      m.resize(rows, cols);
    } else if (rows != M::RowsAtCompileTime || cols != M::ColsAtCompileTime) {
      Fail("corrupt (matrix shape)");
    }
    if (n > 0)
      std::memcpy(m.data(), Take(n * sizeof(typename M::Scalar)), n * sizeof(typename M::Scalar));
  }
  bool AtEnd() const { return offset_ == bytes_.size(); }
  [[noreturn]] void Fail(const std::string& what) const { throw InputError(path_, what); }

 private:
  // An element count that fits in what is left of the file.
  uint64_t Count(size_t element_size) {
    const uint64_t n = Pod<uint64_t>();
    if (element_size > 0 && n > (bytes_.size() - offset_) / element_size)
      Fail("truncated or corrupt");
    return n;
  }
  const char* Take(size_t n) {
    if (n > bytes_.size() - offset_) Fail("truncated or corrupt");
    const char* p = bytes_.data() + offset_;
    offset_ += n;
    return p;
  }
  std::string_view bytes_;
  std::filesystem::path path_;
  size_t offset_ = 0;
};

}  // namespace grcpose
