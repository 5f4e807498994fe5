#include "grainmesh/io/draco_mesh.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <tuple>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "grainmesh/volume/synth.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::ScratchDir;

// Two tetrahedra sharing a face, as two regions in the void: the shared
// triangle (1|2) meets four void triangles at each of its edges, so its
// vertices carry three label pairs each.
SurfaceMesh twoTetrahedra() {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.25, 0.5, -1.5}};
  // Region 1 is the tetrahedron 0123, region 2 the tetrahedron 0124 below
  // the shared face 012. Normals point from label0 into label1: into the
  // regions from the void, and along -z from 1 into 2 on the shared face.
  mesh.triangles = {{0, 3, 1}, {0, 2, 3}, {1, 3, 2}, {0, 1, 4}, {1, 2, 4}, {2, 0, 4}, {0, 2, 1}};
  mesh.triangleLabels = {{-1, 1}, {-1, 1}, {-1, 1}, {-1, 2}, {-1, 2}, {-1, 2}, {1, 2}};
  return mesh;
}

using testing::synthVolume;

SurfaceMesh sphereBoxesSurface(int64_t n) {
  MemoryVolume volume = synthVolume(SynthShape::kSphereBoxes, {n, n, n});
  return extractMidpointSurface(volume).mesh;
}

// A triangle as its corner positions rotated so the smallest comes first
// (rotation keeps the winding), plus its labels.
using CornerKey = std::array<int64_t, 3>;
using TriangleKey = std::tuple<std::array<CornerKey, 3>, std::array<int32_t, 2>>;

// Positions on a 1e-3 grid: far finer than the midpoint surface's vertex
// spacing, far coarser than the quantisation error.
CornerKey cornerKey(const Vec3& p) {
  return {std::llround(p[0] * 1e3), std::llround(p[1] * 1e3), std::llround(p[2] * 1e3)};
}

std::multiset<TriangleKey> triangleKeys(const SurfaceMesh& mesh) {
  std::multiset<TriangleKey> keys;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    std::array<CornerKey, 3> c{};
    for (int k = 0; k < 3; ++k) c[k] = cornerKey(mesh.vertices[mesh.triangles[t][k]]);
    const int first = static_cast<int>(std::min_element(c.begin(), c.end()) - c.begin());
    std::rotate(c.begin(), c.begin() + first, c.end());
    keys.emplace(c, mesh.triangleLabels[t]);
  }
  return keys;
}

double maxVertexError(const SurfaceMesh& original, const SurfaceMesh& decoded) {
  std::map<CornerKey, Vec3> byKey;
  for (const Vec3& p : decoded.vertices) byKey[cornerKey(p)] = p;
  double worst = 0.0;
  for (const Vec3& p : original.vertices) {
    auto it = byKey.find(cornerKey(p));
    if (it == byKey.end()) return INFINITY;
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(it->second[k] - p[k]));
  }
  return worst;
}

std::string readText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

bool folderHasOnly(const std::filesystem::path& folder, const std::set<std::string>& names) {
  std::set<std::string> found;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) found.insert(entry.path().filename());
  return found == names;
}

TEST(DracoMesh, LosslessRoundTripKeepsTrianglesLabelsAndWinding) {
  ScratchDir dir;
  const SurfaceMesh mesh = twoTetrahedra();
  writeDracoMesh(dir / "m.drc", mesh, {.positionQuantizationBits = 0});
  const SurfaceMesh back = readDracoMesh(dir / "m.drc");
  EXPECT_EQ(back.vertices.size(), mesh.vertices.size());  // points re-merged to shared vertices
  EXPECT_EQ(back.triangles.size(), mesh.triangles.size());
  EXPECT_TRUE(back.vertexIds.empty());
  EXPECT_EQ(triangleKeys(back), triangleKeys(mesh));
  EXPECT_EQ(maxVertexError(mesh, back), 0.0);
}

