#pragma once

// Helpers shared by the io/ readers and writers (not part of the public API).

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "grcpose/geometry/so3.h"

namespace grcpose::io_internal {

// Whole file as bytes. InputError "file not found" / "not a regular file" / "cannot read file".
std::string ReadFileBytes(const std::filesystem::path& path);

// Shortest decimal text that parses back to exactly v (std::to_chars), e.g. "0.1", "-1", "1e-05".
std::string FormatDouble(double v);

std::string_view Trim(std::string_view s);
std::vector<std::string_view> SplitWhitespace(std::string_view s);

// A whole token as a double (a leading '+' is accepted). Returns an empty string on success,
// otherwise why the token is not a finite number.
std::string ParseFiniteDouble(std::string_view token, double* value);
// A whole token of decimal digits that fits an int (no sign).
bool ParseNonNegativeInt(std::string_view token, int* value);

// BOP stores millimetres, grcpose metres. MmToM divides (one correctly rounded operation, so
// 250.5 mm reads as exactly the double 0.2505). MToMm picks, among the doubles next to
// m * 1000, one that reads back to exactly m with the shortest decimal text, so that
// read -> write reproduces the original millimetre values and write -> read the metres.
inline double MmToM(double mm) { return mm / 1000.0; }
double MToMm(double m);

// Empty when r is a rotation up to the reading tolerance (||R^T R - I||_F <= 1e-2, det > 0);
// otherwise what is wrong.
std::string CheckRotation(const Mat3& r);
// A checked rotation snapped onto SO(3): projected (SVD) unless already orthonormal to 1e-12,
// in which case it is kept bit-exact so that write -> read round trips.
Mat3 CleanRotation(const Mat3& r);

// Empty when k is a pinhole intrinsic matrix [fx 0 cx; 0 fy cy; 0 0 1] with finite entries and
// fx, fy > 0; otherwise what is wrong.
std::string CheckIntrinsics(const Mat3& k);

// Parses a JSON file; InputError for a missing file, invalid JSON (with the parser's
// position) or nesting deeper than kMaxJsonDepth.
inline constexpr int kMaxJsonDepth = 64;
nlohmann::json ReadJsonFile(const std::filesystem::path& path);
// Deterministic pretty printing: 2-space indentation, one object member per line, except that
// arrays and objects holding only scalars go on one line ("[1, 2, 3]", {"a": 1, "b": 2});
// numbers as nlohmann prints them (round-trip exact), member order as inserted, final newline.
std::string DumpJson(const nlohmann::ordered_json& j);

}  // namespace grcpose::io_internal
