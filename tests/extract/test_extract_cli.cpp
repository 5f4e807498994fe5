// `grainmesh extract` end to end: HDF5 in, PLY and facet table out.
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::runCli;
using testing::ScratchDir;

// Two boxes side by side (labels 0 | 1), 6 x 4 x 3.
void writeTwoBoxes(const std::filesystem::path& path) {
  VolumeHeader header;
  header.dims = {6, 4, 3};
  header.spacing = {1.0, 1.0, 2.0};
  header.knownSlices = {0, 1, 2};
  auto writer = openVolumeWriter(path, header);
  std::vector<int32_t> slice(24);
  for (int64_t z = 0; z < 3; ++z) {
    for (int64_t i = 0; i < 24; ++i) slice[static_cast<size_t>(i)] = i % 6 < 3 ? 0 : 1;
    writer->writeLabels(z, slice);
  }
  writer->commit();
}

size_t lineCount(const std::filesystem::path& path) {
  std::ifstream in(path);
  size_t lines = 0;
  for (std::string line; std::getline(in, line);) ++lines;
  return lines;
}

TEST(ExtractCli, WritesMeshAndFacetTable) {
  ScratchDir dir;
  writeTwoBoxes(dir / "boxes.h5");
  const auto result = runCli("--no-progress extract " + (dir / "boxes.h5").string() + " -o " + (dir / "boxes.ply").string());
  ASSERT_EQ(result.exitCode, 0) << result.output;
  EXPECT_NE(result.output.find("3 facets, 1 boundary edges (1 closed loops), 0 boundary vertices"), std::string::npos)
      << result.output;
  EXPECT_NE(result.output.find("three facets at every boundary edge"), std::string::npos) << result.output;
  const SurfaceMesh mesh = readPlyMesh(dir / "boxes.ply");
  auto reader = openVolumeReader(dir / "boxes.h5");
  const ExtractResult direct = extractMidpointSurface(*reader);
  EXPECT_EQ(mesh.triangles, direct.mesh.triangles);
  EXPECT_EQ(mesh.triangleLabels, direct.mesh.triangleLabels);
  ASSERT_EQ(mesh.vertexCount(), direct.mesh.vertexCount());
  EXPECT_FLOAT_EQ(static_cast<float>(mesh.vertices[0][2]), static_cast<float>(direct.mesh.vertices[0][2]));
  EXPECT_EQ(lineCount(dir / "boxes.facets.csv"), 1u + 3u);

  // Explicit facet path, ascii doubles.
  const auto ascii = runCli("-q --no-progress extract " + (dir / "boxes.h5").string() + " -o " +
                            (dir / "a.ply").string() + " --facets " + (dir / "t.csv").string() + " --ascii --double");
  ASSERT_EQ(ascii.exitCode, 0) << ascii.output;
  EXPECT_EQ(readPlyMesh(dir / "a.ply").vertices, direct.mesh.vertices);
  EXPECT_EQ(lineCount(dir / "t.csv"), 4u);
  EXPECT_FALSE(std::filesystem::exists(dir / "a.facets.csv"));
}

TEST(ExtractCli, BadInputAndUsageExitCodes) {
  ScratchDir dir;
  EXPECT_EQ(runCli("extract " + (dir / "missing.h5").string() + " -o " + (dir / "m.ply").string()).exitCode, 3);
  EXPECT_EQ(runCli("extract " + (dir / "missing.h5").string()).exitCode, 2);  // -o is required
  EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
}

// As `run`: a volume with no region has no surface, not an empty file that
// would verify.
TEST(ExtractCli, AnAllVoidVolumeIsAnInputError) {
  ScratchDir dir;
  testing::writeUniformVolume(dir / "void.h5", {4, 4, 3}, kVoidLabel);
  const auto result = runCli("-q extract " + (dir / "void.h5").string() + " -o " + (dir / "m.ply").string());
  EXPECT_EQ(result.exitCode, 3) << result.output;
  EXPECT_NE(result.output.find("every voxel is void"), std::string::npos) << result.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
}

}  // namespace
}  // namespace grainmesh
