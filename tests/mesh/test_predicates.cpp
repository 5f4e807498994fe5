// Exact predicates: agreement with rational arithmetic on hard near-degenerate
// inputs where the naive double formula is wrong, sign symmetries, and the
// derived intersection tests on hand-made configurations.
#include "grainmesh/mesh/predicates.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <boost/multiprecision/cpp_int.hpp>
#include <cmath>
#include <random>

namespace grainmesh {
namespace {

using Rational = boost::multiprecision::cpp_rational;

int rationalSign(const Rational& value) { return value > 0 ? 1 : (value < 0 ? -1 : 0); }
int sign(double value) { return (value > 0) - (value < 0); }

int orient2dRational(const Vec2& a, const Vec2& b, const Vec2& c) {
  const Rational bax = Rational(b[0]) - a[0], bay = Rational(b[1]) - a[1];
  const Rational cax = Rational(c[0]) - a[0], cay = Rational(c[1]) - a[1];
  return rationalSign(Rational(bax * cay - bay * cax));
}

int orient3dRational(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  Rational u[3], v[3], w[3];
  for (int k = 0; k < 3; ++k) {
    u[k] = Rational(b[k]) - a[k];
    v[k] = Rational(c[k]) - a[k];
    w[k] = Rational(d[k]) - a[k];
  }
  return rationalSign(Rational(u[0] * (v[1] * w[2] - v[2] * w[1]) + u[1] * (v[2] * w[0] - v[0] * w[2]) +
              u[2] * (v[0] * w[1] - v[1] * w[0])));
}

// The classic failure of naive orientation (Kettner et al.): points near the
// line y = x, perturbed by single ulps.
TEST(Predicates, Orient2dExactNearLineWhereNaiveFails) {
  const Vec2 b{12, 12}, c{24, 24};
  const double ulp = std::ldexp(1.0, -53);
  int naiveWrong = 0;
  for (int i = 0; i < 64; ++i) {
    for (int j = 0; j < 64; ++j) {
      const Vec2 a{0.5 + i * ulp, 0.5 + j * ulp};
      const int exact = orient2dRational(a, b, c);
      ASSERT_EQ(orient2d(a, b, c), exact) << i << " " << j;
      if (sign(orient2dNaive(a, b, c)) != exact) ++naiveWrong;
    }
  }
  EXPECT_GT(naiveWrong, 100);  // the naive formula is wrong often here
}

// 3-D analogue: a near the plane x = y through the line x = y = z and (0, 0, 1).
TEST(Predicates, Orient3dExactNearPlaneWhereNaiveFails) {
  const Vec3 b{12, 12, 12}, c{24, 24, 24}, d{0, 0, 1};
  const double ulp = std::ldexp(1.0, -53);
  int naiveWrong = 0, zeros = 0;
  for (int i = 0; i < 32; ++i) {
    for (int j = 0; j < 32; ++j) {
      for (int k = 0; k < 4; ++k) {
        const Vec3 a{0.5 + i * ulp, 0.5 + j * ulp, 0.5 + k * ulp};
        const int exact = orient3dRational(a, b, c, d);
        // The plane is x = y, so the exact sign follows i - j.
        ASSERT_EQ(exact == 0, i == j);
        ASSERT_EQ(orient3d(a, b, c, d), exact) << i << " " << j << " " << k;
        if (sign(orient3dNaive(a, b, c, d)) != exact) ++naiveWrong;
        if (exact == 0) ++zeros;
      }
    }
  }
  EXPECT_EQ(zeros, 32 * 4);
  EXPECT_GT(naiveWrong, 50);
}

// Nearly coplanar quadruples from rounding a point of a random plane: exact
// signs against rational arithmetic, and the permutation rule (odd
// permutations flip the sign) which the naive formula breaks.
TEST(Predicates, Orient3dNearlyCoplanarRandomAgreesWithRationalAndPermutations) {
  std::mt19937_64 random(12345);
  std::uniform_real_distribution<double> coordinate(-100.0, 100.0);
  std::uniform_real_distribution<double> weight(-2.0, 3.0);
  int naiveInconsistent = 0;
  for (int trial = 0; trial < 400; ++trial) {
    Vec3 p[4];
    for (int n = 0; n < 3; ++n) {
      for (int k = 0; k < 3; ++k) p[n][k] = coordinate(random);
    }
    const double s = weight(random), t = weight(random);
    for (int k = 0; k < 3; ++k) p[3][k] = p[0][k] + s * (p[1][k] - p[0][k]) + t * (p[2][k] - p[0][k]);
    const int exact = orient3dRational(p[0], p[1], p[2], p[3]);
    ASSERT_EQ(orient3d(p[0], p[1], p[2], p[3]), exact);
    int order[4] = {0, 1, 2, 3};
    bool naiveConsistent = true;
    const int naiveReference = sign(orient3dNaive(p[0], p[1], p[2], p[3]));
    do {
      int inversions = 0;
      for (int x = 0; x < 4; ++x) {
        for (int y = x + 1; y < 4; ++y) inversions += order[x] > order[y];
      }
      const int parity = inversions % 2 == 0 ? 1 : -1;
      const Vec3 &a = p[order[0]], &b = p[order[1]], &c = p[order[2]], &d = p[order[3]];
      ASSERT_EQ(orient3d(a, b, c, d), parity * exact);
      if (sign(orient3dNaive(a, b, c, d)) != parity * naiveReference) naiveConsistent = false;
    } while (std::next_permutation(order, order + 4));
    if (!naiveConsistent) ++naiveInconsistent;
  }
  EXPECT_GT(naiveInconsistent, 20);
}

TEST(Predicates, RandomWellConditionedAgreesWithLongDouble) {
  std::mt19937_64 random(777);
  std::uniform_real_distribution<double> coordinate(-1.0, 1.0);
  int checked = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    Vec3 p[4];
    for (auto& point : p) {
      for (auto& x : point) x = coordinate(random);
    }
    long double u[3], v[3], w[3];
    for (int k = 0; k < 3; ++k) {
      u[k] = (long double)p[1][k] - p[0][k];
      v[k] = (long double)p[2][k] - p[0][k];
      w[k] = (long double)p[3][k] - p[0][k];
    }
    const long double det = u[0] * (v[1] * w[2] - v[2] * w[1]) + u[1] * (v[2] * w[0] - v[0] * w[2]) +
                            u[2] * (v[0] * w[1] - v[1] * w[0]);
    if (std::fabs(det) < 1e-9L) continue;
    ++checked;
    ASSERT_EQ(orient3d(p[0], p[1], p[2], p[3]), det > 0 ? 1 : -1);
    const long double det2 = u[0] * v[1] - u[1] * v[0];
    if (std::fabs(det2) > 1e-9L) {
      ASSERT_EQ(orient2d({p[0][0], p[0][1]}, {p[1][0], p[1][1]}, {p[2][0], p[2][1]}), det2 > 0 ? 1 : -1);
    }
  }
  EXPECT_GT(checked, 19000);
}

TEST(Predicates, SignConventionsAndSymmetries) {
  const Vec3 a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};
  EXPECT_EQ(orient3d(a, b, c, {0.2, 0.2, 1}), 1);  // along the right-hand normal +z
  EXPECT_EQ(orient3d(a, b, c, {0.2, 0.2, -1}), -1);
  EXPECT_EQ(orient3d(a, b, c, {5, -7, 0}), 0);
  EXPECT_EQ(orient3d(a, c, b, {0.2, 0.2, 1}), -1);  // swapping two corners flips
  EXPECT_EQ(orient3d(a, b, c, a), 0);               // repeated point
  EXPECT_EQ(orient2d({0, 0}, {1, 0}, {0, 1}), 1);
  EXPECT_EQ(orient2d({0, 0}, {0, 1}, {1, 0}), -1);
  EXPECT_EQ(orient2d({0, 0}, {1, 1}, {3, 3}), 0);
  // Exact zeros on large coordinates, where the plain evaluation has rounding.
  const Vec3 big{1e15 + 1, 3e15 - 7, -2e15 + 3}, step1{3, 5, 7}, step2{-11, 13, 2};
  Vec3 q1, q2, q3;
  for (int k = 0; k < 3; ++k) {
    q1[k] = big[k] + step1[k];
    q2[k] = big[k] + step2[k];
    q3[k] = big[k] + step1[k] + step2[k];
  }
  EXPECT_EQ(orient3d(big, q1, q2, q3), 0);
  // Translation by a power of two is exact, so the sign must not change.
  std::mt19937_64 random(3);
  std::uniform_real_distribution<double> coordinate(-1.0, 1.0);
  for (int trial = 0; trial < 1000; ++trial) {
    Vec3 p[4], shifted[4];
    for (int n = 0; n < 4; ++n) {
      for (int k = 0; k < 3; ++k) {
        p[n][k] = std::ldexp(std::round(coordinate(random) * 64), -6);  // coarse grid: many exact zeros
        shifted[n][k] = p[n][k] + 1024.0;
      }
    }
    ASSERT_EQ(orient3d(p[0], p[1], p[2], p[3]), orient3d(shifted[0], shifted[1], shifted[2], shifted[3]));
    ASSERT_EQ(orient3d(p[0], p[1], p[2], p[3]), orient3dRational(p[0], p[1], p[2], p[3]));
  }
}

