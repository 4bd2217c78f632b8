// NumPy .npy format (numpy/lib/format.py, "NEP 1"): magic "\x93NUMPY", major and minor version
// bytes, header length (uint16 LE in 1.0, uint32 LE in 2.0), an ASCII Python dict literal
// {'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), } padded with spaces and '\n' so
// that the data starts on a 64-byte boundary, then the raw little-endian C-order data.

#include "grcpose/io/npy.h"

#include <bit>
#include <cstring>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string_view>

#include "grcpose/core/atomic_file.h"
#include "grcpose/core/error.h"
#include "grcpose/io/io_util.h"

namespace grcpose {
namespace {

namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little,
              "NPY data are handled as raw little-endian bytes");

constexpr char kMagic[6] = {'\x93', 'N', 'U', 'M', 'P', 'Y'};

int64_t ItemSize(const std::string& dtype) {
  if (dtype == "f4") return 4;
  if (dtype == "f8") return 8;
  if (dtype == "u1") return 1;
  return 0;
}

// Overflow-checked product of the dimensions; nullopt on a negative dimension or overflow.
std::optional<int64_t> Product(const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (const int64_t d : shape) {
    if (d < 0) return std::nullopt;
    if (d != 0 && n > std::numeric_limits<int64_t>::max() / d) return std::nullopt;
    n *= d;
  }
  return n;
}

std::string ShapeText(const std::vector<int64_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(shape[i]);
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

// Recursive-descent parser for the header dict; only the literal forms numpy writes (strings,
// True/False, tuples of non-negative integers) are accepted.
class HeaderParser {
 public:
  HeaderParser(const fs::path& path, std::string_view text) : path_(path), text_(text) {}

  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(path_, "invalid .npy header: " + what + " in \"" + std::string(text_) + "\"");
  }

  void Parse(std::string* descr, bool* fortran_order, std::vector<int64_t>* shape) {
    bool has_descr = false, has_order = false, has_shape = false;
    Expect('{');
    while (true) {
      SkipSpace();
      if (Peek() == '}') {
        ++pos_;
        break;
      }
      const std::string key = String();
      Expect(':');
      if (key == "descr") {
        *descr = String();
        has_descr = true;
      } else if (key == "fortran_order") {
        *fortran_order = Bool();
        has_order = true;
      } else if (key == "shape") {
        *shape = Tuple();
        has_shape = true;
      } else {
        Fail("unexpected key '" + key + "'");
      }
      SkipSpace();
      if (Peek() == ',') {
        ++pos_;
      } else if (Peek() != '}') {
        Fail("expected ',' or '}'");
      }
    }
    SkipSpace();
    if (pos_ != text_.size()) Fail("trailing characters after the dict");
    if (!has_descr) Fail("missing 'descr'");
    if (!has_order) Fail("missing 'fortran_order'");
    if (!has_shape) Fail("missing 'shape'");
  }

 private:
  char Peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
  void SkipSpace() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\n' ||
                                   text_[pos_] == '\t' || text_[pos_] == '\r')) {
      ++pos_;
    }
  }
  void Expect(char c) {
    SkipSpace();
    if (Peek() != c) Fail(std::string("expected '") + c + "'");
    ++pos_;
  }
  std::string String() {
    SkipSpace();
    const char quote = Peek();
    if (quote != '\'' && quote != '"') Fail("expected a quoted string");
    const size_t end = text_.find(quote, pos_ + 1);
    if (end == std::string_view::npos) Fail("unterminated string");
    std::string s(text_.substr(pos_ + 1, end - pos_ - 1));
    pos_ = end + 1;
    return s;
  }
  bool Bool() {
    SkipSpace();
    if (text_.substr(pos_, 4) == "True") {
      pos_ += 4;
      return true;
    }
    if (text_.substr(pos_, 5) == "False") {
      pos_ += 5;
      return false;
    }
    Fail("expected True or False");
  }
  std::vector<int64_t> Tuple() {
    Expect('(');
    std::vector<int64_t> dims;
    while (true) {
      SkipSpace();
      if (Peek() == ')') {
        ++pos_;
        return dims;
      }
      const size_t begin = pos_;
      while (pos_ < text_.size() && text_[pos_] >= '0' && text_[pos_] <= '9') ++pos_;
      if (pos_ == begin || pos_ - begin > 18) Fail("expected a non-negative dimension");
      int64_t d = 0;
      for (size_t i = begin; i < pos_; ++i) d = d * 10 + (text_[i] - '0');
      dims.push_back(d);
      SkipSpace();
      if (Peek() == ',') {
        ++pos_;
      } else if (Peek() != ')') {
        Fail("expected ',' or ')' in shape");
      }
    }
  }

  const fs::path& path_;
  std::string_view text_;
  size_t pos_ = 0;
};

NpyArray Make(const void* values, size_t count, const std::string& dtype,
              std::vector<int64_t> shape) {
  const std::optional<int64_t> n = Product(shape);
  if (!n || *n != static_cast<int64_t>(count)) {
    throw std::invalid_argument("NPY: " + std::to_string(count) + " values do not fill shape " +
                                ShapeText(shape));
  }
  NpyArray a;
  a.dtype = dtype;
  a.shape = std::move(shape);
  a.data.resize(count * ItemSize(dtype));
  if (!a.data.empty()) std::memcpy(a.data.data(), values, a.data.size());
  return a;
}

}  // namespace

int64_t NpyArray::NumElements() const {
  const std::optional<int64_t> n = Product(shape);
  return n ? *n : -1;
}

std::vector<float> NpyArray::AsFloat() const {
  const std::vector<double> d = AsDouble();
  return std::vector<float>(d.begin(), d.end());
}