TEST(DracoMesh, EveryCompressionLevelRoundTrips) {
  ScratchDir dir;
  const SurfaceMesh mesh = twoTetrahedra();
  for (int level : {0, 5, 10}) {
    writeDracoMesh(dir / "m.drc", mesh, {.compressionLevel = level});
    const SurfaceMesh back = readDracoMesh(dir / "m.drc");
    EXPECT_EQ(triangleKeys(back), triangleKeys(mesh)) << "level " << level;
  }
}

TEST(DracoMesh, ExtractedSurfaceRoundTripsWithinQuantisationError) {
  ScratchDir dir;
  const SurfaceMesh mesh = sphereBoxesSurface(16);
  const MeshTopology topology = analyzeTopology(mesh);
  ASSERT_EQ(topology.boundaryVertices.size(), 2u);  // triple lines and quad points exist

  const int bits = 16;
  writeDracoMesh(dir / "s.drc", mesh, {.positionQuantizationBits = bits});
  const SurfaceMesh back = readDracoMesh(dir / "s.drc");
  ASSERT_EQ(back.vertices.size(), mesh.vertices.size());
  ASSERT_EQ(back.triangles.size(), mesh.triangles.size());
  // Bound of docs/formats.md: L / (2^(bits+1) - 2), L = largest bounding box side (+ float rounding).
  Vec3 lo = mesh.vertices[0], hi = mesh.vertices[0];
  for (const Vec3& p : mesh.vertices)
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
  const double side = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  const double bound = side / (std::ldexp(1.0, bits + 1) - 2) + side * 1e-6;
  const double error = maxVertexError(mesh, back);
  EXPECT_GT(error, 0.0);
  EXPECT_LE(error, bound);
  EXPECT_EQ(triangleKeys(back), triangleKeys(mesh));

  // Same structure: facets, boundary edges and quad points survive.
  const MeshTopology backTopology = analyzeTopology(back);
  EXPECT_EQ(backTopology.facets.size(), topology.facets.size());
  EXPECT_EQ(backTopology.boundaryEdges.size(), topology.boundaryEdges.size());
  EXPECT_EQ(backTopology.boundaryVertices.size(), topology.boundaryVertices.size());
  EXPECT_TRUE(backTopology.checks.propertyHolds());
}

TEST(DracoMesh, DebianDecoderReadsTheFile) {
  ScratchDir dir;
  const SurfaceMesh mesh = sphereBoxesSurface(12);
  writeDracoMesh(dir / "s.drc", mesh);
  const std::string command = "draco_decoder -i '" + (dir / "s.drc").string() + "' -o '" +
                              (dir / "s.ply").string() + "' > /dev/null 2>&1";
  if (std::system("command -v draco_decoder > /dev/null 2>&1") != 0) GTEST_SKIP() << "draco_decoder not installed";
  ASSERT_EQ(std::system(command.c_str()), 0);
  const std::string ply = readText(dir / "s.ply");
  const std::string header = ply.substr(0, ply.find("end_header"));
  EXPECT_NE(header.find("element face " + std::to_string(mesh.triangles.size()) + "\n"), std::string::npos)
      << header;
  // draco_decoder's PLY writer keeps positions and faces only: the GENERIC
  // labels attribute is dropped (docs/formats.md), so our reader refuses it.
  EXPECT_NE(header.find("property float x"), std::string::npos) << header;
  EXPECT_EQ(header.find("label"), std::string::npos) << header;
  EXPECT_THROW(readPlyMesh(dir / "s.ply"), InputError);
}

TEST(DracoMesh, CoarseQuantisationThatMergesVerticesIsRefused) {
  ScratchDir dir;
  const SurfaceMesh mesh = sphereBoxesSurface(12);
  try {
    writeDracoMesh(dir / "s.drc", mesh, {.positionQuantizationBits = 3});
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find("raise"), std::string::npos) << error.what();
  }
  EXPECT_TRUE(folderHasOnly(dir.path(), {}));
}