TEST(Predicates, EstimatesBoundTheExactValue) {
  std::mt19937_64 random(99);
  std::uniform_real_distribution<double> coordinate(-10.0, 10.0);
  std::uniform_real_distribution<double> weight(-1.0, 2.0);
  for (int trial = 0; trial < 300; ++trial) {
    Vec3 a, b, c, d;
    for (int k = 0; k < 3; ++k) {
      a[k] = coordinate(random);
      b[k] = coordinate(random);
      c[k] = coordinate(random);
    }
    // Every other case nearly coplanar, where the error matters most.
    const double s = weight(random), t = weight(random);
    for (int k = 0; k < 3; ++k) {
      d[k] = trial % 2 == 0 ? coordinate(random) : a[k] + s * (b[k] - a[k]) + t * (c[k] - a[k]);
    }
    Rational u[3], v[3], w[3];
    for (int k = 0; k < 3; ++k) {
      u[k] = Rational(b[k]) - a[k];
      v[k] = Rational(c[k]) - a[k];
      w[k] = Rational(d[k]) - a[k];
    }
    const Rational exact = u[0] * (v[1] * w[2] - v[2] * w[1]) + u[1] * (v[2] * w[0] - v[0] * w[2]) +
                           u[2] * (v[0] * w[1] - v[1] * w[0]);
    const DeterminantEstimate plain = orient3dEstimate(a, b, c, d);
    const DeterminantEstimate plane = TrianglePlaneEstimator(a, b, c).at(d);
    ASSERT_LE(boost::multiprecision::abs(exact - Rational(plain.value)), Rational(plain.errorBound));
    ASSERT_LE(boost::multiprecision::abs(exact - Rational(plane.value)), Rational(plane.errorBound));
    ASSERT_GT(plane.errorBound, 0);
  }
}

