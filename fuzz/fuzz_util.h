#pragma once

// Shared helpers of the fuzz targets (fuzz/README in docs/ARCHITECTURE.md, section 2).
//
// Targets whose parser takes a path write the input to a file in a per-process temporary folder
// (removed at exit); a target returns 0 on grcpose::InputError, the parsers' documented
// reaction to bad input. Everything else (a crash, a sanitizer report, another exception
// escaping) is a finding.

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace grcpose::fuzz {

// The folder grcpose-fuzz-<pid> under the system temporary directory, created on first use.
inline const std::filesystem::path& TempDir() {
  static const std::filesystem::path dir = [] {
    std::filesystem::path d =
        std::filesystem::temp_directory_path() / ("grcpose-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(TempDir(), ec);
    });
    return d;
  }();
  return dir;
}

// Writes bytes to TempDir()/name (replacing it) and returns the path.
inline std::filesystem::path WriteTemp(const std::string& name, std::string_view bytes) {
  const std::filesystem::path path = TempDir() / name;
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

inline std::string_view AsView(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

}  // namespace grcpose::fuzz
