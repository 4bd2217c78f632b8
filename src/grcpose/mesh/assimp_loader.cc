#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <new>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "grcpose/core/error.h"
#include "grcpose/mesh/mesh_internal.h"

namespace grcpose::mesh_internal {
namespace {

// One placed instance of an assimp sub-mesh, in the file's root frame.
struct Part {
  Mesh mesh;            // vertices, faces, normals, colours and UVs of this part only
  int texture_id = -1;  // into the loader's texture list, -1 when the material has none
  bool has_material_color = false;
  Eigen::Vector3f material_color = Eigen::Vector3f::Constant(0.5f);
};

cv::Mat DecodeEmbedded(const aiTexture& texture, const std::filesystem::path& mesh_path) {
  // Raw texels beyond 2^26 (an 8192 x 8192 image) or compressed sizes beyond int range are
  // rejected before any allocation.
  constexpr uint64_t kMaxTexels = uint64_t{1} << 26;
  if (texture.pcData == nullptr || texture.mWidth == 0 ||
      (texture.mHeight == 0 &&
       texture.mWidth > static_cast<unsigned>(std::numeric_limits<int32_t>::max())) ||
      (texture.mHeight != 0 && uint64_t{texture.mWidth} * texture.mHeight > kMaxTexels)) {
    throw InputError(mesh_path, "embedded texture image has an invalid size");
  }
  if (texture.mHeight == 0) {
    // Compressed (PNG/JPEG) bytes, mWidth of them.
    return DecodeTextureBytes(
        std::string_view(reinterpret_cast<const char*>(texture.pcData), texture.mWidth), mesh_path);
  }
  // Raw ARGB8888 texels; aiTexel stores b, g, r, a in memory.
  cv::Mat image(static_cast<int>(texture.mHeight), static_cast<int>(texture.mWidth), CV_8UC3);
  for (int row = 0; row < image.rows; ++row) {
    for (int col = 0; col < image.cols; ++col) {
      const aiTexel& t = texture.pcData[static_cast<size_t>(row) * image.cols + col];
      image.at<cv::Vec3b>(row, col) = cv::Vec3b(t.b, t.g, t.r);
    }
  }
  return image;
}

class AssimpSceneReader {
 public:
  AssimpSceneReader(const aiScene& scene, const std::filesystem::path& path)
      : scene_(scene), path_(path) {}

  std::vector<Part> ReadParts() {
    std::vector<Part> parts;
    if (scene_.mRootNode != nullptr) {
      Visit(*scene_.mRootNode, aiMatrix4x4(), parts);
    } else {
      for (unsigned m = 0; m < scene_.mNumMeshes; ++m) {
        parts.push_back(MakePart(*scene_.mMeshes[m], aiMatrix4x4()));
      }
    }
    return parts;
  }

  const std::vector<cv::Mat>& textures() const { return textures_; }

 private:
  void Visit(const aiNode& node, const aiMatrix4x4& parent_from_root, std::vector<Part>& parts) {
    // root_from_node = root_from_parent * parent_from_node (assimp matrices act on columns).
    const aiMatrix4x4 root_from_node = parent_from_root * node.mTransformation;
    for (unsigned k = 0; k < node.mNumMeshes; ++k) {
      const unsigned m = node.mMeshes[k];
      if (m < scene_.mNumMeshes) parts.push_back(MakePart(*scene_.mMeshes[m], root_from_node));
    }
    for (unsigned c = 0; c < node.mNumChildren; ++c) {
      Visit(*node.mChildren[c], root_from_node, parts);
    }
  }

  Part MakePart(const aiMesh& source, const aiMatrix4x4& root_from_mesh) {
    Part part;
    Eigen::Matrix4d transform;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) transform(r, c) = root_from_mesh[r][c];
    }
    const Eigen::Matrix3d linear = transform.topLeftCorner<3, 3>();
    const Eigen::Vector3d offset = transform.topRightCorner<3, 1>();
    // Normals transform with the inverse transpose; a mirroring node flips the winding.
    const Eigen::Matrix3d normal_matrix = linear.inverse().transpose();
    const bool mirrored = linear.determinant() < 0.0;