TEST(Predicates, DegenerateTriangles) {
  EXPECT_TRUE(isDegenerateTriangle({0, 0, 0}, {1, 1, 1}, {2, 2, 2}));
  EXPECT_TRUE(isDegenerateTriangle({0, 0, 0}, {0, 0, 0}, {1, 2, 3}));
  EXPECT_FALSE(isDegenerateTriangle({0, 0, 0}, {1, 1, 1}, {2, 2, 2.0000000000000004}));
  EXPECT_TRUE(isDegenerateTriangle({0, 0, 0}, {1, 3, 5}, {2, 6, 10}));
  // 1/3 rounds, so this triple is not exactly collinear: agree with rationals.
  const Vec3 p{0, 0, 0}, q{1, 3, 5}, r{1.0 / 3.0, 1, 5.0 / 3.0};
  const bool exactlyCollinear = orient2dRational({p[0], p[1]}, {q[0], q[1]}, {r[0], r[1]}) == 0 &&
                                orient2dRational({p[1], p[2]}, {q[1], q[2]}, {r[1], r[2]}) == 0 &&
                                orient2dRational({p[2], p[0]}, {q[2], q[0]}, {r[2], r[0]}) == 0;
  EXPECT_EQ(isDegenerateTriangle(p, q, r), exactlyCollinear);
}

TEST(Predicates, SegmentTriangleContacts) {
  const Vec3 a{0, 0, 0}, b{4, 0, 0}, c{0, 4, 0};
  using C = SegmentTriangleContact;
  EXPECT_EQ(classifySegmentTriangle({1, 1, -1}, {1, 1, 1}, a, b, c), C::kCrossing);
  EXPECT_EQ(classifySegmentTriangle({1, 1, 1}, {1, 1, 2}, a, b, c), C::kDisjoint);
  EXPECT_EQ(classifySegmentTriangle({5, 5, -1}, {5, 5, 1}, a, b, c), C::kDisjoint);
  EXPECT_EQ(classifySegmentTriangle({2, 0, -1}, {2, 0, 1}, a, b, c), C::kTouching);  // through an edge
  EXPECT_EQ(classifySegmentTriangle({0, 0, -1}, {0, 0, 1}, a, b, c), C::kTouching);  // through a vertex
  EXPECT_EQ(classifySegmentTriangle({1, 1, 0}, {1, 1, 1}, a, b, c), C::kTouching);   // endpoint on it
  EXPECT_EQ(classifySegmentTriangle({-1, 1, 0}, {5, 1, 0}, a, b, c), C::kTouching);  // coplanar through
  EXPECT_EQ(classifySegmentTriangle({-1, 5, 0}, {5, 5, 0}, a, b, c), C::kDisjoint);  // coplanar beside
  EXPECT_EQ(classifySegmentTriangle({-1, -1, 0}, {-1, -1, 0}, a, b, c), C::kDisjoint);
  EXPECT_EQ(classifySegmentTriangle({1, 1, 0}, {1, 1, 0}, a, b, c), C::kTouching);
}

