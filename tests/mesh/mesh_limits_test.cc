// Bounded allocations in the mesh parsers (issue 12, part 2): declared counts are checked
// against the file before anything is allocated, so a damaged header is an InputError.

#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <string>

#include "grcpose/core/error.h"
#include "grcpose/mesh/mesh.h"
#include "grcpose/mesh/mesh_internal.h"
#include "grcpose/mesh/onboarding.h"
#include "testing/testing.h"

namespace grcpose {
namespace {

using ::testing::HasSubstr;

// Writes into the test's temporary folder (testing::TempDir() empties it, so it is taken once
// per test).
std::filesystem::path WriteText(const std::string& name, const std::string& text) {
  static std::string test_name;
  static std::filesystem::path dir;
  const std::string current = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  if (current != test_name) {
    test_name = current;
    dir = testing::TempDir();
  }
  const std::filesystem::path path = dir / name;
  std::ofstream out(path, std::ios::binary);
  out << text;
  return path;
}

std::string PlyHeader(const std::string& format, const std::string& vertex_count) {
  return "ply\nformat " + format + " 1.0\nelement vertex " + vertex_count +
         "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
}

// What LoadMesh throws for path, which must be an InputError naming it.
std::string LoadMeshError(const std::filesystem::path& path) {
  try {
    LoadMesh(path);
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), path);
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an InputError: " << e.what();
    return {};
  }
  ADD_FAILURE() << path << " loaded";
  return {};
}

TEST(PlyLimits, HugeDeclaredVertexCountIsAnInputError) {
  // Used to end in std::bad_alloc (grcpose exited 1 with "internal error").
  for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    const auto path = WriteText("huge.ply", PlyHeader(format, "999999999999") + "0 0 0\n");
    const std::string what = LoadMeshError(path);
    EXPECT_THAT(what, HasSubstr("999999999999")) << format;
    EXPECT_THAT(what, HasSubstr("limit")) << format;
  }
}

TEST(PlyLimits, DeclaredCountsBeyondTheBodyAreTruncation) {
  // 2^31 - 1 vertices pass the index limit but need 24 GB of body.
  auto path =
      WriteText("big.ply", PlyHeader("binary_little_endian", "2147483647") + std::string(36, '\0'));
  EXPECT_THAT(LoadMeshError(path), HasSubstr("truncated"));
  // 1000 ASCII vertices need at least 3000 characters.
  path = WriteText("short.ply", PlyHeader("ascii", "1000") + "0 0 0\n1 0 0\n0 1 0\n");
  EXPECT_THAT(LoadMeshError(path), HasSubstr("body has only"));
  // The face count is checked the same way (a list needs at least its count byte).
  path = WriteText("faces.ply",
                   "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n"
                   "property float y\nproperty float z\nelement face 1000000\n"
                   "property list uchar int vertex_indices\nend_header\n" +
                       std::string(12 + 100, '\0'));
  EXPECT_THAT(LoadMeshError(path), HasSubstr("'face' items"));
}

TEST(PlyLimits, BadListLengthInTheVertexElementIsAnInputError) {
  const auto path =
      WriteText("vertex_list.ply",
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                "property float z\nproperty list uchar float extra\nend_header\n0 0 0 nan\n");
  EXPECT_THAT(LoadMeshError(path), HasSubstr("bad PLY list length"));
}

TEST(PlyLimits, ElementWithoutPropertiesAndAHugeCountIsSkippedAtOnce) {
  const auto start = std::chrono::steady_clock::now();
  const Mesh mesh = mesh_internal::ParsePly(
      "ply\nformat ascii 1.0\nelement nothing 999999999999999\nelement vertex 1\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n",
      "in-memory.ply");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(1));
  ASSERT_EQ(mesh.vertices.size(), 1u);
  EXPECT_EQ(mesh.vertices[0].z(), 3.0f);
}

TEST(PlyLimits, InMemoryParserMatchesTheFileReader) {
  const std::string text =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const Mesh from_file = LoadMesh(WriteText("tri.ply", text));
  const Mesh from_memory = mesh_internal::ParsePly(text, "tri.ply");
  EXPECT_EQ(from_file.vertices, from_memory.vertices);
  EXPECT_EQ(from_file.faces, from_memory.faces);
}

TEST(ObjLimits, FaceIndicesOutsideTheMeshNeverWrapIntoValidOnes) {
  // Whatever assimp does with an index past the vertex list, the loader's faces either index
  // the mesh or hold -1 (invalid, for CleanMesh to drop).
  const auto path = WriteText("far.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 99\n");
  try {
    Mesh mesh = LoadMesh(path);
    for (const Eigen::Vector3i& f : mesh.faces) {
      EXPECT_GE(f.minCoeff(), -1);
      EXPECT_LT(f.maxCoeff(), static_cast<int>(mesh.vertices.size()));
    }
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), path);
  }
}

TEST(ObjLimits, MaterialStatementBeforeNewmtlIsAnInputError) {
  // assimp 5.2 dereferences a null material for it (fuzz/corpus/obj/regress-map-before-newmtl).
  const auto mtl = WriteText("pre.mtl", "# comment\nmap_Kd tex.png\nnewmtl a\n");
  const auto path = WriteText("pre.obj", "mtllib pre.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  try {
    LoadMesh(path);
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), mtl);
    EXPECT_THAT(e.what(), HasSubstr("before the first 'newmtl'"));
  }
  // Comments and blank lines before newmtl are fine.
  WriteText("pre.mtl", "# comment\n\n  \r\nnewmtl a\nKd 1 0 0\n");
  EXPECT_EQ(LoadMesh(path).vertices.size(), 3u);
}

TEST(TextureLimits, TextureDeclaringAHugeSizeIsAnInputErrorNamingIt) {
  // A PNG signature and an IHDR for 60000 x 60000 RGB with no data: rejected before decoding.
  std::string png("\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR\0\0\xea\x60\0\0\xea\x60\x08\x02\0\0\0", 29);
  png += std::string("\0\0\0\0\0\0\0\0IEND\0\0\0\0", 16);
  const auto texture = WriteText("huge.png", png);
  const auto path =
      WriteText("textured.ply",
                "ply\nformat ascii 1.0\ncomment TextureFile huge.png\nelement vertex 3\n"
                "property float x\nproperty float y\nproperty float z\nend_header\n"
                "0 0 0\n1 0 0\n0 1 0\n");
  try {
    LoadMesh(path);
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), texture);
    EXPECT_THAT(e.what(), HasSubstr("exceeds the limit"));
  }
}

TEST(SimilarityJsonLimits, DeepNestingIsAnInputError) {
  const auto path = WriteText("nested.json", std::string(5000, '[') + std::string(5000, ']'));
  try {
    ReadSimilarityJson(path);
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("nested too deeply"));
  }
}

}  // namespace
}  // namespace grcpose
