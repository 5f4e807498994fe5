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

// The tests on prepared planes (a dot product with an error bound, 128-bit
// integers in fixed point, two signs for crossing triangles) against the
// expansion predicates, on small lattices where corners on the other
// triangle's plane, shared lines and touching pairs are common.
void expectPlaneTestsMatch(const ExactSigns& signs, LatticePoints& points, int trials) {
  auto prepared = [&](const Vec3& a, const Vec3& b, const Vec3& c) {
    verify_detail::TrianglePlane plane(a, b, c);
    signs.preparePlane(plane);
    return plane;
  };
  int intersecting = 0;
  for (int trial = 0; trial < trials; ++trial) {
    const Vec3 a = points.next(), b = points.next(), c = points.next(), d = points.next(), e = points.next(),
               f = points.next();
    if (isDegenerateTriangle(a, b, c)) continue;
    const auto abc = prepared(a, b, c);
    ASSERT_EQ(signs.side(abc, d), orient3d(a, b, c, d)) << trial;
    ASSERT_EQ(signs.side(abc, b), 0) << trial;
    // The projection axis is faithful.
    ASSERT_NE(orient2dProjected(a, b, c, abc.axis), 0) << trial;
    ASSERT_EQ(signs.projectedOrientation(abc, abc.axis), orient2dProjected(a, b, c, abc.axis)) << trial;
    if (!isDegenerateTriangle(d, e, f)) {
      const bool expected = trianglesIntersect(a, b, c, d, e, f);
      intersecting += expected ? 1 : 0;
      ASSERT_EQ(signs.trianglesIntersect(abc, prepared(d, e, f)), expected) << trial;
      ASSERT_EQ(signs.trianglesIntersect(prepared(d, e, f), abc), expected) << trial;
      // A corner of one on the other's plane, and a coplanar pair.
      const Vec3 g{(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2};
      if (!isDegenerateTriangle(g, e, f)) {
        ASSERT_EQ(signs.trianglesIntersect(abc, prepared(g, e, f)), trianglesIntersect(a, b, c, g, e, f)) << trial;
      }
      const Vec3 h{(a[0] + c[0]) / 2, (a[1] + c[1]) / 2, (a[2] + c[2]) / 2};
      const Vec3 k{2 * b[0] - c[0], 2 * b[1] - c[1], 2 * b[2] - c[2]};
      if (!isDegenerateTriangle(g, h, k)) {
        ASSERT_EQ(signs.trianglesIntersect(abc, prepared(g, h, k)), trianglesIntersect(a, b, c, g, h, k)) << trial;
      }
    }
    // Shared vertex a: t = (a, d, e) in every rotation, and coplanar fans.
    if (!isDegenerateTriangle(a, d, e)) {
      const auto ade = prepared(a, d, e);
      const bool expected = trianglesOverlapBeyondSharedVertex(a, b, c, d, e);
      ASSERT_EQ(signs.trianglesOverlapBeyondSharedVertex(abc, ade, a, b, c, d, e), expected) << trial;
      ASSERT_EQ(signs.trianglesOverlapBeyondSharedVertex(prepared(b, c, a), prepared(d, e, a), a, b, c, d, e), expected)
          << trial;
    }
    const Vec3 inPlaneD{a[0] + (b[0] - a[0]) * 0.5 - (c[0] - a[0]), a[1] + (b[1] - a[1]) * 0.5 - (c[1] - a[1]),
                        a[2] + (b[2] - a[2]) * 0.5 - (c[2] - a[2])};
    const Vec3 inPlaneE{a[0] + (c[0] - a[0]) * 0.5 - (b[0] - a[0]) * 0.25,
                        a[1] + (c[1] - a[1]) * 0.5 - (b[1] - a[1]) * 0.25,
                        a[2] + (c[2] - a[2]) * 0.5 - (b[2] - a[2]) * 0.25};
    for (const auto& [x, y] : {std::pair{inPlaneD, inPlaneE}, std::pair{inPlaneE, inPlaneD}, std::pair{inPlaneD, b},
                               std::pair{c, inPlaneE}, std::pair{d, inPlaneE}}) {
      if (isDegenerateTriangle(a, x, y)) continue;
      ASSERT_EQ(signs.trianglesOverlapBeyondSharedVertex(abc, prepared(a, x, y), a, b, c, x, y),
                trianglesOverlapBeyondSharedVertex(a, b, c, x, y))
          << trial;
    }
    // Shared edge ab, the other corner anywhere or in the plane.
    for (const Vec3& x : {d, inPlaneD, inPlaneE}) {
      if (isDegenerateTriangle(b, a, x)) continue;
      ASSERT_EQ(signs.trianglesOverlapBeyondSharedEdge(abc, a, b, c, x), trianglesOverlapBeyondSharedEdge(a, b, c, x))
          << trial;
      ASSERT_EQ(signs.trianglesOverlapBeyondSharedEdge(abc, b, a, c, x), trianglesOverlapBeyondSharedEdge(a, b, c, x))
          << trial;
    }
  }
  EXPECT_GT(intersecting, trials / 50);  // the lattices make both answers common
}

TEST(FastPredicates, PlaneTestsMatchTheExactPredicates) {
  SurfaceMesh lattice;
  for (int scale : {1, 4}) {
    LatticePoints points;
    points.step = std::uniform_int_distribution<int>(-3 * scale, 3 * scale);
    for (int i = 0; i < 64; ++i) lattice.vertices.push_back(points.next());
  }
  lattice.vertices.push_back({100 + 1.0 / 64, 40, 0});  // resolution of the derived points
  const ExactSigns fixed = ExactSigns::forMesh(lattice);
  ASSERT_TRUE(fixed.fixedPoint());
  const ExactSigns general;
  for (const ExactSigns* signs : {&fixed, &general}) {
    for (int range : {2, 3, 12}) {
      LatticePoints points;
      points.step = std::uniform_int_distribution<int>(-range, range);
      expectPlaneTestsMatch(*signs, points, 20000);
    }
  }
  // Off the lattice by a little: the filters fail near zero and the
  // expansions decide.
  LatticePoints perturbed;
  perturbed.step = std::uniform_int_distribution<int>(-3, 3);
  perturbed.scale = 0.125 * (1 + 0x1p-40);
  expectPlaneTestsMatch(general, perturbed, 20000);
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
