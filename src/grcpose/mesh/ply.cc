#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <new>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "grcpose/core/error.h"
#include "grcpose/mesh/mesh_internal.h"

namespace grcpose::mesh_internal {
namespace {

// Vertex and face counts beyond int range cannot be indexed by Mesh::faces.
constexpr int64_t kMaxPlyItems = std::numeric_limits<int32_t>::max();

enum class Type { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParseType(std::string_view name, Type& type) {
  static constexpr std::pair<std::string_view, Type> kNames[] = {
      {"char", Type::kInt8},      {"int8", Type::kInt8},       {"uchar", Type::kUint8},
      {"uint8", Type::kUint8},    {"short", Type::kInt16},     {"int16", Type::kInt16},
      {"ushort", Type::kUint16},  {"uint16", Type::kUint16},   {"int", Type::kInt32},
      {"int32", Type::kInt32},    {"uint", Type::kUint32},     {"uint32", Type::kUint32},
      {"float", Type::kFloat32},  {"float32", Type::kFloat32}, {"double", Type::kFloat64},
      {"float64", Type::kFloat64}};
  for (const auto& [n, t] : kNames) {
    if (n == name) {
      type = t;
      return true;
    }
  }
  return false;
}

int TypeSize(Type type) {
  switch (type) {
    case Type::kInt8:
    case Type::kUint8:
      return 1;
    case Type::kInt16:
    case Type::kUint16:
      return 2;
    case Type::kInt32:
    case Type::kUint32:
    case Type::kFloat32:
      return 4;
    case Type::kFloat64:
      return 8;
  }
  return 0;
}

// Full-scale value of an integer colour channel (uchar colours are 0..255); 1 for floats.
double ColorScale(Type type) {
  switch (type) {
    case Type::kUint8:
    case Type::kInt8:
      return 255.0;
    case Type::kUint16:
    case Type::kInt16:
      return 65535.0;
    default:
      return 1.0;
  }
}

struct Property {
  std::string name;
  Type type = Type::kFloat32;
  bool is_list = false;
  Type count_type = Type::kUint8;
};

struct Element {
  std::string name;
  int64_t count = 0;
  std::vector<Property> properties;
};

enum class Format { kAscii, kBinaryLittle, kBinaryBig };

// Reads scalars from the PLY body in any of the three encodings.
class BodyReader {
 public:
  BodyReader(const std::filesystem::path& path, std::string_view body, Format format)
      : path_(path), body_(body), format_(format) {}

  double Read(Type type, const char* what) {
    if (format_ == Format::kAscii) return ReadAscii(what);
    const int size = TypeSize(type);
    if (pos_ + size > body_.size()) {
      throw InputError(path_, std::string("truncated binary PLY while reading ") + what);
    }
    unsigned char bytes[8];
    std::memcpy(bytes, body_.data() + pos_, size);
    pos_ += size;
    const bool file_big = format_ == Format::kBinaryBig;
    const bool host_big = std::endian::native == std::endian::big;
    if (file_big != host_big) {
      for (int i = 0; i < size / 2; ++i) std::swap(bytes[i], bytes[size - 1 - i]);
    }
    switch (type) {
      case Type::kInt8:
        return static_cast<double>(static_cast<int8_t>(bytes[0]));
      case Type::kUint8:
        return static_cast<double>(bytes[0]);
      case Type::kInt16:
        return Decode<int16_t>(bytes);
      case Type::kUint16:
        return Decode<uint16_t>(bytes);
      case Type::kInt32:
        return Decode<int32_t>(bytes);
      case Type::kUint32:
        return Decode<uint32_t>(bytes);
      case Type::kFloat32:
        return Decode<float>(bytes);
      case Type::kFloat64:
        return Decode<double>(bytes);
    }
    return 0.0;
  }

 private:
  template <typename T>
  static double Decode(const unsigned char* bytes) {
    T value;
    std::memcpy(&value, bytes, sizeof(T));
    return static_cast<double>(value);
  }