TEST(Predicates, TriangleTriangleIntersection) {
  const Vec3 a0{0, 0, 0}, a1{4, 0, 0}, a2{0, 4, 0};
  EXPECT_TRUE(trianglesIntersect(a0, a1, a2, {1, 1, -1}, {1, 1, 1}, {3, -2, 0.5}));  // piercing
  EXPECT_FALSE(trianglesIntersect(a0, a1, a2, {1, 1, 0.5}, {2, 1, 1}, {1, 2, 1}));   // above
  EXPECT_TRUE(trianglesIntersect(a0, a1, a2, {1, 1, 0}, {2, 1, 0}, {1, 2, 0}));      // coplanar inside
  EXPECT_FALSE(trianglesIntersect(a0, a1, a2, {3, 3, 0}, {5, 3, 0}, {3, 5, 0}));     // coplanar apart
  EXPECT_TRUE(trianglesIntersect(a0, a1, a2, {2, 2, 0}, {5, 3, 1}, {3, 5, -1}));     // touching at a point
  EXPECT_FALSE(trianglesIntersect(a0, a1, a2, {2, 2, 1e-300}, {5, 3, 1}, {3, 5, 1}));
}

TEST(Predicates, SharedVertexOverlap) {
  const Vec3 v{0, 0, 0}, a{1, 0, 0}, b{0, 1, 0};
  EXPECT_FALSE(trianglesOverlapBeyondSharedVertex(v, a, b, {-1, 0, 0}, {0, -1, 0}));  // coplanar opposite
  EXPECT_TRUE(trianglesOverlapBeyondSharedVertex(v, a, b, {1, 1, 0}, {2, 0.5, 0}));   // coplanar overlap
  EXPECT_FALSE(trianglesOverlapBeyondSharedVertex(v, a, b, {-1, 0, 0}, {0, -1, 1}));  // fan neighbour
  EXPECT_FALSE(trianglesOverlapBeyondSharedVertex(v, a, b, {0, 0, 1}, {1, 1, 1}));    // above, touching at v
  EXPECT_TRUE(trianglesOverlapBeyondSharedVertex(v, a, b, {1, 1, -1}, {1, 1, 1}));    // cuts through
  EXPECT_FALSE(trianglesOverlapBeyondSharedVertex(v, a, b, {-1, -1, -1}, {-1, -1, 1}));  // cuts the plane outside
  EXPECT_TRUE(trianglesOverlapBeyondSharedVertex(v, a, b, {1, 1, 0}, {0, 0, 1}));     // edge lies in T1
  EXPECT_FALSE(trianglesOverlapBeyondSharedVertex(v, a, b, {-1, -1, 0}, {0, 0, 1}));  // edge points away
}

TEST(Predicates, SharedEdgeOverlap) {
  const Vec3 u{0, 0, 0}, v{1, 0, 0};
  EXPECT_FALSE(trianglesOverlapBeyondSharedEdge(u, v, {0, 1, 0}, {0, -1, 0}));  // flat neighbours
  EXPECT_TRUE(trianglesOverlapBeyondSharedEdge(u, v, {0, 1, 0}, {3, 2, 0}));    // folded over
  EXPECT_FALSE(trianglesOverlapBeyondSharedEdge(u, v, {0, 1, 0}, {0, 1, 1}));   // a dihedral angle
}