TEST(DracoMesh, BadOptionsAndMeshesAreRejected) {
  ScratchDir dir;
  const SurfaceMesh mesh = twoTetrahedra();
  EXPECT_THROW(writeDracoMesh(dir / "m.drc", mesh, {.positionQuantizationBits = 31}), ConfigError);
  EXPECT_THROW(writeDracoMesh(dir / "m.drc", mesh, {.compressionLevel = 11}), ConfigError);
  SurfaceMesh reversed = mesh;
  reversed.triangleLabels[0] = {1, -1};
  EXPECT_THROW(writeDracoMesh(dir / "m.drc", reversed), Error);
  SurfaceMesh outOfRange = mesh;
  outOfRange.triangles[0][1] = 99;
  EXPECT_THROW(writeDracoMesh(dir / "m.drc", outOfRange), Error);
  EXPECT_TRUE(folderHasOnly(dir.path(), {}));
}

TEST(DracoMesh, UnwritablePathIsAResourceErrorAndLeavesNoFile) {
  ScratchDir dir;
  EXPECT_THROW(writeDracoMesh(dir / "missing" / "m.drc", twoTetrahedra()), ResourceError);
  // The final name is taken by a folder: the rename fails, the temporary goes.
  std::filesystem::create_directories(dir / "taken.drc" / "inside");
  EXPECT_THROW(writeDracoMesh(dir / "taken.drc", twoTetrahedra()), ResourceError);
  EXPECT_TRUE(folderHasOnly(dir.path(), {"taken.drc"}));
}

TEST(DracoMesh, UnreadableFilesAreInputErrors) {
  ScratchDir dir;
  EXPECT_THROW(readDracoMesh(dir / "none.drc"), InputError);
  {
    std::ofstream(dir / "junk.drc") << "this is not a draco file";
  }
  EXPECT_THROW(readDracoMesh(dir / "junk.drc"), InputError);
  // A truncated file.
  writeDracoMesh(dir / "m.drc", twoTetrahedra());
  const std::string bytes = readText(dir / "m.drc");
  {
    std::ofstream(dir / "cut.drc", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  try {
    readDracoMesh(dir / "cut.drc");
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("cut.drc"), std::string::npos) << error.what();
  }
}

TEST(DracoMesh, MeshWithoutLabelsIsAnInputError) {
  ScratchDir dir;
  if (std::system("command -v draco_encoder > /dev/null 2>&1") != 0) GTEST_SKIP() << "draco_encoder not installed";
  writePlyMesh(dir / "m.ply", twoTetrahedra());
  const std::string command = "draco_encoder -i '" + (dir / "m.ply").string() + "' -o '" +
                              (dir / "plain.drc").string() + "' > /dev/null 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0);
  try {
    readDracoMesh(dir / "plain.drc");
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("labels"), std::string::npos) << error.what();
  }
}

TEST(DracoMesh, EmptyAndDegenerateMeshesAreRefused) {
  ScratchDir dir;
  // Draco cannot store a mesh without faces, and edgebreaker silently drops
  // triangles with two equal corners.
  EXPECT_THROW(writeDracoMesh(dir / "e.drc", SurfaceMesh{}), Error);
  SurfaceMesh degenerate = twoTetrahedra();
  degenerate.triangles[0] = {0, 1, 1};
  EXPECT_THROW(writeDracoMesh(dir / "d.drc", degenerate), Error);
  SurfaceMesh coincident = twoTetrahedra();
  coincident.vertices.push_back(coincident.vertices[1]);  // same position, different index
  coincident.triangles[0] = {0, 5, 1};
  EXPECT_THROW(writeDracoMesh(dir / "c.drc", coincident), Error);
  EXPECT_TRUE(folderHasOnly(dir.path(), {}));
}

