#include "grcpose/io/io_util.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <new>
#include <sstream>

#include "grcpose/core/error.h"

namespace grcpose::io_internal {

std::string ReadFileBytes(const std::filesystem::path& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) throw InputError(path, "file not found");
  if (!std::filesystem::is_regular_file(status)) throw InputError(path, "not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open file for reading");
  try {
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw InputError(path, "cannot read file");
    return bytes;
  } catch (const std::bad_alloc&) {
    throw InputError(path, "file too large for the available memory");
  }
}

std::string FormatDouble(double v) {
  std::array<char, 64> buf;
  const auto result = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), result.ptr);
}

std::string_view Trim(std::string_view s) {
  const auto is_space = [](char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
  };
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> SplitWhitespace(std::string_view s) {
  std::vector<std::string_view> tokens;
  size_t i = 0;
  const auto is_space = [](char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
  };
  while (i < s.size()) {
    while (i < s.size() && is_space(s[i])) ++i;
    const size_t begin = i;
    while (i < s.size() && !is_space(s[i])) ++i;
    if (i > begin) tokens.push_back(s.substr(begin, i - begin));
  }
  return tokens;
}

std::string ParseFiniteDouble(std::string_view token, double* value) {
  // Messages are assembled by appending (operator+ on a literal trips GCC 12's -Wrestrict).
  const auto why = [&](std::string_view reason) {
    std::string msg;
    msg += '\'';
    msg += token;
    msg += "' ";
    msg += reason;
    return msg;
  };
  std::string_view digits = token;
  if (!digits.empty() && digits.front() == '+') {
    digits.remove_prefix(1);
    if (!digits.empty() && digits.front() == '-') digits = {};
  }
  if (digits.empty()) return why("is not a number");
  double v = 0.0;
  const auto result = std::from_chars(digits.data(), digits.data() + digits.size(), v);
  if (result.ec == std::errc::result_out_of_range) return why("is out of the range of a double");
  if (result.ec != std::errc() || result.ptr != digits.data() + digits.size()) {
    return why("is not a number");
  }
  if (!std::isfinite(v)) return why("is not a finite number");
  *value = v;
  return {};
}

bool ParseNonNegativeInt(std::string_view token, int* value) {
  if (token.empty() || token.size() > 10) return false;
  for (const char c : token) {
    if (c < '0' || c > '9') return false;
  }
  int64_t v = 0;
  for (const char c : token) v = v * 10 + (c - '0');
  if (v > std::numeric_limits<int>::max()) return false;
  *value = static_cast<int>(v);
  return true;
}

double MToMm(double m) {
  const double guess = m * 1000.0;
  if (!std::isfinite(guess)) return guess;
  // |d - 1000 m| <= 500 ulp(m) <= about 1 ulp(d) for any d that reads back as m, so such d lie
  // within a few steps of the product.
  double best = guess;
  size_t best_len = std::numeric_limits<size_t>::max();
  double best_dist = std::numeric_limits<double>::infinity();
  std::array<double, 7> candidates;
  candidates[0] = guess;
  double up = guess, down = guess;
  for (int i = 1; i <= 3; ++i) {
    up = std::nextafter(up, std::numeric_limits<double>::infinity());
    down = std::nextafter(down, -std::numeric_limits<double>::infinity());
    candidates[2 * i - 1] = up;
    candidates[2 * i] = down;
  }
  for (const double c : candidates) {
    if (MmToM(c) != m) continue;
    const size_t len = FormatDouble(c).size();
    const double dist = std::abs(c - guess);
    if (len < best_len || (len == best_len && dist < best_dist)) {
      best = c;
      best_len = len;
      best_dist = dist;
    }
  }
  return best;
}

std::string CheckRotation(const Mat3& r) {
  if (!r.allFinite()) return "has non-finite entries";
  const double err = (r.transpose() * r - Mat3::Identity()).norm();
  if (!(err <= 1e-2)) {
    std::ostringstream msg;
    msg << "is not a rotation: ||R^T R - I||_F = " << err << " > 0.01";
    return msg.str();
  }
  if (r.determinant() <= 0) return "is a reflection (det < 0), not a rotation";
  return {};
}

Mat3 CleanRotation(const Mat3& r) {
  if ((r.transpose() * r - Mat3::Identity()).norm() <= 1e-12 && r.determinant() > 0) return r;
  return ProjectToSo3(r);
}

std::string CheckIntrinsics(const Mat3& k) {
  if (!k.allFinite()) return "has non-finite entries";
  std::ostringstream msg;
  if (!(k(0, 0) > 0)) {
    msg << "fx = " << k(0, 0) << " must be > 0";
    return msg.str();
  }
  if (!(k(1, 1) > 0)) {
    msg << "fy = " << k(1, 1) << " must be > 0";
    return msg.str();
  }
  if (k(0, 1) != 0.0 || k(1, 0) != 0.0) {
    return "has non-zero skew or off-diagonal terms (K[0][1], K[1][0] must be 0)";
  }
  if (k(2, 0) != 0.0 || k(2, 1) != 0.0 || k(2, 2) != 1.0) return "last row must be [0, 0, 1]";
  return {};
}

nlohmann::json ReadJsonFile(const std::filesystem::path& path) {
  const std::string bytes = ReadFileBytes(path);
  // Nesting is bounded because printing a value (error messages) recurses once per level.
  const auto limit_depth = [&path](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
    if (depth > kMaxJsonDepth) {
      throw InputError(
          path, "invalid JSON: nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
    }
    return true;
  };
  try {
    return nlohmann::json::parse(bytes, limit_depth);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("invalid JSON: ") + e.what());
  } catch (const std::bad_alloc&) {
    throw InputError(path, "JSON too large for the available memory");
  }
}

namespace {

bool IsScalar(const nlohmann::ordered_json& j) { return !j.is_object() && !j.is_array(); }

void Dump(const nlohmann::ordered_json& j, int indent, std::string* out) {
  const std::string pad(indent + 2, ' ');
  if (j.is_object()) {
    if (j.empty()) {
      *out += "{}";
      return;
    }
    if (std::all_of(j.begin(), j.end(), IsScalar)) {
      *out += "{";
      bool first = true;
      for (auto it = j.begin(); it != j.end(); ++it) {
        if (!first) *out += ", ";
        first = false;
        *out += nlohmann::ordered_json(it.key()).dump() + ": " + it.value().dump();
      }
      *out += "}";
      return;
    }
    *out += "{\n";
    bool first = true;
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (!first) *out += ",\n";
      first = false;
      *out += pad + nlohmann::ordered_json(it.key()).dump() + ": ";
      Dump(it.value(), indent + 2, out);
    }
    out->push_back('\n');
    out->append(static_cast<size_t>(indent), ' ');
    out->push_back('}');
  } else if (j.is_array()) {
    if (std::all_of(j.begin(), j.end(), IsScalar)) {
      *out += "[";
      for (size_t i = 0; i < j.size(); ++i) {
        if (i > 0) *out += ", ";
        *out += j[i].dump();
      }
      *out += "]";
      return;
    }
    *out += "[\n";
    for (size_t i = 0; i < j.size(); ++i) {
      if (i > 0) *out += ",\n";
      *out += pad;
      Dump(j[i], indent + 2, out);
    }
    out->push_back('\n');
    out->append(static_cast<size_t>(indent), ' ');
    out->push_back(']');
  } else {
    *out += j.dump();
  }
}

}  // namespace

std::string DumpJson(const nlohmann::ordered_json& j) {
  std::string out;
  Dump(j, 0, &out);
  out += "\n";
  return out;
}

}  // namespace grcpose::io_internal