TEST(Predicates, PointInTetrahedron) {
  const Vec3 a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0}, d{0, 0, 1};
  EXPECT_EQ(locatePointInTetrahedron({0.1, 0.1, 0.1}, a, b, c, d), TetrahedronLocation::kInside);
  EXPECT_EQ(locatePointInTetrahedron({0.1, 0.1, 0.1}, a, c, b, d), TetrahedronLocation::kInside);
  EXPECT_EQ(locatePointInTetrahedron({0.5, 0.5, 0.5}, a, b, c, d), TetrahedronLocation::kOutside);
  EXPECT_EQ(locatePointInTetrahedron({0.1, 0.1, 0.0}, a, b, c, d), TetrahedronLocation::kOnBoundary);
  EXPECT_EQ(locatePointInTetrahedron(d, a, b, c, d), TetrahedronLocation::kOnBoundary);
  // Flat tetrahedron: its corners span the unit square.
  EXPECT_EQ(locatePointInTetrahedron({0.9, 0.9, 0}, a, b, c, {1, 1, 0}), TetrahedronLocation::kOnBoundary);
  EXPECT_EQ(locatePointInTetrahedron({0.9, 0.9, 0.1}, a, b, c, {1, 1, 0}), TetrahedronLocation::kOutside);
}

}  // namespace
}  // namespace grainmesh

namespace grainmesh {
namespace {

// Lattice coordinates (multiples of 2^-5, as midpoint and simplified vertices
// often are) hit the exactness certificate; an int128 determinant of the
// scaled integers is the independent reference. Offsets of 2^-45 push some
// differences off the certificate into the expansions.
TEST(Predicates, Orient3dOnLatticesAgreesWithIntegerDeterminant) {
  std::mt19937 random(99);
  std::uniform_int_distribution<int64_t> step(-40, 40);
  int zeros = 0;
  for (int trial = 0; trial < 50000; ++trial) {
    const bool offLattice = trial % 3 == 2;
    std::array<std::array<int64_t, 3>, 4> fixed{};
    Vec3 p[4];
    for (int i = 0; i < 4; ++i) {
      for (int k = 0; k < 3; ++k) {
        // Units of 2^-45: lattice points are multiples of 2^40 units.
        fixed[i][k] = step(random) * (int64_t{1} << 40) + 100 * (int64_t{1} << 40) +
                      (offLattice && i == 3 && k == trial % 3 ? step(random) : 0);
        p[i][k] = std::ldexp(static_cast<double>(fixed[i][k]), -45);
        ASSERT_EQ(static_cast<int64_t>(std::ldexp(p[i][k], 45)), fixed[i][k]);  // exact in double
      }
    }
    if (!offLattice && trial % 5 == 0) {  // exactly coplanar: the certificate's zeros
      for (int k = 0; k < 3; ++k) {
        fixed[3][k] = fixed[1][k] + fixed[2][k] - fixed[0][k];
        p[3][k] = std::ldexp(static_cast<double>(fixed[3][k]), -45);
      }
    }
    __int128 u[3], v[3], w[3];
    for (int k = 0; k < 3; ++k) {
      u[k] = fixed[1][k] - fixed[0][k];
      v[k] = fixed[2][k] - fixed[0][k];
      w[k] = fixed[3][k] - fixed[0][k];
    }
    // Differences < 2^47, so minors < 2^95 and the sum would overflow int128:
    // scale down by the common factor first when on the lattice.
    int reference;
    if (!offLattice) {
      for (int k = 0; k < 3; ++k) {
        u[k] >>= 40;
        v[k] >>= 40;
        w[k] >>= 40;
      }
    }
    const __int128 m0 = v[1] * w[2] - v[2] * w[1], m1 = v[2] * w[0] - v[0] * w[2], m2 = v[0] * w[1] - v[1] * w[0];
    if (offLattice) {
      // Only w may hold a small offset; u, v are lattice vectors: scale them.
      for (int k = 0; k < 3; ++k) {
        u[k] >>= 40;
      }
      const __int128 m0s = (v[1] >> 40) * w[2] - (v[2] >> 40) * w[1];
      const __int128 m1s = (v[2] >> 40) * w[0] - (v[0] >> 40) * w[2];
      const __int128 m2s = (v[0] >> 40) * w[1] - (v[1] >> 40) * w[0];
      const __int128 det = u[0] * m0s + u[1] * m1s + u[2] * m2s;
      reference = (det > 0) - (det < 0);
    } else {
      const __int128 det = u[0] * m0 + u[1] * m1 + u[2] * m2;
      reference = (det > 0) - (det < 0);
    }
    ASSERT_EQ(orient3d(p[0], p[1], p[2], p[3]), reference) << "trial " << trial;
    zeros += reference == 0;
  }
  EXPECT_GT(zeros, 5000);
}

}  // namespace
}  // namespace grainmesh