  double ReadAscii(const char* what) {
    while (pos_ < body_.size() && std::isspace(static_cast<unsigned char>(body_[pos_]))) ++pos_;
    if (pos_ >= body_.size()) {
      throw InputError(path_, std::string("truncated ASCII PLY while reading ") + what);
    }
    const char* begin = body_.data() + pos_;
    if (*begin == '+') ++begin;  // from_chars rejects an explicit plus sign
    const char* end = body_.data() + body_.size();
    double value = 0.0;
    const auto result = std::from_chars(begin, end, value);
    if (result.ec == std::errc::result_out_of_range) {
      // Overflowing literals read as +-inf so that cleaning drops them like other non-finite
      // values instead of failing the whole file.
      value = (*begin == '-') ? -std::numeric_limits<double>::infinity()
                              : std::numeric_limits<double>::infinity();
    } else if (result.ec != std::errc()) {
      size_t token_end = pos_;
      while (token_end < body_.size() &&
             !std::isspace(static_cast<unsigned char>(body_[token_end]))) {
        ++token_end;
      }
      throw InputError(path_,
                       std::string("bad number '") +
                           std::string(body_.substr(pos_, std::min<size_t>(token_end - pos_, 32))) +
                           "' in ASCII PLY while reading " + what);
    }
    const char* token_end = result.ptr;
    while (token_end < end && !std::isspace(static_cast<unsigned char>(*token_end))) ++token_end;
    pos_ = static_cast<size_t>(token_end - body_.data());
    return value;
  }

  const std::filesystem::path& path_;
  std::string_view body_;
  Format format_;
  size_t pos_ = 0;
};

// Slot of a vertex property in the output mesh.
enum class Slot { kNone, kX, kY, kZ, kNx, kNy, kNz, kR, kG, kB, kU, kV };

Slot VertexSlot(const std::string& name) {
  static const std::pair<const char*, Slot> kNames[] = {{"x", Slot::kX},
                                                        {"y", Slot::kY},
                                                        {"z", Slot::kZ},
                                                        {"nx", Slot::kNx},
                                                        {"ny", Slot::kNy},
                                                        {"nz", Slot::kNz},
                                                        {"red", Slot::kR},
                                                        {"green", Slot::kG},
                                                        {"blue", Slot::kB},
                                                        {"r", Slot::kR},
                                                        {"g", Slot::kG},
                                                        {"b", Slot::kB},
                                                        {"diffuse_red", Slot::kR},
                                                        {"diffuse_green", Slot::kG},
                                                        {"diffuse_blue", Slot::kB},
                                                        {"u", Slot::kU},
                                                        {"v", Slot::kV},
                                                        {"s", Slot::kU},
                                                        {"t", Slot::kV},
                                                        {"texture_u", Slot::kU},
                                                        {"texture_v", Slot::kV},
                                                        {"texture_s", Slot::kU},
                                                        {"texture_t", Slot::kV}};
  for (const auto& [n, slot] : kNames) {
    if (name == n) return slot;
  }
  return Slot::kNone;
}

std::string ReadWholeFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open mesh file");
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path, "cannot read mesh file");
  return data;
}

// The PLY header: ASCII lines up to "end_header".
struct PlyHeader {
  std::vector<Element> elements;
  Format format = Format::kAscii;
  std::string texture_file;  // "comment TextureFile <name>"
  size_t body_offset = 0;    // first byte after end_header
};

PlyHeader ParseHeader(std::string_view data, const std::filesystem::path& path) {
  PlyHeader header;
  std::vector<Element>& elements = header.elements;
  Format& format = header.format;
  std::string& texture_file = header.texture_file;
  bool have_format = false;
  size_t pos = 0;
  bool first_line = true;
  bool header_done = false;
  while (pos < data.size()) {
    const size_t eol = data.find('\n', pos);
    if (eol == std::string::npos) break;
    std::string line(data.substr(pos, eol - pos));
    pos = eol + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (first_line) {
      if (line != "ply") throw InputError(path, "not a PLY file (missing 'ply' magic)");
      first_line = false;
      continue;
    }
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "end_header") {
      header_done = true;
      break;
    } else if (keyword == "format") {
      std::string name;
      words >> name;
      if (name == "ascii") {
        format = Format::kAscii;
      } else if (name == "binary_little_endian") {
        format = Format::kBinaryLittle;
      } else if (name == "binary_big_endian") {
        format = Format::kBinaryBig;
      } else {
        throw InputError(path, "unknown PLY format '" + name + "'");
      }
      have_format = true;
    } else if (keyword == "comment") {
      // "comment TextureFile <name>" (MeshLab, BOP models) names the texture image.
      std::string tag;
      words >> tag;
      if (tag == "TextureFile") {
        std::getline(words >> std::ws, texture_file);
      }
    } else if (keyword == "element") {
      Element element;
      if (!(words >> element.name >> element.count) || element.count < 0) {
        throw InputError(path, "bad PLY element line '" + line + "'");
      }
      elements.push_back(std::move(element));
    } else if (keyword == "property") {
      if (elements.empty()) throw InputError(path, "PLY property before any element");
      Property property;
      std::string type_name;
      words >> type_name;
      if (type_name == "list") {
        std::string count_name, item_name;
        words >> count_name >> item_name >> property.name;
        property.is_list = true;
        if (!ParseType(count_name, property.count_type) || !ParseType(item_name, property.type)) {
          throw InputError(path, "bad PLY list property '" + line + "'");
        }
      } else {
        words >> property.name;
        if (!ParseType(type_name, property.type)) {
          throw InputError(path, "unknown PLY property type '" + type_name + "'");
        }
      }
      if (property.name.empty()) throw InputError(path, "bad PLY property '" + line + "'");
      elements.back().properties.push_back(property);
    } else if (keyword.empty() || keyword == "obj_info") {
      continue;
    } else {
      throw InputError(path, "unknown PLY header line '" + line + "'");
    }
  }
  if (first_line) throw InputError(path, "empty file, not a PLY mesh");
  if (!header_done) throw InputError(path, "PLY header has no end_header");
  if (!have_format) throw InputError(path, "PLY header has no format line");

