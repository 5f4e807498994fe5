#include "grainmesh/simplify/confine.hpp"

#include <gtest/gtest.h>

#include <random>

#include "grainmesh/extract/tet_domain.hpp"
#include "grainmesh/mesh/predicates.hpp"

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

// Calls meets(corners) for every tetrahedron of every cube with a foreign
// corner label, no culling; true at the first that meets.
template <class Meets>
bool bruteForceAnyForeign(const DomainLabels& domain, const std::array<int32_t, 2>& allowed, Meets&& meets) {
  const Dims& d = domain.dims();
  for (int64_t z = -1; z < d.nz; ++z)
    for (int64_t y = -1; y < d.ny; ++y)
      for (int64_t x = -1; x < d.nx; ++x)
        for (const auto& tet : cubeTetrahedra(cubeParity(x, y, z))) {
          Vec3 t[4];
          bool foreign = false;
          for (int i = 0; i < 4; ++i) {
            const auto o = cubeCornerOffset(tet[i]);
            const int32_t label = domain.label(x + o[0], y + o[1], z + o[2]);
            foreign |= label != allowed[0] && label != allowed[1];
            t[i] = domain.vertexPosition(x + o[0], y + o[1], z + o[2]);
          }
          if (foreign && meets(t)) return true;
        }
  return false;
}

// Reference for a triangle: exact predicates only.
bool bruteForceMeetsForeign(const DomainLabels& domain, const Vec3& a, const Vec3& b, const Vec3& c,
                            const std::array<int32_t, 2>& allowed) {
  return bruteForceAnyForeign(domain, allowed, [&](const Vec3 (&t)[4]) {
    for (const Vec3* p : {&a, &b, &c}) {
      if (locatePointInTetrahedron(*p, t[0], t[1], t[2], t[3]) != TetrahedronLocation::kOutside) return true;
    }
    static constexpr int kFaces[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
    for (const auto& f : kFaces) {
      if (trianglesIntersect(a, b, c, t[f[0]], t[f[1]], t[f[2]])) return true;
    }
    return false;
  });
}

// Reference for a point: located in some closed foreign tetrahedron.
bool bruteForcePointInForeign(const DomainLabels& domain, const Vec3& p, const std::array<int32_t, 2>& allowed) {
  return bruteForceAnyForeign(domain, allowed, [&](const Vec3 (&t)[4]) {
    return locatePointInTetrahedron(p, t[0], t[1], t[2], t[3]) != TetrahedronLocation::kOutside;
  });
}

// 5^3 voxels: label 1 below z = 3, 2 above, each voxel 3 with odds 1 in `oneIn`.
DomainLabels randomTwoLayerDomain(uint32_t seed, int32_t oneIn, std::mt19937& random) {
  VolumeHeader header;
  header.dims = {5, 5, 5};
  DomainLabels domain(header);
  random.seed(seed);
  std::vector<int32_t> slice(25);
  for (int64_t z = 0; z < 5; ++z) {
    for (auto& label : slice) label = std::uniform_int_distribution<int32_t>(1, oneIn)(random) == oneIn ? 3 : 1 + (z > 2);
    domain.setSlice(z, slice);
  }
  return domain;
}

TEST(Confine, AgreesWithBruteForceOnRandomTriangles) {
  std::mt19937 random;
  const DomainLabels domain = randomTwoLayerDomain(12345, 40, random);
  // Corners on the half- and quarter-voxel lattice give the touching and
  // coplanar cases the filters must leave to the exact test. All within the
  // padded domain (leaving it is refused by design, which the reference
  // does not model).
  std::uniform_int_distribution<int> coordinate(3, 16);
  int met = 0, apart = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    Vec3 corners[3];
    const int centre[3] = {coordinate(random), coordinate(random), coordinate(random)};
    for (auto& corner : corners) {
      for (int axis = 0; axis < 3; ++axis) {
        corner[axis] = (centre[axis] + std::uniform_int_distribution<int>(-3, 3)(random)) / 4.0;
      }
    }
    if (isDegenerateTriangle(corners[0], corners[1], corners[2])) continue;
    const bool fast = triangleMeetsForeignTetrahedron(domain, corners[0], corners[1], corners[2], {1, 2});
    const bool reference = bruteForceMeetsForeign(domain, corners[0], corners[1], corners[2], {1, 2});
    ASSERT_EQ(fast, reference) << "trial " << trial;
    (reference ? met : apart)++;
  }
  EXPECT_GT(met, 100);
  EXPECT_GT(apart, 100);
}

TEST(Confine, PointInForeignTetrahedronAgreesWithBruteForce) {
  std::mt19937 random;
  const DomainLabels domain = randomTwoLayerDomain(777, 30, random);
  // Quarter-voxel lattice points: on tetrahedron faces, edges and corners as
  // often as inside.
  std::uniform_int_distribution<int> coordinate(0, 16);
  int inside = 0, outside = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Vec3 p{coordinate(random) / 4.0, coordinate(random) / 4.0, coordinate(random) / 4.0};
    const bool fast = pointInForeignTetrahedron(domain, p, {1, 2});
    ASSERT_EQ(fast, bruteForcePointInForeign(domain, p, {1, 2})) << "point " << p[0] << " " << p[1] << " " << p[2];
    // Any triangle with this corner meets a foreign tetrahedron when the point does.
    if (fast) {
      EXPECT_TRUE(triangleMeetsForeignTetrahedron(domain, p, {p[0] + 0.1, p[1], p[2]}, {p[0], p[1] + 0.1, p[2]}, {1, 2}));
    }
    (fast ? inside : outside)++;
  }
  EXPECT_GT(inside, 100);
  EXPECT_GT(outside, 100);
  // Beyond the loaded domain: refused (true), as for triangles.
  EXPECT_TRUE(pointInForeignTetrahedron(domain, {-3.0, 1.0, 1.0}, {1, 2}));
}

}  // namespace
}  // namespace grainmesh
