#include "grainmesh/mesh/mesh_merge.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

namespace grainmesh {
namespace {

TEST(MeshMerge, SharedIdsAreMergedNewOnesAppended) {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.vertexIds = {10, 11, 12};
  mesh.triangles = {{0, 1, 2}};
  mesh.triangleLabels = {{0, 1}};
  SurfaceMesh piece;
  piece.vertices = {{1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  piece.vertexIds = {11, 13, 12};
  piece.triangles = {{0, 1, 2}};
  piece.triangleLabels = {{0, 2}};
  appendMeshMergingIds(mesh, piece);
  EXPECT_EQ(mesh.vertexIds, (std::vector<uint64_t>{10, 11, 12, 13}));
  EXPECT_EQ(mesh.vertices[3], (Vec3{1, 1, 0}));
  EXPECT_EQ(mesh.triangles[1], (std::array<int32_t, 3>{1, 3, 2}));
  EXPECT_EQ(mesh.triangleLabels[1], (std::array<int32_t, 2>{0, 2}));
}

TEST(MeshMerge, NeedsIds) {
  SurfaceMesh mesh, piece;
  piece.vertices = {{0, 0, 0}};
  EXPECT_THROW(appendMeshMergingIds(mesh, piece), std::invalid_argument);
}

}  // namespace
}  // namespace grainmesh
