#include "grainmesh/io/ply_mesh.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <string>

#include "grainmesh/errors.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::ScratchDir;

SurfaceMesh tetrahedronMesh() {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1.25, 0, 0}, {0, 1, 0}, {0, 0, 1e-3}};
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  mesh.triangleLabels = {{-1, 4}, {-1, 4}, {2, 4}, {0, 7}};
  return mesh;
}

void writeText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string readText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void expectSameMesh(const SurfaceMesh& a, const SurfaceMesh& b) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  for (size_t i = 0; i < a.vertices.size(); ++i)
    for (int k = 0; k < 3; ++k) EXPECT_FLOAT_EQ(a.vertices[i][k], b.vertices[i][k]);
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(a.triangleLabels, b.triangleLabels);
}

void expectInputError(const std::filesystem::path& path, const std::string& fragment) {
  try {
    readPlyMesh(path);
    FAIL() << "expected InputError for " << path;
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find(path.filename().string()), std::string::npos) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << message;
  }
}

TEST(PlyMesh, BinaryRoundTripIsExactForFloatCoordinates) {
  ScratchDir dir;
  const SurfaceMesh mesh = tetrahedronMesh();
  writePlyMesh(dir / "m.ply", mesh);
  const std::string text = readText(dir / "m.ply");
  EXPECT_NE(text.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(text.find("property list uchar int vertex_indices\nproperty int label0\nproperty int label1\n"),
            std::string::npos);
  EXPECT_NE(text.find("property float x"), std::string::npos);
  // header + 4 vertices * 12 bytes + 4 faces * (1 + 20) bytes
  const size_t headerEnd = text.find("end_header\n") + std::strlen("end_header\n");
  EXPECT_EQ(text.size() - headerEnd, 4u * 12 + 4u * 21);
  const SurfaceMesh back = readPlyMesh(dir / "m.ply");
  expectSameMesh(mesh, back);
  EXPECT_TRUE(back.vertexIds.empty());
}

TEST(PlyMesh, AsciiAndDoubleRoundTrip) {
  ScratchDir dir;
  SurfaceMesh mesh = tetrahedronMesh();
  mesh.vertices[1] = {0.1, 1.0 / 3.0, -2.5e7};
  writePlyMesh(dir / "a.ply", mesh, {.encoding = PlyEncoding::kAscii, .precision = PlyVertexPrecision::kDouble});
  const std::string text = readText(dir / "a.ply");
  EXPECT_NE(text.find("format ascii 1.0"), std::string::npos);
  EXPECT_NE(text.find("property double x"), std::string::npos);
  EXPECT_NE(text.find("\n3 0 2 1 -1 4\n"), std::string::npos);
  const SurfaceMesh back = readPlyMesh(dir / "a.ply");
  EXPECT_EQ(back.vertices, mesh.vertices);  // doubles round-trip exactly
  EXPECT_EQ(back.triangles, mesh.triangles);
  EXPECT_EQ(back.triangleLabels, mesh.triangleLabels);

  writePlyMesh(dir / "b.ply", mesh, {.precision = PlyVertexPrecision::kDouble});
  EXPECT_EQ(readPlyMesh(dir / "b.ply").vertices, mesh.vertices);
}

TEST(PlyMesh, EmptyMeshRoundTrips) {
  ScratchDir dir;
  writePlyMesh(dir / "e.ply", SurfaceMesh{});
  const SurfaceMesh back = readPlyMesh(dir / "e.ply");
  EXPECT_EQ(back.vertexCount(), 0u);
  EXPECT_EQ(back.triangleCount(), 0u);
}

TEST(PlyMesh, ReadsForeignLayoutAndIgnoresExtraProperties) {
  ScratchDir dir;
  // Extra vertex/face properties, an extra element, CRLF line ends, comments,
  // property order differing from ours.
  writeText(dir / "f.ply",
            "ply\r\nformat ascii 1.0\r\ncomment made elsewhere\r\nelement vertex 3\r\n"
            "property float nx\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\n"
            "property list uchar float extra\r\n"
            "element face 1\r\nproperty int label1\r\nproperty list uchar uint vertex_indices\r\n"
            "property uchar red\r\nproperty int label0\r\n"
            "element edge 1\r\nproperty int a\r\nproperty int b\r\nend_header\r\n"
            "9 0 0 0 2 1 1\r\n9 1 0 0 0\r\n9 0 1 0 1 7\r\n"
            "5 3 0 1 2 255 -1\r\n0 1\r\n");
  const SurfaceMesh mesh = readPlyMesh(dir / "f.ply");
  ASSERT_EQ(mesh.vertexCount(), 3u);
  EXPECT_EQ(mesh.vertices[1], (Vec3{1, 0, 0}));
  ASSERT_EQ(mesh.triangleCount(), 1u);
  EXPECT_EQ(mesh.triangles[0], (std::array<int32_t, 3>{0, 1, 2}));
  EXPECT_EQ(mesh.triangleLabels[0], (std::array<int32_t, 2>{-1, 5}));
}

TEST(PlyMesh, RejectsMalformedFiles) {
  ScratchDir dir;
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nproperty int label0\nproperty int label1\n"
      "end_header\n";
  const std::string vertices = "0 0 0\n1 0 0\n0 1 0\n";

  writeText(dir / "notply.ply", "solid ascii\n");
  expectInputError(dir / "notply.ply", "not a PLY file");

  writeText(dir / "bigendian.ply", "ply\nformat binary_big_endian 1.0\nend_header\n");
  expectInputError(dir / "bigendian.ply", "binary_big_endian");

  writeText(dir / "noend.ply", "ply\nformat ascii 1.0\nelement vertex 0\n");
  expectInputError(dir / "noend.ply", "end_header");

  writeText(dir / "reversed.ply", header + vertices + "3 0 1 2 4 2\n");
  expectInputError(dir / "reversed.ply", "label0 < label1");

  writeText(dir / "equal.ply", header + vertices + "3 0 1 2 4 4\n");
  expectInputError(dir / "equal.ply", "label0 < label1");

  writeText(dir / "unknown.ply", header + vertices + "3 0 1 2 -2 4\n");
  expectInputError(dir / "unknown.ply", "-1 <= label0");

  writeText(dir / "quad.ply", header + vertices + "4 0 1 2 0 1 2\n");
  expectInputError(dir / "quad.ply", "expected a triangle");

  writeText(dir / "range.ply", header + vertices + "3 0 1 3 1 2\n");
  expectInputError(dir / "range.ply", "vertex index 3");

  writeText(dir / "short.ply", header + vertices);
  expectInputError(dir / "short.ply", "truncated");

  writeText(dir / "nan.ply", header + "0 0 0\nnan 0 0\n0 1 0\n3 0 1 2 1 2\n");
  expectInputError(dir / "nan.ply", "not finite");

  writeText(dir / "word.ply", header + "0 0 0\nabc 0 0\n0 1 0\n3 0 1 2 1 2\n");
  expectInputError(dir / "word.ply", "expected a number");

  writeText(dir / "nolabels.ply",
            "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 0\nproperty list uchar int vertex_indices\nend_header\n");
  expectInputError(dir / "nolabels.ply", "label0");

  expectInputError(dir / "missing.ply", "cannot open");
}

TEST(PlyMesh, RejectsTruncatedBinary) {
  ScratchDir dir;
  writePlyMesh(dir / "m.ply", tetrahedronMesh());
  std::string text = readText(dir / "m.ply");
  text.resize(text.size() - 7);
  writeText(dir / "cut.ply", text);
  expectInputError(dir / "cut.ply", "truncated");
}

// Replaces the first `from` in `text` by `to`.
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// A damaged count used to be allocated as declared (2e9 faces: 40 GB) before any data was read.
TEST(PlyMesh, RejectsCountsTheFileCannotHoldBeforeAllocating) {
  ScratchDir dir;
  writePlyMesh(dir / "m.ply", tetrahedronMesh());
  const std::string binary = readText(dir / "m.ply");
  writeText(dir / "faces.ply", replaced(binary, "element face 4\n", "element face 2000000000\n"));
  expectInputError(dir / "faces.ply", "truncated: the header declares 2000000000 face elements, at least 9 bytes");
  expectInputError(dir / "faces.ply", "only 132 bytes follow the header");  // 4 * 12 + 4 * 21
  writeText(dir / "vertices.ply", replaced(binary, "element vertex 4\n", "element vertex 2000000000\n"));
  expectInputError(dir / "vertices.ply", "declares 2000000000 vertex elements, at least 12 bytes each");

  writePlyMesh(dir / "a.ply", tetrahedronMesh(), {.encoding = PlyEncoding::kAscii});
  const std::string ascii = readText(dir / "a.ply");
  writeText(dir / "ascii.ply", replaced(ascii, "element face 4\n", "element face 100000000000\n"));
  expectInputError(dir / "ascii.ply", "truncated: the header declares 100000000000 face elements");
  // The exact minimum is accepted: "0 0 0\n" is 6 bytes, the last value needs no newline.
  writeText(dir / "tight.ply",
            "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 0\nproperty list uchar int vertex_indices\nproperty int label0\nproperty int label1\n"
            "element pad 2\nproperty int a\nproperty int b\nproperty int c\nend_header\n0 0 0\n0 0 0");
  EXPECT_EQ(readPlyMesh(dir / "tight.ply").triangleCount(), 0u);
}

TEST(PlyMesh, RejectsBytesAfterTheBinaryData) {
  ScratchDir dir;
  writePlyMesh(dir / "m.ply", tetrahedronMesh());
  writeText(dir / "long.ply", readText(dir / "m.ply") + "extra");
  expectInputError(dir / "long.ply", "5 bytes after the last face element");
}

TEST(PlyMesh, WriterRejectsInconsistentMeshAndLeavesNoFile) {
  ScratchDir dir;
  SurfaceMesh mesh = tetrahedronMesh();
  mesh.triangleLabels[1] = {4, -1};
  EXPECT_THROW(writePlyMesh(dir / "bad.ply", mesh), Error);
  mesh = tetrahedronMesh();
  mesh.triangles[0][2] = 9;
  EXPECT_THROW(writePlyMesh(dir / "bad.ply", mesh), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.ply"));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  EXPECT_THROW(writePlyMesh(dir / "no-such-folder" / "m.ply", tetrahedronMesh()), ResourceError);
}

}  // namespace
}  // namespace grainmesh