  header.body_offset = pos;
  return header;
}

// Declared counts against the body: every item of an element needs at least its scalar bytes
// (binary) or one character per property (ASCII), so a header cannot make the reader allocate
// more than the file can fill.
void CheckDeclaredCounts(const PlyHeader& header, std::string_view body,
                         const std::filesystem::path& path) {
  const Format format = header.format;
  for (const Element& element : header.elements) {
    if (element.count == 0) continue;
    if ((element.name == "vertex" || element.name == "face") && element.count > kMaxPlyItems) {
      throw InputError(path, "PLY element '" + element.name + "' declares " +
                                 std::to_string(element.count) + " items (limit " +
                                 std::to_string(kMaxPlyItems) + ")");
    }
    int64_t min_bytes = 0;
    for (const Property& p : element.properties) {
      min_bytes += format == Format::kAscii ? 1 : TypeSize(p.is_list ? p.count_type : p.type);
    }
    if (min_bytes == 0) continue;  // an element without properties reads nothing
    if (element.count > static_cast<int64_t>(body.size()) / min_bytes) {
      throw InputError(path, "PLY header declares " + std::to_string(element.count) + " '" +
                                 element.name + "' items but the body has only " +
                                 std::to_string(body.size()) + " bytes (truncated file?)");
    }
  }
}

// The vertex element: positions, normals, colours (scaled to [0, 1]) and texture coordinates.
void ReadVertices(const Element& element, BodyReader& reader, const std::filesystem::path& path,
                  Mesh& mesh) {
  std::vector<Slot> slots;
  std::vector<double> color_scale;
  bool has_normal = false, has_color = false, has_u = false, has_v = false;
  int xyz = 0;
  for (const Property& p : element.properties) {
    const Slot slot = p.is_list ? Slot::kNone : VertexSlot(p.name);
    slots.push_back(slot);
    color_scale.push_back(ColorScale(p.type));
    has_normal |= slot == Slot::kNx || slot == Slot::kNy || slot == Slot::kNz;
    has_color |= slot == Slot::kR || slot == Slot::kG || slot == Slot::kB;
    has_u |= slot == Slot::kU;
    has_v |= slot == Slot::kV;
    xyz += (slot == Slot::kX || slot == Slot::kY || slot == Slot::kZ) ? 1 : 0;
  }
  if (xyz < 3) throw InputError(path, "PLY vertex element lacks x, y or z");
  const size_t n = static_cast<size_t>(element.count);
  mesh.vertices.assign(n, Eigen::Vector3f::Zero());
  if (has_normal) mesh.vertex_normals.assign(n, Eigen::Vector3f::Zero());
  if (has_color) mesh.vertex_colors.assign(n, Eigen::Vector3f::Zero());
  if (has_u && has_v) mesh.vertex_uvs.assign(n, Eigen::Vector2f::Zero());
  for (size_t i = 0; i < n; ++i) {
    for (size_t k = 0; k < element.properties.size(); ++k) {
      const Property& p = element.properties[k];
      if (p.is_list) {
        const double count_value = reader.Read(p.count_type, "vertex");
        if (!(count_value >= 0.0) || count_value > 1e9) {
          throw InputError(path, "bad PLY list length in element 'vertex'");
        }
        const int64_t count = static_cast<int64_t>(count_value);
        for (int64_t j = 0; j < count; ++j) reader.Read(p.type, "vertex");
        continue;
      }
      const float value = static_cast<float>(reader.Read(p.type, "vertex"));
      switch (slots[k]) {
        case Slot::kX:
          mesh.vertices[i].x() = value;
          break;
        case Slot::kY:
          mesh.vertices[i].y() = value;
          break;
        case Slot::kZ:
          mesh.vertices[i].z() = value;
          break;
        case Slot::kNx:
          mesh.vertex_normals[i].x() = value;
          break;
        case Slot::kNy:
          mesh.vertex_normals[i].y() = value;
          break;
        case Slot::kNz:
          mesh.vertex_normals[i].z() = value;
          break;
        case Slot::kR:
          mesh.vertex_colors[i].x() = value / color_scale[k];
          break;
        case Slot::kG:
          mesh.vertex_colors[i].y() = value / color_scale[k];
          break;
        case Slot::kB:
          mesh.vertex_colors[i].z() = value / color_scale[k];
          break;
        case Slot::kU:
          if (!mesh.vertex_uvs.empty()) mesh.vertex_uvs[i].x() = value;
          break;
        case Slot::kV:
          if (!mesh.vertex_uvs.empty()) mesh.vertex_uvs[i].y() = value;
          break;
        case Slot::kNone:
          break;
      }
    }
  }
}