std::vector<double> NpyArray::AsDouble() const {
  const int64_t item = ItemSize(dtype);
  if (item == 0) throw std::invalid_argument("NPY: unsupported dtype '" + dtype + "'");
  const size_t n = data.size() / item;
  std::vector<double> out(n);
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* p = data.data() + i * item;
    if (dtype == "f4") {
      float f;
      std::memcpy(&f, p, 4);
      out[i] = f;
    } else if (dtype == "f8") {
      std::memcpy(&out[i], p, 8);
    } else {
      out[i] = *p;
    }
  }
  return out;
}

NpyArray ReadNpy(const fs::path& path) { return ParseNpy(io_internal::ReadFileBytes(path), path); }

NpyArray ParseNpy(std::string_view bytes, const fs::path& path) {
  if (bytes.size() < 10 || std::memcmp(bytes.data(), kMagic, 6) != 0) {
    throw InputError(path, "not a .npy file (bad magic)");
  }
  const int major = static_cast<unsigned char>(bytes[6]);
  const int minor = static_cast<unsigned char>(bytes[7]);
  size_t header_len = 0, header_start = 0;
  if (major == 1 && minor == 0) {
    header_len = static_cast<unsigned char>(bytes[8]) |
                 (static_cast<size_t>(static_cast<unsigned char>(bytes[9])) << 8);
    header_start = 10;
  } else if (major == 2 && minor == 0) {
    if (bytes.size() < 12) throw InputError(path, "truncated .npy header");
    for (int i = 3; i >= 0; --i)
      header_len = (header_len << 8) | static_cast<unsigned char>(bytes[8 + i]);
    header_start = 12;
  } else {
    throw InputError(path, "unsupported .npy version " + std::to_string(major) + "." +
                               std::to_string(minor) + " (1.0 and 2.0 are supported)");
  }
  if (header_start + header_len > bytes.size()) throw InputError(path, "truncated .npy header");
  const std::string_view header(bytes.data() + header_start, header_len);

  std::string descr;
  bool fortran_order = false;
  std::vector<int64_t> shape;
  HeaderParser(path, header).Parse(&descr, &fortran_order, &shape);

  NpyArray a;
  if (descr == "<f4") {
    a.dtype = "f4";
  } else if (descr == "<f8") {
    a.dtype = "f8";
  } else if (descr == "|u1" || descr == "<u1") {
    a.dtype = "u1";
  } else {
    throw InputError(path, "unsupported dtype '" + descr + "' (supported: <f4, <f8, |u1)");
  }
  if (fortran_order) {
    throw InputError(path, "fortran_order True is not supported (C order only)");
  }
  a.shape = shape;
  const std::optional<int64_t> n = Product(shape);
  if (!n) throw InputError(path, "shape " + ShapeText(shape) + " is too large");
  const int64_t item = ItemSize(a.dtype);
  if (*n > std::numeric_limits<int64_t>::max() / item) {
    throw InputError(path, "shape " + ShapeText(shape) + " is too large");
  }
  const uint64_t expected = static_cast<uint64_t>(*n * item);
  const uint64_t actual = bytes.size() - header_start - header_len;
  if (actual != expected) {
    throw InputError(path, "data has " + std::to_string(actual) + " bytes, expected " +
                               std::to_string(expected) + " for shape " + ShapeText(shape) +
                               " of " + descr);
  }
  // The data length equals the file's remaining bytes, so this allocation is bounded by the
  // file size.
  a.data.assign(bytes.begin() + header_start + header_len, bytes.end());
  return a;
}

void WriteNpy(const NpyArray& array, const fs::path& path) {
  const int64_t item = ItemSize(array.dtype);
  if (item == 0) throw InputError(path, "unsupported dtype '" + array.dtype + "'");
  const std::optional<int64_t> n = Product(array.shape);
  if (!n || static_cast<uint64_t>(*n) * item != array.data.size()) {
    throw InputError(path, "data has " + std::to_string(array.data.size()) +
                               " bytes, which does not match shape " + ShapeText(array.shape));
  }
  const std::string descr = array.dtype == "u1" ? "|u1" : "<" + array.dtype;
  std::string dict = "{'descr': '" + descr +
                     "', 'fortran_order': False, 'shape': " + ShapeText(array.shape) + ", }";
  // Version 1.0 unless the header does not fit its 16-bit length field.
  const bool v2 = dict.size() + 1 + 10 > 65535;
  const size_t prefix = v2 ? 12 : 10;
  const size_t total = (prefix + dict.size() + 1 + 63) / 64 * 64;
  dict.append(total - prefix - dict.size() - 1, ' ');
  dict += '\n';
  std::string out(kMagic, 6);
  out += static_cast<char>(v2 ? 2 : 1);
  out += '\0';
  const size_t len = dict.size();
  out += static_cast<char>(len & 0xFF);
  out += static_cast<char>((len >> 8) & 0xFF);
  if (v2) {
    out += static_cast<char>((len >> 16) & 0xFF);
    out += static_cast<char>((len >> 24) & 0xFF);
  }
  out += dict;
  out.append(reinterpret_cast<const char*>(array.data.data()), array.data.size());
  WriteFileAtomically(path, out);
}

NpyArray MakeNpyFloat32(const std::vector<float>& values, std::vector<int64_t> shape) {
  return Make(values.data(), values.size(), "f4", std::move(shape));
}
NpyArray MakeNpyFloat64(const std::vector<double>& values, std::vector<int64_t> shape) {
  return Make(values.data(), values.size(), "f8", std::move(shape));
}
NpyArray MakeNpyUint8(const std::vector<uint8_t>& values, std::vector<int64_t> shape) {
  return Make(values.data(), values.size(), "u1", std::move(shape));
}

}  // namespace grcpose
