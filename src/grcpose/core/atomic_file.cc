#include "grcpose/core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <fstream>
#include <sstream>
#include <string>

#include "grcpose/core/error.h"

namespace grcpose {
namespace {

std::filesystem::path TemporaryFor(const std::filesystem::path& path) {
  // Keep the extension last so that extension-sniffing writers (cv::imwrite) still work. The
  // counter keeps two threads of one process that write the same file (e.g. one object model
  // cache shared by two tracks) off each other's temporary.
  static std::atomic<uint64_t> counter{0};
  std::filesystem::path tmp = path;
  tmp.replace_filename(path.stem().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                       std::to_string(counter++) + path.extension().string());
  return tmp;
}

}  // namespace

void WriteViaTemporary(const std::filesystem::path& path,
                       const std::function<void(const std::filesystem::path&)>& write) {
  const std::filesystem::path parent = path.parent_path();
  if (!parent.empty() && !std::filesystem::is_directory(parent)) {
    throw InputError(path, "output directory does not exist");
  }
  const std::filesystem::path tmp = TemporaryFor(path);
  try {
    write(tmp);
    if (!std::filesystem::exists(tmp)) throw InputError(path, "writer produced no file");
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) throw InputError(path, "cannot rename temporary file: " + ec.message());
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw;
  }
}

void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write) {
  WriteViaTemporary(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw InputError(path, "cannot open for writing");
    write(out);
    out.flush();
    if (!out) throw InputError(path, "write failed");
  });
}

void WriteFileAtomically(const std::filesystem::path& path, std::string_view content) {
  WriteFileAtomically(path, [&](std::ostream& out) { out.write(content.data(), content.size()); });
}

}  // namespace grcpose