TEST(DracoMesh, LargeMeshIsWrittenInPartsThatJoinAgain) {
  ScratchDir dir;
  const SurfaceMesh mesh = sphereBoxesSurface(16);
  const auto triangles = static_cast<int64_t>(mesh.triangles.size());
  const DracoWriteOptions options{.positionQuantizationBits = 16, .maxTrianglesPerFile = triangles / 3 + 1};
  ASSERT_EQ(dracoPartCount(triangles, options), 3);
  const auto paths = writeDracoMesh(dir / "s.drc", mesh, options);
  ASSERT_EQ(paths.size(), 3u);
  EXPECT_EQ(paths, dracoPartPaths(dir / "s.drc", 3));
  EXPECT_TRUE(folderHasOnly(dir.path(), {"s.part-1-of-3.drc", "s.part-2-of-3.drc", "s.part-3-of-3.drc"}));
  for (const auto& path : paths) EXPECT_TRUE(isDracoPartPath(dir / "s.drc", path)) << path;
  for (const char* other : {"s.drc", "s.part-1-of-x.drc", "s.part--of-3.drc", "t.part-1-of-3.drc", "s.part-1-of-3.ply"}) {
    EXPECT_FALSE(isDracoPartPath(dir / "s.drc", dir / other)) << other;
  }
  int64_t partTriangles = 0;
  for (const auto& path : paths) {
    const SurfaceMesh part = readDracoMesh(path);
    EXPECT_LE(static_cast<int64_t>(part.triangles.size()), options.maxTrianglesPerFile);
    EXPECT_LT(part.vertices.size(), mesh.vertices.size());
    partTriangles += static_cast<int64_t>(part.triangles.size());
  }
  EXPECT_EQ(partTriangles, triangles);
  // One quantisation grid for all parts: the vertices on part borders decode
  // to one position in each part and join again, so the joined mesh has the
  // original's vertices, triangles, labels and structure.
  const std::vector<std::filesystem::path> reversed(paths.rbegin(), paths.rend());
  const SurfaceMesh back = readDracoMeshParts(reversed);
  EXPECT_EQ(back.vertices.size(), mesh.vertices.size());
  EXPECT_EQ(triangleKeys(back), triangleKeys(mesh));
  EXPECT_TRUE(analyzeTopology(back).checks.propertyHolds());
  if (std::system("command -v draco_decoder > /dev/null 2>&1") == 0) {
    for (const auto& path : paths) {
      const std::string command =
          "draco_decoder -i '" + path.string() + "' -o '" + (dir / "p.ply").string() + "' > /dev/null 2>&1";
      EXPECT_EQ(std::system(command.c_str()), 0) << path;
    }
  }
}

