#include "grainmesh/simplify/collapse.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

// Outward-wound octahedron: 0 top, 5 bottom, 1..4 the equator.
SurfaceMesh octahedron() {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}, {0, 0, -1}};
  mesh.vertexIds = {10, 11, 12, 13, 14, 15};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}, {5, 2, 1}, {5, 3, 2}, {5, 4, 3}, {5, 1, 4}};
  mesh.triangleLabels.assign(mesh.triangles.size(), {0, 1});
  return mesh;
}

std::vector<int32_t> starOf(const EditableMesh& mesh, int32_t v) {
  std::vector<int32_t> star;
  mesh.appendStar(v, star);
  std::sort(star.begin(), star.end());
  return star;
}

TEST(EditableMesh, ListsTheTrianglesAroundEachVertex) {
  const EditableMesh mesh(octahedron());
  EXPECT_EQ(starOf(mesh, 0), (std::vector<int32_t>{0, 1, 2, 3}));
  EXPECT_EQ(starOf(mesh, 2), (std::vector<int32_t>{0, 1, 4, 5}));
  EXPECT_EQ(mesh.valence(5), 4);
  EXPECT_EQ(mesh.liveTriangles(), 8);
}

TEST(EditableMesh, CollapseMergesKeepsWindingAndCompacts) {
  EditableMesh mesh(octahedron());
  std::vector<int32_t> killed;
  mesh.collapseEdge(1, 0, {0.5, 0, 0.5}, killed);  // top merges into equator vertex 1
  std::sort(killed.begin(), killed.end());
  EXPECT_EQ(killed, (std::vector<int32_t>{0, 3}));  // (0 1 2) and (0 4 1)
  EXPECT_FALSE(mesh.vertexAlive(0));
  EXPECT_FALSE(mesh.triangleAlive(0));
  EXPECT_EQ(mesh.liveTriangles(), 6);
  EXPECT_EQ(mesh.firstCorner(0), -1);
  // (0 2 3) became (1 2 3): the same cyclic order.
  EXPECT_EQ(mesh.triangle(1), (std::array<int32_t, 3>{1, 2, 3}));
  EXPECT_EQ(mesh.position(1), (Vec3{0.5, 0, 0.5}));
  EXPECT_EQ(starOf(mesh, 1), (std::vector<int32_t>{1, 2, 4, 7}));
  EXPECT_EQ(starOf(mesh, 2), (std::vector<int32_t>{1, 4, 5}));

  std::vector<int32_t> map;
  const SurfaceMesh out = mesh.compact(&map);
  EXPECT_EQ(out.vertices.size(), 5u);
  EXPECT_EQ(out.triangles.size(), 6u);
  EXPECT_EQ(map[0], -1);
  EXPECT_EQ(map[1], 0);
  EXPECT_EQ(out.vertexIds, (std::vector<uint64_t>{11, 12, 13, 14, 15}));
  EXPECT_EQ(out.triangles[0], (std::array<int32_t, 3>{0, 1, 2}));  // old (1 2 3)
  for (const auto& labels : out.triangleLabels) EXPECT_EQ(labels, (std::array<int32_t, 2>{0, 1}));
}

TEST(EditableMesh, RejectsBrokenInput) {
  SurfaceMesh mesh = octahedron();
  mesh.triangles[2] = {0, 3, 9};
  EXPECT_THROW(EditableMesh{mesh}, InputError);
  mesh = octahedron();
  mesh.triangles[2] = {0, 3, 3};
  EXPECT_THROW(EditableMesh{mesh}, InputError);
  mesh = octahedron();
  mesh.triangleLabels[1] = {2, 1};
  EXPECT_THROW(EditableMesh{mesh}, InputError);
  mesh = octahedron();
  mesh.triangleLabels.pop_back();
  EXPECT_THROW(EditableMesh{mesh}, InputError);
}

}  // namespace
}  // namespace grainmesh
