#include "grainmesh/verify/triangle_grid.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace grainmesh {
namespace {

TEST(TriangleGrid, ListsEveryTriangleWhereItLies) {
  std::mt19937_64 random(5);
  std::uniform_real_distribution<double> coordinate(0.0, 10.0);
  SurfaceMesh mesh;
  for (int t = 0; t < 200; ++t) {
    for (int c = 0; c < 3; ++c) mesh.vertices.push_back({coordinate(random), coordinate(random), coordinate(random)});
    mesh.triangles.push_back({3 * t, 3 * t + 1, 3 * t + 2});
    mesh.triangleLabels.push_back({0, 1});
  }
  TriangleGridOptions options;
  options.cellSize = {1.0, 1.0, 1.0};
  const TriangleGrid grid = TriangleGrid::build(mesh, options);
  // Sample points on every triangle: the cell containing each lists it.
  std::uniform_real_distribution<double> weight(0.0, 1.0);
  for (int32_t t = 0; t < 200; ++t) {
    const auto& v = mesh.triangles[t];
    for (int sample = 0; sample < 50; ++sample) {
      double u = weight(random), w = weight(random);
      if (u + w > 1) {
        u = 1 - u;
        w = 1 - w;
      }
      Vec3 p;
      for (int k = 0; k < 3; ++k) {
        p[k] = mesh.vertices[v[0]][k] + u * (mesh.vertices[v[1]][k] - mesh.vertices[v[0]][k]) +
               w * (mesh.vertices[v[2]][k] - mesh.vertices[v[0]][k]);
      }
      const int64_t cell =
          grid.cellIndex(grid.cellCoordinate(p[0], 0), grid.cellCoordinate(p[1], 1), grid.cellCoordinate(p[2], 2));
      const auto listed = grid.trianglesInCell(cell);
      ASSERT_TRUE(std::binary_search(listed.begin(), listed.end(), t));
    }
  }
  // Large triangles are not listed in every cell of their bounding box.
  EXPECT_LT(grid.entryCount(), 200 * 1000);
}

TEST(TriangleGrid, ThinDiagonalTriangleSkipsCellsOffItsPlane) {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {8, 8, 8}, {8, 8, 7.9}};
  mesh.triangles = {{0, 1, 2}};
  mesh.triangleLabels = {{0, 1}};
  TriangleGridOptions options;
  options.cellSize = {1, 1, 1};
  const TriangleGrid grid = TriangleGrid::build(mesh, options);
  // Its plane x = y meets 25 of the 81 cells of each z layer (|x - y| <= 1
  // in cell units): the plane test keeps those and drops the other 56.
  EXPECT_EQ(grid.entryCount(), 9 * 25);
}

TEST(TriangleGrid, CellSizesGrowToRespectTheCellLimit) {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {100, 0, 0}, {0, 100, 100}};
  mesh.triangles = {{0, 1, 2}};
  mesh.triangleLabels = {{0, 1}};
  TriangleGridOptions options;
  options.cellSize = {0.1, 0.1, 0.1};
  options.maxCells = 1000;
  const TriangleGrid grid = TriangleGrid::build(mesh, options);
  EXPECT_LE(grid.cells()[0] * grid.cells()[1] * grid.cells()[2], 1000);
  EXPECT_GT(grid.cellSize()[0], 0.1);
}

}  // namespace
}  // namespace grainmesh