// Draco predicts integer attributes in int32 and codes them with a histogram
// over their value range: ids from 2^20 up travel through a label table.
TEST(DracoMesh, LargeLabelIdsRoundTripThroughALabelTable) {
  ScratchDir dir;
  const SurfaceMesh original = sphereBoxesSurface(16);
  for (const int32_t largest : {(1 << 20) - 1, 1 << 20, 1'000'000'000, std::numeric_limits<int32_t>::max()}) {
    // Regions 0, 1, 2, ... become largest, largest - 1, ... (order reversed,
    // so every pair is re-sorted); the void stays -1.
    SurfaceMesh mesh = original;
    for (auto& labels : mesh.triangleLabels) {
      for (int32_t& label : labels) {
        if (label >= 0) label = largest - label;
      }
      std::sort(labels.begin(), labels.end());
    }
    for (int level : {0, 7, 10}) {
      const auto path = dir / "big.drc";
      writeDracoMesh(path, mesh, {.compressionLevel = level});
      EXPECT_EQ(triangleKeys(readDracoMesh(path)), triangleKeys(mesh)) << largest << " level " << level;
      const bool hasTable = readText(path).find("grainmesh_label_table") != std::string::npos;
      EXPECT_EQ(hasTable, largest >= (1 << 20)) << largest;
    }
  }
  // Parts: each file carries its own table and the parts join again.
  SurfaceMesh mesh = original;
  for (auto& labels : mesh.triangleLabels) {
    for (int32_t& label : labels) {
      if (label >= 0) label += 2'000'000'000;
    }
  }
  const auto triangles = static_cast<int64_t>(mesh.triangles.size());
  const auto paths = writeDracoMesh(dir / "parts.drc", mesh, {.maxTrianglesPerFile = triangles / 2 + 1});
  ASSERT_EQ(paths.size(), 2u);
  EXPECT_EQ(triangleKeys(readDracoMeshParts(paths)), triangleKeys(mesh));
  // A file that says it uses a table but carries none is refused.
  writeDracoMesh(dir / "big.drc", mesh);
  std::string bytes = readText(dir / "big.drc");
  const size_t key = bytes.find("grainmesh_label_table");
  ASSERT_NE(key, std::string::npos);
  bytes[key + std::string("grainmesh_label_table").size() - 1] = 'X';
  {
    std::ofstream(dir / "notable.drc", std::ios::binary) << bytes;
  }
  try {
    readDracoMesh(dir / "notable.drc");
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("label table"), std::string::npos) << error.what();
  }
}

TEST(DracoMesh, RewritingReplacesEarlierFileOrPartsAndAFailedWriteKeepsThem) {
  ScratchDir dir;
  const SurfaceMesh mesh = sphereBoxesSurface(12);
  const auto triangles = static_cast<int64_t>(mesh.triangles.size());
  const std::filesystem::path path = dir / "s.drc";
  ASSERT_EQ(writeDracoMesh(path, mesh, {.maxTrianglesPerFile = triangles / 3 + 1}).size(), 3u);
  // One file over three parts, then two parts over one file.
  ASSERT_EQ(writeDracoMesh(path, mesh).size(), 1u);
  EXPECT_TRUE(folderHasOnly(dir.path(), {"s.drc"}));
  const auto two = writeDracoMesh(path, mesh, {.maxTrianglesPerFile = triangles / 2 + 1});
  ASSERT_EQ(two.size(), 2u);
  EXPECT_TRUE(folderHasOnly(dir.path(), {"s.part-1-of-2.drc", "s.part-2-of-2.drc"}));
  // A write that fails (2 quantisation bits merge vertices) leaves the
  // earlier parts whole and nothing else.
  EXPECT_THROW(writeDracoMesh(path, mesh, {.positionQuantizationBits = 2, .maxTrianglesPerFile = triangles / 3 + 1}),
               ConfigError);
  EXPECT_THROW(writeDracoMesh(path, mesh, {.positionQuantizationBits = 2}), ConfigError);
  EXPECT_TRUE(folderHasOnly(dir.path(), {"s.part-1-of-2.drc", "s.part-2-of-2.drc"}));
  EXPECT_EQ(triangleKeys(readDracoMeshParts(two)), triangleKeys(mesh));
}

TEST(DracoMesh, PartsMustAllBeGivenOnce) {
  ScratchDir dir;
  const SurfaceMesh mesh = sphereBoxesSurface(12);
  const auto paths =
      writeDracoMesh(dir / "s.drc", mesh, {.maxTrianglesPerFile = static_cast<int64_t>(mesh.triangles.size()) / 2});
  ASSERT_GE(paths.size(), 2u);
  const std::vector<std::filesystem::path> missing(paths.begin(), paths.end() - 1);
  EXPECT_THROW(readDracoMeshParts(missing), InputError);
  std::vector<std::filesystem::path> twice = paths;
  twice.back() = paths.front();
  EXPECT_THROW(readDracoMeshParts(twice), InputError);
  EXPECT_EQ(readDracoMeshParts(paths).triangles.size(), mesh.triangles.size());
}

}  // namespace
}  // namespace grainmesh
