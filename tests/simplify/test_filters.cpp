// The floating-point filters of the simplifier's intersection tests: a
// certain answer must be the exact predicates' answer, on random and on
// exactly degenerate (collinear, coplanar) inputs where rounding matters.
#include "grainmesh/simplify/filters.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "grainmesh/mesh/predicates.hpp"

namespace grainmesh {
namespace {

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// Points of a random plane through grid points: coordinates that are exact
// sums of small multiples of two integer directions, scaled by an
// anisotropic spacing, so that many quadruples are exactly coplanar and
// many triples nearly collinear after rounding.
struct PlanePoints {
  std::mt19937_64 random;
  Vec3 origin, u, v;
  explicit PlanePoints(uint64_t seed) : random(seed) {
    std::uniform_int_distribution<int> direction(-3, 3);
    std::uniform_real_distribution<double> offset(-50, 50);
    origin = {offset(random), offset(random), offset(random)};
    do {
      u = {double(direction(random)), double(direction(random)), double(direction(random))};
      v = {double(direction(random)), double(direction(random)), double(direction(random))};
    } while (cross(u, v) == Vec3{0, 0, 0});
  }
  Vec3 point(double scale) {
    std::uniform_int_distribution<int> step(-4, 4);
    const double s = step(random) * scale, t = step(random) * scale;
    return {origin[0] + 0.4 * (s * u[0] + t * v[0]), origin[1] + 0.7 * (s * u[1] + t * v[1]),
            origin[2] + 0.11 * (s * u[2] + t * v[2])};
  }
};

TEST(Filters, ProjectedOrient2dIsExactWhenItDecides) {
  int64_t decided = 0, degenerate = 0, total = 0;
  for (uint64_t seed = 0; seed < 200; ++seed) {
    PlanePoints plane(seed);
    std::uniform_real_distribution<double> jitter(-1e-13, 1e-13);
    for (int i = 0; i < 200; ++i, ++total) {
      Vec3 a = plane.point(1), b = plane.point(1), c = plane.point(0.5);
      if (i % 2) c[0] += jitter(plane.random);  // just off collinear in some projection
      const int dropped = i % 3;
      const int filtered = orient2dProjectedFiltered(a, b, c, dropped);
      const int exact = orient2dProjected(a, b, c, dropped);
      degenerate += exact == 0;
      if (filtered == 0) continue;
      ++decided;
      ASSERT_EQ(filtered, exact) << "seed " << seed << " case " << i;
    }
  }
  EXPECT_GT(degenerate, total / 20);  // the inputs do reach the degenerate cases
  EXPECT_GT(decided, total / 2);
}

// The separation projectionsMeetOnlyAtVertex looks for, with the exact
// orient2d: what the filtered version should find on the same inputs.
bool separatedExactly(const Vec3& v, const Vec3& a1, const Vec3& a2, const Vec3& c, const Vec3& d, int k) {
  const int sideA = orient2dProjected(v, a1, a2, k), sideB = orient2dProjected(v, c, d, k);
  auto beyond = [&](const Vec3& p, const Vec3& q, const Vec3& r, int side) {
    return orient2dProjected(v, p, q, k) == side && orient2dProjected(v, p, r, k) == side;
  };
  return (sideA != 0 && (beyond(a1, c, d, -sideA) || beyond(a2, c, d, sideA))) ||
         (sideB != 0 && (beyond(c, a1, a2, -sideB) || beyond(d, a1, a2, sideB)));
}

TEST(Filters, ProjectionsMeetingOnlyAtTheSharedVertexMeanTheTrianglesDoNot) {
  int64_t decided = 0, separable = 0, decidedLifted = 0;
  std::mt19937_64 random(7);
  std::uniform_real_distribution<double> coordinate(-2, 2);
  for (uint64_t seed = 0; seed < 400; ++seed) {
    PlanePoints plane(seed);
    for (int i = 0; i < 100; ++i) {
      // Pairs sharing v in one plane (a flat region of a surface; coplanar up
      // to the rounding of the coordinates), and pairs with B lifted off it.
      const Vec3 v = plane.point(1), a1 = plane.point(1), a2 = plane.point(1);
      Vec3 c = plane.point(1), d = plane.point(1);
      const bool lifted = i % 4 == 3;
      if (lifted) c = {c[0] + coordinate(random), c[1] + coordinate(random), c[2] + coordinate(random)};
      if (isDegenerateTriangle(v, a1, a2) || isDegenerateTriangle(v, c, d)) continue;
      const int axis = dominantAxis(cross(sub(a1, v), sub(a2, v)));
      const bool overlap = trianglesOverlapBeyondSharedVertex(v, a1, a2, c, d);
      if (!lifted) separable += separatedExactly(v, a1, a2, c, d, axis);
      if (!projectionsMeetOnlyAtVertex(v, a1, a2, c, d, axis)) continue;
      ASSERT_FALSE(overlap) << "seed " << seed << " case " << i;
      (lifted ? decidedLifted : decided) += 1;
    }
  }
  // Pairs whose projections overlap but which miss each other off the plane
  // are left to the plane filters and the exact test; the separable ones are
  // decided here (all but those within rounding of a collinear corner).
  EXPECT_GT(separable, 5000);
  EXPECT_GE(decided * 100, separable * 95) << decided << " of " << separable;
  EXPECT_GT(decidedLifted, 0);
}

TEST(Filters, ProjectionsAcrossASharedEdgeMeanTheTrianglesMeetOnlyOnIt) {
  int64_t decided = 0, opposite = 0;
  for (uint64_t seed = 0; seed < 400; ++seed) {
    PlanePoints plane(seed);
    for (int i = 0; i < 100; ++i) {
      const Vec3 u = plane.point(1), w = plane.point(1), a = plane.point(1), b = plane.point(1);
      if (isDegenerateTriangle(u, w, a) || isDegenerateTriangle(u, w, b)) continue;
      const int axis = dominantAxis(cross(sub(w, u), sub(a, u)));
      const int sideA = orient2dProjected(u, w, a, axis);
      opposite += sideA != 0 && orient2dProjected(u, w, b, axis) == -sideA;
      if (!projectionsMeetOnlyOnEdge(u, w, a, b, axis)) continue;
      ASSERT_FALSE(trianglesOverlapBeyondSharedEdge(u, w, a, b)) << "seed " << seed << " case " << i;
      ++decided;
    }
  }
  EXPECT_GT(opposite, 5000);
  EXPECT_GE(decided * 100, opposite * 95) << decided << " of " << opposite;
}

TEST(Filters, ProjectionsTestKnowsAnOverlapAndATouchAlongAnEdgeLine) {
  const Vec3 v{0, 0, 0}, a1{1, 0, 0}, a2{0, 1, 0};
  // B inside A's corner: overlaps, never "disjoint".
  EXPECT_FALSE(projectionsMeetOnlyAtVertex(v, a1, a2, {0.5, 0.1, 0}, {0.1, 0.5, 0}, 2));
  // B in the opposite quadrant: disjoint beyond v.
  EXPECT_TRUE(projectionsMeetOnlyAtVertex(v, a1, a2, {-1, -0.2, 0}, {-0.2, -1, 0}, 2));
  // B along A's edge line (c on the ray through a1): they share a segment,
  // so the strict test must not say disjoint.
  EXPECT_FALSE(projectionsMeetOnlyAtVertex(v, a1, a2, {0.5, 0, 0}, {0.5, -1, 0}, 2));
  // B above A's plane but over A in projection: undecided here (the plane
  // filter decides such pairs), never claimed disjoint by projection.
  EXPECT_FALSE(projectionsMeetOnlyAtVertex(v, a1, a2, {0.3, 0.1, 1}, {0.1, 0.3, 1}, 2));
}

// A fan around `centre` through `ring` (closed), as sectors.
std::vector<FanSector> fanOf(const std::vector<Vec3>& ring) {
  std::vector<FanSector> sectors;
  const auto n = static_cast<int32_t>(ring.size());
  for (int32_t i = 0; i < n; ++i) sectors.push_back({i, (i + 1) % n, &ring[i], &ring[(i + 1) % n]});
  return sectors;
}

// Points at the given angles (radians) and radius 1 around the origin, lifted by z.
std::vector<Vec3> ringAt(const std::vector<double>& angles, double z = 0) {
  std::vector<Vec3> ring;
  for (double angle : angles) ring.push_back({std::cos(angle), std::sin(angle), z});
  return ring;
}

TEST(Filters, FanThatWindsOnceIsFlatWhateverItsOrderOrTurn) {
  const Vec3 centre{0, 0, 0};
  const std::vector<double> hexagon{0, 1, 2, 3, 4, 5};
  std::vector<double> angles;
  for (double k : hexagon) angles.push_back(k * std::numbers::pi / 3);
  std::vector<Vec3> ring = ringAt(angles, 0.2);  // a shallow cone: still one-to-one along z
  std::vector<FanSector> sectors = fanOf(ring);
  std::swap(sectors[1], sectors[4]);  // any order of the sectors
  EXPECT_TRUE(fanProjectsOnce(centre, sectors));
  for (size_t k = 0; k + 1 < sectors.size(); ++k) EXPECT_EQ(sectors[k].to, sectors[k + 1].from);  // reordered
  std::vector<Vec3> clockwise(ring.rbegin(), ring.rend());
  std::vector<FanSector> reversed = fanOf(clockwise);
  EXPECT_TRUE(fanProjectsOnce(centre, reversed));
  // Standing on its side (normal along x): projected along x instead.
  std::vector<Vec3> side;
  for (const Vec3& p : ring) side.push_back({p[2], p[0], p[1]});
  std::vector<FanSector> sideSectors = fanOf(side);
  EXPECT_TRUE(fanProjectsOnce(centre, sideSectors));
}

TEST(Filters, FanThatWindsTwiceFoldsOrIsOpenIsNotFlat) {
  const Vec3 centre{0, 0, 0};
  // Twelve sectors of 60 degrees: round twice, so some pairs overlap.
  std::vector<double> twice;
  for (int k = 0; k < 12; ++k) twice.push_back(k * std::numbers::pi / 3 + (k >= 6 ? 0.1 : 0));
  std::vector<Vec3> ring = ringAt(twice);
  std::vector<FanSector> sectors = fanOf(ring);
  EXPECT_FALSE(fanProjectsOnce(centre, sectors));
  // One sector turning back (a fold).
  std::vector<Vec3> folded = ringAt({0, 1.5, 1.0, 3, 4.5});
  std::vector<FanSector> foldedSectors = fanOf(folded);
  EXPECT_FALSE(fanProjectsOnce(centre, foldedSectors));
  // A sector missing: not a closed fan.
  std::vector<Vec3> open = ringAt({0, 1.5, 3, 4.5});
  std::vector<FanSector> openSectors = fanOf(open);
  openSectors.pop_back();
  EXPECT_FALSE(fanProjectsOnce(centre, openSectors));
  // A degenerate (zero-area) sector.
  std::vector<Vec3> flatSector = ringAt({0, 1.5, 3, 4.5});
  flatSector[1] = {0.5, 0, 0};  // on the ray through flatSector[0]
  std::vector<FanSector> flatSectors = fanOf(flatSector);
  EXPECT_FALSE(fanProjectsOnce(centre, flatSectors));
}

// Random fans, from nearly flat to crumpled: whenever the fan is called
// flat, no two of its triangles meet beyond what they share (exact tests).
TEST(Filters, FlatFansHaveNoMeetingPairs) {
  std::mt19937_64 random(11);
  std::uniform_real_distribution<double> unit(0, 1);
  int64_t flat = 0, notFlat = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const int n = 3 + static_cast<int>(unit(random) * 8);
    const double crumple = trial % 3 == 0 ? 0.05 : (trial % 3 == 1 ? 0.6 : 2.0);
    std::vector<double> angles;
    double angle = 0;
    for (int k = 0; k < n; ++k) {
      angles.push_back(angle);
      angle += (2 * std::numbers::pi / n) * (1 + crumple * (unit(random) - 0.5) * 2);
    }
    std::vector<Vec3> ring = ringAt(angles);
    for (Vec3& p : ring) {
      for (double& x : p) x += crumple * (unit(random) - 0.5);
    }
    const Vec3 centre{crumple * (unit(random) - 0.5) * 0.2, 0, crumple * (unit(random) - 0.5)};
    std::vector<FanSector> sectors = fanOf(ring);
    bool degenerate = false;
    for (const FanSector& s : sectors) degenerate |= isDegenerateTriangle(centre, *s.fromPosition, *s.toPosition);
    if (degenerate) continue;
    if (!fanProjectsOnce(centre, sectors)) {
      ++notFlat;
      continue;
    }
    ++flat;
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        const Vec3 &a = ring[i], &b = ring[(i + 1) % n], &c = ring[j], &d = ring[(j + 1) % n];
        const bool meet = j == i + 1         ? trianglesOverlapBeyondSharedEdge(centre, b, a, d)
                          : (i == 0 && j == n - 1) ? trianglesOverlapBeyondSharedEdge(centre, a, b, c)
                                                   : trianglesOverlapBeyondSharedVertex(centre, a, b, c, d);
        ASSERT_FALSE(meet) << "trial " << trial << " sectors " << i << ", " << j;
      }
    }
  }
  EXPECT_GT(flat, 5000);
  EXPECT_GT(notFlat, 2000);
}

}  // namespace
}  // namespace grainmesh
