#include "grainmesh/simplify/confine.hpp"

#include <gtest/gtest.h>

namespace grainmesh {
namespace {

// 6 x 4 x 4 voxels: label 1 for x < 2, 2 for 2 <= x < 4, 3 for x >= 4.
DomainLabels threeSlabs() {
  VolumeHeader header;
  header.dims = {6, 4, 4};
  DomainLabels domain(header);
  std::vector<int32_t> slice(24);
  for (int64_t y = 0; y < 4; ++y)
    for (int64_t x = 0; x < 6; ++x) slice[static_cast<size_t>(y * 6 + x)] = x < 2 ? 1 : (x < 4 ? 2 : 3);
  for (int64_t z = 0; z < 4; ++z) domain.setSlice(z, slice);
  return domain;
}

TEST(Confine, TriangleBetweenItsOwnLabelsPasses) {
  const DomainLabels domain = threeSlabs();
  // In the plane x = 1.5, well inside the 1|2 layer (cubes x = 1 hold only 1 and 2).
  EXPECT_FALSE(triangleMeetsForeignTetrahedron(domain, {1.5, 1.2, 1.2}, {1.5, 1.8, 1.2}, {1.5, 1.2, 1.8}, {1, 2}));
}

TEST(Confine, TriangleReachingAThirdLabelIsRefused) {
  const DomainLabels domain = threeSlabs();
  // Reaches into cubes x = 3, which hold label 3: refused for facet 1|2 ...
  EXPECT_TRUE(triangleMeetsForeignTetrahedron(domain, {1.5, 1.2, 1.2}, {3.5, 1.8, 1.2}, {1.5, 1.2, 1.8}, {1, 2}));
  // ... and allowed for a (hypothetical) facet whose labels cover it? No: it
  // also crosses cubes of labels 1 and 2 only there, so 2|3 refuses it too.
  EXPECT_TRUE(triangleMeetsForeignTetrahedron(domain, {1.5, 1.2, 1.2}, {3.5, 1.8, 1.2}, {1.5, 1.2, 1.8}, {2, 3}));
  // Touching the face x = 3 of cube x = 2 (labels 2 only) from the left,
  // the closed cube x = 3 (labels 2, 3) is met: 1|2 refuses.
  EXPECT_TRUE(triangleMeetsForeignTetrahedron(domain, {2.5, 1.2, 1.2}, {3.0, 1.8, 1.2}, {2.5, 1.2, 1.8}, {1, 2}));
}

TEST(Confine, VoidPaddingIsAForeignLabel) {
  const DomainLabels domain = threeSlabs();
  // Near y = 0 the cubes y = -1 touch the void padding.
  EXPECT_TRUE(triangleMeetsForeignTetrahedron(domain, {1.5, -0.2, 1.2}, {1.5, 0.5, 1.2}, {1.5, 0.2, 1.8}, {1, 2}));
  EXPECT_FALSE(triangleMeetsForeignTetrahedron(domain, {4.5, 1.2, 1.2}, {4.5, 1.8, 1.2}, {4.5, 1.2, 1.8}, {3, 3}));
}

TEST(Confine, LeavingTheLoadedDomainIsRefused) {
  VolumeHeader header;
  header.dims = {6, 4, 8};
  DomainLabels window(header, 2, 6);  // slices 2..5 loaded
  std::vector<int32_t> slice(24, 5);
  for (int64_t z = 2; z < 6; ++z) window.setSlice(z, slice);
  EXPECT_FALSE(triangleMeetsForeignTetrahedron(window, {1.5, 1.2, 3.2}, {1.5, 1.8, 3.2}, {1.5, 1.2, 3.8}, {5, 6}));
  EXPECT_TRUE(triangleMeetsForeignTetrahedron(window, {1.5, 1.2, 0.5}, {1.5, 1.8, 3.2}, {1.5, 1.2, 3.8}, {5, 6}));
}

}  // namespace
}  // namespace grainmesh
