// The verifier's inline exact signs (fixed-point, exactness certificate,
// expansion fallback) must give the same answers as mesh/predicates.hpp.
#include "verify/fast_predicates.hpp"

#include <gtest/gtest.h>

#include <random>

#include "grainmesh/mesh/predicates.hpp"

namespace grainmesh {
namespace {

using verify_detail::ExactSigns;

// Points on a 1/8-voxel lattice: many exact coplanarities and collinearities.
struct LatticePoints {
  std::mt19937 random{2024};
  std::uniform_int_distribution<int> step{-12, 12};
  double scale = 0.125;
  Vec3 next() { return {step(random) * scale + 100, step(random) * scale + 40, step(random) * scale}; }
};

void expectSameAnswers(const ExactSigns& signs, LatticePoints& points, int trials) {
  for (int trial = 0; trial < trials; ++trial) {
    const Vec3 a = points.next(), b = points.next(), c = points.next(), d = points.next(), e = points.next(),
               f = points.next();
    ASSERT_EQ(signs.orient3dFast(a, b, c, d), orient3d(a, b, c, d)) << trial;
    const Vec2 pa{a[0], a[1]}, pb{b[0], b[1]}, pc{c[0], c[1]};
    ASSERT_EQ(signs.orient2dFast(pa, pb, pc), orient2d(pa, pb, pc)) << trial;
    ASSERT_EQ(signs.isDegenerateTriangleFast(a, b, c), isDegenerateTriangle(a, b, c)) << trial;
    if (isDegenerateTriangle(a, b, c) || isDegenerateTriangle(d, e, f)) continue;
    ASSERT_EQ(signs.segmentIntersectsTriangleFast(d, e, a, b, c), segmentIntersectsTriangle(d, e, a, b, c)) << trial;
    ASSERT_EQ(signs.trianglesIntersectFast(a, b, c, d, e, f), trianglesIntersect(a, b, c, d, e, f)) << trial;
    // Coplanar pairs (the 2-D path): d, e, f moved into a, b, c's plane.
    const Vec3 g{a[0] + (b[0] - a[0]) * 0.5, a[1] + (b[1] - a[1]) * 0.5, a[2] + (b[2] - a[2]) * 0.5};
    const Vec3 h{a[0] + (c[0] - a[0]) * 0.75, a[1] + (c[1] - a[1]) * 0.75, a[2] + (c[2] - a[2]) * 0.75};
    const Vec3 k{2 * b[0] - c[0], 2 * b[1] - c[1], 2 * b[2] - c[2]};
    if (!isDegenerateTriangle(g, h, k)) {
      ASSERT_EQ(signs.trianglesIntersectFast(a, b, c, g, h, k), trianglesIntersect(a, b, c, g, h, k)) << trial;
    }
    if (!isDegenerateTriangle(a, d, e)) {
      ASSERT_EQ(signs.trianglesOverlapBeyondSharedVertexFast(a, b, c, d, e),
                trianglesOverlapBeyondSharedVertex(a, b, c, d, e))
          << trial;
    }
    if (!isDegenerateTriangle(a, b, d)) {
      ASSERT_EQ(signs.trianglesOverlapBeyondSharedEdgeFast(a, b, c, d), trianglesOverlapBeyondSharedEdge(a, b, c, d))
          << trial;
    }
  }
}

TEST(FastPredicates, FixedPointModeMatchesTheExactPredicates) {
  SurfaceMesh lattice;
  LatticePoints points;
  for (int i = 0; i < 64; ++i) lattice.vertices.push_back(points.next());
  // The coplanar pairs use points on a 1/32 lattice: declare that resolution
  // (fixed point requires every coordinate passed to be on the lattice).
  lattice.vertices.push_back({100 + 1.0 / 32, 40, 0});
  const ExactSigns signs = ExactSigns::forMesh(lattice);
  ASSERT_TRUE(signs.fixedPoint());
  expectSameAnswers(signs, points, 20000);
}

TEST(FastPredicates, CertificateAndExpansionModesMatchTheExactPredicates) {
  // Default-constructed: no fixed point. Lattice points exercise the
  // exactness certificate; tiny offsets off the lattice the expansions.
  const ExactSigns signs;
  ASSERT_FALSE(signs.fixedPoint());
  LatticePoints lattice;
  expectSameAnswers(signs, lattice, 20000);
  LatticePoints perturbed;
  perturbed.scale = 0.125 * (1 + 0x1p-40);
  expectSameAnswers(signs, perturbed, 20000);
}

TEST(FastPredicates, FixedPointIsRefusedWhenCoordinatesDoNotFit) {
  SurfaceMesh mesh;
  mesh.vertices = {{0.1, 0.2, 0.3}, {1e12, 0, 0}};
  EXPECT_FALSE(ExactSigns::forMesh(mesh).fixedPoint());
  mesh.vertices = {{0.5, 0.25, 1.0}, {512.0, 0, 0}};
  EXPECT_TRUE(ExactSigns::forMesh(mesh).fixedPoint());
}

}  // namespace
}  // namespace grainmesh
