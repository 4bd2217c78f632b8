// BOP19 results CSV: "scene_id,im_id,obj_id,score,R,t,time", R row-major (9 numbers), t in mm
// (3 numbers), both space-separated; time in seconds for the whole image, -1 when unknown.

#include <cmath>
#include <map>
#include <ostream>
#include <string>
#include <utility>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/io/bop.h"
#include "grcpose/io/io_util.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;
using namespace io_internal;

constexpr std::string_view kHeader = "scene_id,im_id,obj_id,score,R,t,time";
// The BOP toolkit's tolerance for "the same time for every estimate of an image" (seconds).
constexpr double kTimeTolerance = 1e-3;

class LineReader {
 public:
  LineReader(const fs::path& path, int line) : path_(path), line_(line) {}

  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(path_, "line " + std::to_string(line_) + ": " + what);
  }

  int Id(std::string_view field, const char* name) const {
    int id = 0;
    if (!ParseNonNegativeInt(Trim(field), &id)) {
      Fail(std::string(name) + " '" + std::string(field) + "' is not a non-negative integer");
    }
    return id;
  }

  double Number(std::string_view token, const std::string& name) const {
    double v = 0;
    const std::string why = ParseFiniteDouble(Trim(token), &v);
    if (!why.empty()) Fail(name + ": " + why);
    return v;
  }

  std::vector<double> Numbers(std::string_view field, size_t n, const char* name) const {
    const std::vector<std::string_view> tokens = SplitWhitespace(field);
    if (tokens.size() != n) {
      Fail(std::string(name) + " must have " + std::to_string(n) + " numbers, got " +
           std::to_string(tokens.size()));
    }
    std::vector<double> out(n);
    for (size_t i = 0; i < n; ++i) out[i] = Number(tokens[i], name);
    return out;
  }

 private:
  const fs::path& path_;
  int line_;
};

}  // namespace

std::vector<PoseEstimate> ReadResultsCsv(const fs::path& path) {
  return ParseResultsCsv(ReadFileBytes(path), path);
}

std::vector<PoseEstimate> ParseResultsCsv(std::string_view text, const fs::path& path) {
  if (text.empty()) throw InputError(path, "empty file (expected the header line)");
  std::vector<std::string_view> lines;
  {
    std::string_view rest = text;
    while (!rest.empty()) {
      const size_t nl = rest.find('\n');
      if (nl == std::string_view::npos) {
        lines.push_back(rest);
        break;
      }
      lines.push_back(rest.substr(0, nl));
      rest.remove_prefix(nl + 1);
    }
    // A single final newline ends the last line; an extra one ("\n\n") leaves an empty line,
    // which is reported below like any other blank line.
  }
  std::vector<PoseEstimate> estimates;
  std::map<std::pair<int, int>, std::pair<double, int>> time_of_image;  // -> (time, line)
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line_no = static_cast<int>(i) + 1;
    const LineReader r(path, line_no);
    std::string_view line = lines[i];
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);  // CRLF files
    if (Trim(line).empty()) r.Fail("blank line");
    if (i == 0) {
      if (line != kHeader) {
        r.Fail("expected the header '" + std::string(kHeader) + "', got '" + std::string(line) +
               "'");
      }
      continue;
    }
    std::vector<std::string_view> fields;
    size_t start = 0;
    while (true) {
      const size_t comma = line.find(',', start);
      fields.push_back(line.substr(start, comma == std::string_view::npos ? comma : comma - start));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (fields.size() != 7) {
      r.Fail("expected 7 fields, got " + std::to_string(fields.size()));
    }
    PoseEstimate e;
    e.scene_id = r.Id(fields[0], "scene_id");
    e.im_id = r.Id(fields[1], "im_id");
    e.obj_id = r.Id(fields[2], "obj_id");
    e.score = r.Number(fields[3], "score");
    const std::vector<double> rv = r.Numbers(fields[4], 9, "R");
    Mat3 rot;
    rot << rv[0], rv[1], rv[2], rv[3], rv[4], rv[5], rv[6], rv[7], rv[8];
    const std::string why = CheckRotation(rot);
    if (!why.empty()) r.Fail("R " + why);
    e.cam_from_obj.rotation = CleanRotation(rot);
    const std::vector<double> tv = r.Numbers(fields[5], 3, "t");
    e.cam_from_obj.translation = Vec3(MmToM(tv[0]), MmToM(tv[1]), MmToM(tv[2]));
    e.time_s = r.Number(fields[6], "time");
    const auto [it, inserted] = time_of_image.try_emplace({e.scene_id, e.im_id}, e.time_s, line_no);
    if (!inserted && std::abs(it->second.first - e.time_s) > kTimeTolerance) {
      r.Fail("time " + FormatDouble(e.time_s) + " differs from time " +
             FormatDouble(it->second.first) + " on line " + std::to_string(it->second.second) +
             " for the same image (scene_id " + std::to_string(e.scene_id) + ", im_id " +
             std::to_string(e.im_id) + ")");
    }
    estimates.push_back(e);
  }
  return estimates;
}

void WriteResultsCsv(const std::vector<PoseEstimate>& estimates, const fs::path& path) {
  // Rows are validated while they are streamed, so a bad row aborts a partly written temporary
  // file and leaves any existing file at path untouched.
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << kHeader << '\n';
    std::map<std::pair<int, int>, double> time_of_image;
    for (size_t i = 0; i < estimates.size(); ++i) {
      const PoseEstimate& e = estimates[i];
      const auto fail = [&](const std::string& what) {
        throw InputError(path, "estimate " + std::to_string(i) + ": " + what);
      };
      if (e.scene_id < 0 || e.im_id < 0 || e.obj_id < 0) fail("ids must be >= 0");
      if (!std::isfinite(e.score) || !std::isfinite(e.time_s)) fail("score/time not finite");
      const std::string why = CheckRotation(e.cam_from_obj.rotation);
      if (!why.empty()) fail("rotation " + why);
      if (!e.cam_from_obj.translation.allFinite()) fail("translation is not finite");
      const auto [it, inserted] = time_of_image.try_emplace({e.scene_id, e.im_id}, e.time_s);
      if (!inserted && std::abs(it->second - e.time_s) > kTimeTolerance) {
        fail("time differs from an earlier estimate of the same image");
      }
      out << e.scene_id << ',' << e.im_id << ',' << e.obj_id << ',' << FormatDouble(e.score) << ',';
      const Mat3& r = e.cam_from_obj.rotation;
      for (int k = 0; k < 9; ++k) out << (k ? " " : "") << FormatDouble(r(k / 3, k % 3));
      out << ',';
      for (int k = 0; k < 3; ++k) {
        out << (k ? " " : "") << FormatDouble(MToMm(e.cam_from_obj.translation[k]));
      }
      out << ',' << FormatDouble(e.time_s) << '\n';
    }
  });
}

}  // namespace grcpose