    Mesh& mesh = part.mesh;
    const unsigned n = source.mNumVertices;
    mesh.vertices.resize(n);
    for (unsigned i = 0; i < n; ++i) {
      const aiVector3D& p = source.mVertices[i];
      mesh.vertices[i] = (linear * Eigen::Vector3d(p.x, p.y, p.z) + offset).cast<float>();
    }
    if (source.HasNormals()) {
      mesh.vertex_normals.resize(n);
      for (unsigned i = 0; i < n; ++i) {
        const aiVector3D& q = source.mNormals[i];
        Eigen::Vector3d normal = normal_matrix * Eigen::Vector3d(q.x, q.y, q.z);
        const double norm = normal.norm();
        if (norm > 0.0 && std::isfinite(norm)) normal /= norm;
        mesh.vertex_normals[i] = normal.cast<float>();
      }
    }
    if (source.HasVertexColors(0)) {
      mesh.vertex_colors.resize(n);
      for (unsigned i = 0; i < n; ++i) {
        const aiColor4D& c = source.mColors[0][i];
        mesh.vertex_colors[i] = Eigen::Vector3f(c.r, c.g, c.b);
      }
    }
    if (source.HasTextureCoords(0)) {
      mesh.vertex_uvs.resize(n);
      for (unsigned i = 0; i < n; ++i) {
        const aiVector3D& t = source.mTextureCoords[0][i];
        mesh.vertex_uvs[i] = Eigen::Vector2f(t.x, t.y);
      }
    }
    mesh.faces.reserve(source.mNumFaces);
    for (unsigned f = 0; f < source.mNumFaces; ++f) {
      const aiFace& face = source.mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines carry no surface
      // Indices outside the part stay invalid (-1) for CleanMesh to count.
      const auto index = [n](unsigned i) { return i < n ? static_cast<int>(i) : -1; };
      const int a = index(face.mIndices[0]);
      const int b = index(face.mIndices[1]);
      const int c = index(face.mIndices[2]);
      mesh.faces.emplace_back(a, mirrored ? c : b, mirrored ? b : c);
    }
    if (source.mMaterialIndex < scene_.mNumMaterials) {
      ReadMaterial(*scene_.mMaterials[source.mMaterialIndex], part);
    }
    return part;
  }

  void ReadMaterial(const aiMaterial& material, Part& part) {
    aiString name;
    const bool is_default = material.Get(AI_MATKEY_NAME, name) == AI_SUCCESS &&
                            std::string(name.C_Str()) == AI_DEFAULT_MATERIAL_NAME;
    aiColor4D color;
    if (!is_default && (material.Get(AI_MATKEY_BASE_COLOR, color) == AI_SUCCESS ||
                        material.Get(AI_MATKEY_COLOR_DIFFUSE, color) == AI_SUCCESS)) {
      part.has_material_color = true;
      part.material_color = Eigen::Vector3f(color.r, color.g, color.b);
    }
    aiString texture_path;
    bool found = false;
    for (const aiTextureType type : {aiTextureType_BASE_COLOR, aiTextureType_DIFFUSE}) {
      if (material.GetTextureCount(type) > 0 &&
          material.GetTexture(type, 0, &texture_path) == AI_SUCCESS) {
        found = true;
        break;
      }
    }
    if (found && texture_path.length > 0) part.texture_id = TextureId(texture_path.C_Str());
  }

  // Loads each distinct texture once; -1 when an external image file is absent.
  int TextureId(const std::string& key) {
    if (const auto it = texture_ids_.find(key); it != texture_ids_.end()) return it->second;
    cv::Mat image;
    if (const aiTexture* embedded = scene_.GetEmbeddedTexture(key.c_str())) {
      image = DecodeEmbedded(*embedded, path_);
    } else {
      std::string relative = key;
      std::replace(relative.begin(), relative.end(), '\\', '/');
      std::filesystem::path image_path = relative;
      if (image_path.is_relative()) image_path = path_.parent_path() / image_path;
      image = ReadTextureImage(image_path);
      if (image.empty()) image = ReadTextureImage(path_.parent_path() / image_path.filename());
    }
    int id = -1;
    if (!image.empty()) {
      id = static_cast<int>(textures_.size());
      textures_.push_back(image);
    }
    texture_ids_[key] = id;
    return id;
  }

  const aiScene& scene_;
  const std::filesystem::path& path_;
  std::map<std::string, int> texture_ids_;
  std::vector<cv::Mat> textures_;
};

