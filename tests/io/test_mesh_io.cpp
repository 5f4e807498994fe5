#include "grainmesh/io/mesh_io.hpp"

#include <gtest/gtest.h>

#include <set>
#include <string>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/draco_mesh.hpp"
#include "grainmesh/io/dream3d_mesh.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::ScratchDir;

SurfaceMesh surface() {
  MemoryVolume volume = testing::synthVolume(SynthShape::kSphereBoxes, {12, 12, 12});
  return extractMidpointSurface(volume).mesh;
}

// Every format a run delivers reads back as the same mesh (positions are
// float32 values, so the float32 formats lose nothing).
TEST(MeshIo, ReadsEveryDeliveredFormatByExtension) {
  ScratchDir dir;
  const SurfaceMesh mesh = surface();
  writePlyMesh(dir / "m.ply", mesh);
  writeDracoMesh(dir / "m.drc", mesh, {.positionQuantizationBits = 0});
  writeDream3dSurfaceMesh(dir / "m.dream3d", mesh);
  const auto triangles = static_cast<int64_t>(mesh.triangles.size());
  writeDracoMesh(dir / "parts.drc", mesh, {.positionQuantizationBits = 0, .maxTrianglesPerFile = triangles / 3 + 1});
  ASSERT_FALSE(std::filesystem::exists(dir / "parts.drc"));
  for (const char* name : {"m.ply", "m.drc", "m.dream3d", "parts.drc", "M.PLY"}) {
    if (std::string(name) == "M.PLY") std::filesystem::copy_file(dir / "m.ply", dir / name);
    const SurfaceMesh back = readSurfaceMesh(dir / name);
    EXPECT_EQ(back.triangles.size(), mesh.triangles.size()) << name;
    EXPECT_EQ(back.vertices.size(), mesh.vertices.size()) << name;
    using Labels = std::multiset<std::array<int32_t, 2>>;
    const Labels labels(back.triangleLabels.begin(), back.triangleLabels.end());
    EXPECT_EQ(labels, Labels(mesh.triangleLabels.begin(), mesh.triangleLabels.end())) << name;
  }
}

TEST(MeshIo, MissingFilesAndOtherExtensionsAreInputErrors) {
  ScratchDir dir;
  for (const char* name : {"none.ply", "none.drc", "none.dream3d", "mesh.obj"}) {
    try {
      readSurfaceMesh(dir / name);
      ADD_FAILURE() << name << ": expected InputError";
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find(name), std::string::npos) << error.what();
    }
  }
}

}  // namespace
}  // namespace grainmesh
