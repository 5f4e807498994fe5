// Ray casting of the separation check: labels seen, escapes, points on the
// surface, retries after a ray through a vertex, and the voxel counts.
#include "grainmesh/verify/separation.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "verify/fast_predicates.hpp"
#include "verify/verify_fixtures.hpp"

namespace grainmesh {
namespace {

using testing::blockSurface;

// A unit-free cube [-1, 1]^3 of label 1 in void, its faces split at the given
// coordinates.
SurfaceMesh cube(std::vector<double> extraX = {}, std::vector<double> extraY = {}, std::vector<double> extraZ = {}) {
  auto axis = [](std::vector<double> extra) {
    extra.push_back(-1);
    extra.push_back(1);
    std::sort(extra.begin(), extra.end());
    return extra;
  };
  return blockSurface({axis(extraX), axis(extraY), axis(extraZ)}, [](int, int, int) { return 1; });
}

TriangleGrid gridFor(const SurfaceMesh& mesh) {
  TriangleGridOptions options;
  options.boundsMin = {-3, -3, -3};
  options.boundsMax = {3, 3, 3};
  options.cellSize = {0.5, 0.5, 0.5};
  return TriangleGrid::build(mesh, options);
}

TEST(Separation, LabelSeenInsideOutsideAndOnTheSurface) {
  const SurfaceMesh mesh = cube();
  const TriangleGrid grid = gridFor(mesh);
  int retries = -1;
  EXPECT_EQ(labelSeenFrom({0.1, 0.2, 0.3}, mesh, grid, 16, retries), 1);
  EXPECT_EQ(retries, 0);
  // Outside, the ray either meets the cube from outside (void side) or escapes.
  EXPECT_EQ(labelSeenFrom({-2, -2, -2}, mesh, grid, 16, retries), kVoidLabel);
  EXPECT_EQ(labelSeenFrom({2, 2, 2}, mesh, grid, 16, retries), kVoidLabel);
  EXPECT_EQ(labelSeenFrom({1, 0.3, 0.2}, mesh, grid, 16, retries), kSeenOnSurface);
  EXPECT_EQ(labelSeenFrom({1, 1, 1}, mesh, grid, 16, retries), kSeenOnSurface);  // a corner
}

TEST(Separation, RayThroughAVertexIsRetried) {
  // The first ray direction from the origin is (0.8628410, 0.4137219,
  // 0.2903366) and the far point is a power-of-two multiple of it, so a cube
  // face at x = 0.8628410 split at y = 0.4137219, z = 0.2903366 puts a vertex
  // exactly on the ray.
  const SurfaceMesh mesh = cube({0.8628410}, {0.4137219}, {0.2903366});
  // Make the face x = 0.8628410 the cube's outer face: drop the blocks beyond.
  const SurfaceMesh trimmed =
      blockSurface({std::vector<double>{-1, 0.8628410}, std::vector<double>{-1, 0.4137219, 1},
                    std::vector<double>{-1, 0.2903366, 1}},
                   [](int, int, int) { return 1; });
  const TriangleGrid grid = gridFor(trimmed);
  int retries = -1;
  EXPECT_EQ(labelSeenFrom({0, 0, 0}, trimmed, grid, 16, retries), 1);
  EXPECT_EQ(retries, 1);
  // With a single direction allowed the voxel stays unresolved.
  EXPECT_EQ(labelSeenFrom({0, 0, 0}, trimmed, grid, 1, retries), kSeenUnresolved);
  EXPECT_FALSE(mesh.triangles.empty());
}

TEST(Separation, NestedShellsAreSeenFromTheRightSide) {
  // Block grid: label 2 core inside label 1 shell inside void.
  const std::vector<double> splits{-3, -1, 1, 3};
  const SurfaceMesh mesh = blockSurface({splits, splits, splits}, [](int i, int j, int k) {
    return i == 1 && j == 1 && k == 1 ? 2 : 1;
  });
  const TriangleGrid grid = gridFor(mesh);
  int retries = 0;
  EXPECT_EQ(labelSeenFrom({0.3, -0.2, 0.1}, mesh, grid, 16, retries), 2);
  EXPECT_EQ(labelSeenFrom({2, 2, -2}, mesh, grid, 16, retries), 1);
  EXPECT_EQ(labelSeenFrom({-1.5, 0, 0}, mesh, grid, 16, retries), 1);
  EXPECT_EQ(labelSeenFrom({3.5, 0, 0}, mesh, grid, 16, retries), kVoidLabel);
}

TEST(Separation, CountsVoxelsAndListsViolationsInOrder) {
  // A 4 x 3 x 2 volume, all label 5; the mesh encloses only x <= 1.
  MemoryVolume volume = testing::makeVolume({4, 3, 2}, [](int64_t, int64_t, int64_t) { return 5; });
  const SurfaceMesh mesh = blockSurface({std::vector<double>{-0.5, 1.5}, std::vector<double>{-0.5, 2.5},
                                         std::vector<double>{-0.5, 1.5}},
                                        [](int, int, int) { return 5; });
  TriangleGridOptions gridOptions = separationGridOptions(volume.header(), 1);
  const TriangleGrid grid = TriangleGrid::build(mesh, gridOptions);
  SeparationOptions options;
  options.maxListedViolations = 4;
  options.slabSlices = 1;
  const SeparationStats stats = checkSeparation(volume, mesh, grid, options);
  EXPECT_EQ(stats.checkedVoxels, 6 * 5 * 4);
  EXPECT_EQ(stats.violations, 2 * 3 * 2);  // x = 2, 3 see the void
  ASSERT_EQ(stats.listed.size(), 4u);
  EXPECT_EQ(stats.listed[0].voxel, (std::array<int64_t, 3>{2, 0, 0}));
  EXPECT_EQ(stats.listed[1].voxel, (std::array<int64_t, 3>{3, 0, 0}));
  EXPECT_EQ(stats.listed[2].voxel, (std::array<int64_t, 3>{2, 1, 0}));
  EXPECT_EQ(stats.listed[0].expectedLabel, 5);
  EXPECT_EQ(stats.listed[0].seenLabel, kVoidLabel);
}

TEST(Separation, FewRaysAndTheViolationsOfARayPerVoxel) {
  // A ball of label 1 in a box of label 0; the mesh's ball is too small, so
  // the voxels near its surface see the wrong label.
  MemoryVolume volume = testing::makeVolume({13, 13, 13}, [](int64_t x, int64_t y, int64_t z) {
    return (x - 6) * (x - 6) + (y - 6) * (y - 6) + (z - 6) * (z - 6) <= 20 ? 1 : 0;
  });
  using testing::voxelSplits;
  for (const bool rounded : {false, true}) {
    SurfaceMesh mesh =
        blockSurface({voxelSplits(13), voxelSplits(13), voxelSplits(13)}, [](int, int, int) { return 0; });
    testing::appendIcosphere(mesh, {6, 6, 6}, std::sqrt(13.5), 3, 0, 1);
    if (rounded) {
      // On a 2^-10 lattice: the exact signs work in fixed point.
      for (Vec3& p : mesh.vertices) {
        for (double& x : p) x = std::round(x * 1024) / 1024;
      }
      ASSERT_TRUE(verify_detail::ExactSigns::forMesh(mesh).fixedPoint());
    } else {
      ASSERT_FALSE(verify_detail::ExactSigns::forMesh(mesh).fixedPoint());
    }
    const TriangleGrid grid = TriangleGrid::build(mesh, separationGridOptions(volume.header(), 1));
    SeparationOptions options;
    options.slabSlices = 3;  // several slabs: paths run across slab borders
    const SeparationStats stats = checkSeparation(volume, mesh, grid, options);
    // The same violations as one ray from every voxel centre (padding: void).
    int64_t violations = 0, voxels = 0;
    for (int64_t z = -1; z <= 13; ++z) {
      for (int64_t y = -1; y <= 13; ++y) {
        for (int64_t x = -1; x <= 13; ++x) {
          const bool inside = x >= 0 && x < 13 && y >= 0 && y < 13 && z >= 0 && z < 13;
          const int32_t expected = inside ? volume.label(x, y, z) : kVoidLabel;
          int retries = 0;
          const int32_t seen = labelSeenFrom({static_cast<double>(x), static_cast<double>(y), static_cast<double>(z)},
                                             mesh, grid, options.maxRayDirections, retries);
          violations += seen != expected ? 1 : 0;
          ++voxels;
        }
      }
    }
    EXPECT_EQ(stats.checkedVoxels, voxels);
    EXPECT_GT(violations, 20);
    EXPECT_EQ(stats.violations, violations);
    // Only voxels walled in on their -x, -y and -z sides cast rays.
    EXPECT_LT(stats.raysCast, voxels / 20);
  }
}

}  // namespace
}  // namespace grainmesh