// Merges parts into one mesh. One texture shared by every part keeps texture + UVs; a mix of
// textures, vertex colours and material colours is baked into per-vertex colours, since Mesh
// holds a single texture image.
Mesh MergeParts(std::vector<Part>& parts, const std::vector<cv::Mat>& textures) {
  Mesh merged;
  size_t total = 0;
  for (const Part& part : parts) total += part.mesh.vertices.size();
  bool all_normals = true, all_colors = true, all_uvs = true, any_color = false;
  bool single_texture = !parts.empty();
  const int first_texture = parts.empty() ? -1 : parts.front().texture_id;
  for (const Part& part : parts) {
    const Mesh& m = part.mesh;
    all_normals &= m.vertex_normals.size() == m.vertices.size();
    all_colors &= m.vertex_colors.size() == m.vertices.size();
    all_uvs &= m.vertex_uvs.size() == m.vertices.size();
    any_color |= m.HasColors() || part.has_material_color || part.texture_id >= 0;
    single_texture &= part.texture_id >= 0 && part.texture_id == first_texture &&
                      m.vertex_uvs.size() == m.vertices.size();
  }
  const bool keep_texture = single_texture;
  const bool bake_colors = !keep_texture && any_color;
  merged.vertices.reserve(total);
  if (all_normals) merged.vertex_normals.reserve(total);
  if (all_uvs) merged.vertex_uvs.reserve(total);
  if ((keep_texture && all_colors) || bake_colors) merged.vertex_colors.reserve(total);
  for (const Part& part : parts) {
    const Mesh& m = part.mesh;
    const int base = static_cast<int>(merged.vertices.size());
    for (const Eigen::Vector3i& f : m.faces) {
      merged.faces.push_back(f.unaryExpr([base](int i) { return i < 0 ? -1 : i + base; }));
    }
    merged.vertices.insert(merged.vertices.end(), m.vertices.begin(), m.vertices.end());
    if (all_normals) {
      merged.vertex_normals.insert(merged.vertex_normals.end(), m.vertex_normals.begin(),
                                   m.vertex_normals.end());
    }
    if (all_uvs) {
      merged.vertex_uvs.insert(merged.vertex_uvs.end(), m.vertex_uvs.begin(), m.vertex_uvs.end());
    }
    if (keep_texture && all_colors) {
      merged.vertex_colors.insert(merged.vertex_colors.end(), m.vertex_colors.begin(),
                                  m.vertex_colors.end());
    } else if (bake_colors) {
      // Precedence per part: its texture at the vertex UV, its vertex colours, its material
      // colour, grey 0.5.
      for (size_t i = 0; i < m.vertices.size(); ++i) {
        Eigen::Vector3f color = part.material_color;
        if (part.texture_id >= 0 && m.vertex_uvs.size() == m.vertices.size()) {
          color = SampleTextureRgb(textures[part.texture_id], m.vertex_uvs[i]).cast<float>();
        } else if (m.HasColors()) {
          color = m.vertex_colors[i];
        }
        merged.vertex_colors.push_back(color);
      }
    }
  }
  if (keep_texture) merged.texture = textures[first_texture];
  return merged;
}

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string_view TrimSpace(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

// assimp 5.2's MTL reader writes a statement that comes before any "newmtl" into a material
// that does not exist yet (a null pointer; found by fuzz/fuzz_obj.cc), so such a library is
// rejected here, before assimp reads it.
void CheckMaterialLibrary(const std::filesystem::path& mtl_path) {
  const std::string text = ReadText(mtl_path);
  std::string_view rest = text;
  while (!rest.empty()) {
    const size_t eol = rest.find_first_of("\r\n");
    const std::string_view line = TrimSpace(rest.substr(0, eol));
    rest.remove_prefix(eol == std::string_view::npos ? rest.size() : eol + 1);
    if (line.empty() || line.front() == '#') continue;
    if (line.substr(0, 6) == "newmtl") return;
    throw InputError(mtl_path, "material statement before the first 'newmtl'");
  }
}

// The material libraries an OBJ names ("mtllib a.mtl [b.mtl ...]"; assimp reads the rest of
// the line as one name), checked where they exist.
void CheckObjMaterialLibraries(const std::filesystem::path& obj_path) {
  std::string extension = obj_path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (extension != ".obj") return;
  const std::string text = ReadText(obj_path);
  for (size_t at = text.find("mtllib"); at != std::string::npos; at = text.find("mtllib", at + 6)) {
    if (at > 0 && text[at - 1] != '\n' && text[at - 1] != '\r') continue;
    const size_t eol = text.find_first_of("\r\n", at);
    const std::string_view names = TrimSpace(
        std::string_view(text).substr(at + 6, eol == std::string::npos ? eol : eol - at - 6));
    std::vector<std::string_view> candidates = {names};
    for (size_t i = 0; i < names.size();) {
      const size_t end = std::min(names.find(' ', i), names.size());
      if (end > i) candidates.push_back(names.substr(i, end - i));
      i = end + 1;
    }
    for (const std::string_view name : candidates) {
      if (name.empty()) continue;
      const std::filesystem::path mtl = obj_path.parent_path() / std::string(name);
      std::error_code ec;
      if (std::filesystem::is_regular_file(mtl, ec)) CheckMaterialLibrary(mtl);
    }
  }
}

Mesh LoadWithAssimpUnchecked(const std::filesystem::path& path) {
  CheckObjMaterialLibraries(path);
  Assimp::Importer importer;
  // Cleaning is CleanMesh's job: no validation/degenerate-removal steps that would hide what
  // was wrong with the file. JoinIdenticalVertices re-shares the per-corner vertices that the
  // OBJ and glTF importers create.
  const aiScene* scene =
      importer.ReadFile(path.string(), aiProcess_Triangulate | aiProcess_JoinIdenticalVertices);
  if (scene == nullptr) {
    throw InputError(path, std::string("cannot load mesh: ") + importer.GetErrorString());
  }
  AssimpSceneReader reader(*scene, path);
  std::vector<Part> parts = reader.ReadParts();
  Mesh mesh = MergeParts(parts, reader.textures());
  if (mesh.vertices.empty()) throw InputError(path, "mesh has no vertices");
  return mesh;
}

}  // namespace

Mesh LoadWithAssimp(const std::filesystem::path& path) {
  try {
    return LoadWithAssimpUnchecked(path);
  } catch (const std::bad_alloc&) {
    throw InputError(path, "mesh too large for the available memory");
  }
}

}  // namespace grcpose::mesh_internal
