#include "grainmesh/mesh/region_volume.hpp"

#include <gtest/gtest.h>

namespace grainmesh {
namespace {

TEST(RegionVolume, BoxShellWoundIntoItsRegionGivesItsVolume) {
  // A 2 x 3 x 4 box of region 5 in the void: label0 = -1, so the normals
  // point from the void into the box (inward).
  SurfaceMesh mesh;
  for (int c = 0; c < 8; ++c) mesh.vertices.push_back({10.0 + 2.0 * (c & 1), 3.0 * ((c >> 1) & 1), 4.0 * ((c >> 2) & 1)});
  // Outward-wound quads, reversed below to point inward.
  const std::vector<std::array<int32_t, 4>> outward{{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                                    {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : outward) {
    mesh.triangles.push_back({q[0], q[2], q[1]});
    mesh.triangles.push_back({q[0], q[3], q[2]});
    mesh.triangleLabels.push_back({-1, 5});
    mesh.triangleLabels.push_back({-1, 5});
  }
  const auto volumes = regionVolumes(mesh);
  EXPECT_NEAR(volumes.at(5), 24.0, 1e-12);
  EXPECT_NEAR(volumes.at(-1), -24.0, 1e-12);
}

}  // namespace
}  // namespace grainmesh