// The face element: the index list (or "vertex_index"), fan-triangulated; other face
// properties (per-wedge texcoord lists, flags) are read and ignored.
void ReadFaces(const Element& element, BodyReader& reader, const std::filesystem::path& path,
               Mesh& mesh) {
  int index_property = -1;
  for (size_t k = 0; k < element.properties.size(); ++k) {
    const Property& p = element.properties[k];
    if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index")) {
      index_property = static_cast<int>(k);
    }
  }
  if (index_property < 0) throw InputError(path, "PLY face element has no vertex_indices");
  std::vector<int> polygon;
  for (int64_t i = 0; i < element.count; ++i) {
    for (size_t k = 0; k < element.properties.size(); ++k) {
      const Property& p = element.properties[k];
      if (!p.is_list) {
        reader.Read(p.type, "face");
        continue;
      }
      const double count_value = reader.Read(p.count_type, "face");
      if (!(count_value >= 0.0) || count_value > 1e6) {
        throw InputError(path, "bad PLY face list length");
      }
      const int64_t count = static_cast<int64_t>(count_value);
      polygon.clear();
      for (int64_t j = 0; j < count; ++j) {
        const double index = reader.Read(p.type, "face");
        // Indices beyond int range stay invalid (-1) for CleanMesh to count.
        polygon.push_back(index >= -2147483648.0 && index <= 2147483647.0 ? static_cast<int>(index)
                                                                          : -1);
      }
      if (static_cast<int>(k) != index_property) continue;
      // Fan triangulation of convex polygons; lines and points (< 3 indices) are no faces.
      for (size_t j = 2; j < polygon.size(); ++j) {
        mesh.faces.emplace_back(polygon[0], polygon[j - 1], polygon[j]);
      }
    }
  }
}

// Any other element with properties: read and ignored.
void SkipElement(const Element& element, BodyReader& reader, const std::filesystem::path& path) {
  for (int64_t i = 0; i < element.count; ++i) {
    for (const Property& p : element.properties) {
      if (p.is_list) {
        const double count_value = reader.Read(p.count_type, element.name.c_str());
        if (!(count_value >= 0.0) || count_value > 1e9) {
          throw InputError(path, "bad PLY list length in element '" + element.name + "'");
        }
        const int64_t count = static_cast<int64_t>(count_value);
        for (int64_t j = 0; j < count; ++j) reader.Read(p.type, element.name.c_str());
      } else {
        reader.Read(p.type, element.name.c_str());
      }
    }
  }
}

}  // namespace

Mesh ReadPly(const std::filesystem::path& path) {
  const std::string data = ReadWholeFile(path);
  try {
    return ParsePly(data, path);
  } catch (const std::bad_alloc&) {
    throw InputError(path, "PLY mesh too large for the available memory");
  }
}

Mesh ParsePly(std::string_view data, const std::filesystem::path& path) {
  const PlyHeader header = ParseHeader(data, path);
  const std::string_view body = data.substr(header.body_offset);
  CheckDeclaredCounts(header, body, path);
  BodyReader reader(path, body, header.format);
  Mesh mesh;
  bool saw_vertices = false;
  for (const Element& element : header.elements) {
    if (element.name == "vertex" && !saw_vertices) {
      saw_vertices = true;
      ReadVertices(element, reader, path, mesh);
    } else if (element.name == "face") {
      ReadFaces(element, reader, path, mesh);
    } else if (!element.properties.empty()) {
      SkipElement(element, reader, path);
    }
  }
  if (mesh.vertices.empty()) throw InputError(path, "mesh has no vertices");
  for (Eigen::Vector3f& n : mesh.vertex_normals) {
    const float norm = n.norm();
    if (norm > 0.0f && std::isfinite(norm)) n /= norm;
  }
  if (!header.texture_file.empty()) {
    std::filesystem::path image = header.texture_file;
    if (image.is_relative()) image = path.parent_path() / image;
    mesh.texture = ReadTextureImage(image);
  }
  return mesh;
}

}  // namespace grcpose::mesh_internal
