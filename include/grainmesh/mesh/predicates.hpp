#pragma once
// Exact geometric predicates on double coordinates. Each sign is exact (not a
// float accident): a fast floating-point filter answers when its error bound
// allows, otherwise the determinant is evaluated exactly with floating-point
// expansion arithmetic (two-sum, fma two-product; Shewchuk, "Adaptive
// Precision Floating-Point Arithmetic and Fast Robust Geometric Predicates",
// 1997). Exact unless intermediate products underflow (|coordinate
// differences| below ~1e-100) or overflow.
//
// Used by the verifier (ray casting, self-intersection) and the simplifier
// (inversion and collision tests, paper section 5).
#include <array>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

using Vec2 = std::array<double, 2>;

// Sign of det[b-a, c-a] (+1: a, b, c counterclockwise; 0: collinear).
int orient2d(const Vec2& a, const Vec2& b, const Vec2& c);

// orient2d of the projections of a, b, c onto the coordinate plane that drops
// `droppedAxis` (0 = x: uses (y, z); 1 = y: uses (z, x); 2 = z: uses (x, y)),
// so that the projections of a right-handed triangle with normal along
// +droppedAxis come out counterclockwise.
int orient2dProjected(const Vec3& a, const Vec3& b, const Vec3& c, int droppedAxis);

// Sign of det[b-a, c-a, d-a]: +1 when d lies on the side the right-hand normal
// of triangle (a, b, c) points into, -1 on the other side, 0 when coplanar.
// (Shewchuk's orient3d has the opposite sign.)
int orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// A plain floating-point evaluation of det[b-a, c-a, d-a] with a bound on its
// error: |exact - value| <= errorBound. For estimates (ray parameters).
struct DeterminantEstimate {
  double value = 0;
  double errorBound = 0;
};
DeterminantEstimate orient3dEstimate(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// Shewchuk's o3derrboundA, (7 + 56 eps) eps with eps = 2^-53: the error of a
// sum of three differences times 2x2 minors of differences is at most this
// times its permanent.
inline constexpr double kOrient3dErrorBound = (7.0 + 56.0 * 0x1p-53) * 0x1p-53;

// The same estimate for many points d against one triangle (a, b, c): the
// normal's minors are computed once, so each point costs a dot product.
class TrianglePlaneEstimator {
 public:
  TrianglePlaneEstimator(const Vec3& a, const Vec3& b, const Vec3& c) : a_(a) {
    const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    const double uyvz = uy * vz, uzvy = uz * vy, uzvx = uz * vx, uxvz = ux * vz, uxvy = ux * vy, uyvx = uy * vx;
    normal_ = {uyvz - uzvy, uzvx - uxvz, uxvy - uyvx};
    normalMagnitude_ = {abs(uyvz) + abs(uzvy), abs(uzvx) + abs(uxvz), abs(uxvy) + abs(uyvx)};
  }
  // det = (d - a) . ((b - a) x (c - a)): differences times 2x2 minors of
  // differences, like the plain orient3d evaluation, so the same bound.
  DeterminantEstimate at(const Vec3& d) const {
    const double wx = d[0] - a_[0], wy = d[1] - a_[1], wz = d[2] - a_[2];
    const double det = wx * normal_[0] + wy * normal_[1] + wz * normal_[2];
    const double permanent = abs(wx) * normalMagnitude_[0] + abs(wy) * normalMagnitude_[1] + abs(wz) * normalMagnitude_[2];
    return {det, kOrient3dErrorBound * permanent};
  }

 private:
  static double abs(double x) { return x < 0 ? -x : x; }
  Vec3 a_, normal_, normalMagnitude_;
};

// The unfiltered double formulas, exposed only so tests can show where naive
// evaluation gets the sign wrong.
double orient2dNaive(const Vec2& a, const Vec2& b, const Vec2& c);
double orient3dNaive(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// True when a, b, c are collinear (zero area exactly; includes repeated points).
bool isDegenerateTriangle(const Vec3& a, const Vec3& b, const Vec3& c);

// How a closed segment [p, q] meets a closed triangle (a, b, c).
enum class SegmentTriangleContact {
  kDisjoint,  // no common point
  kCrossing,  // the open segment crosses the open triangle transversally at one point
  kTouching,  // any other contact: through an edge or vertex, an endpoint on the
              // triangle, or segment and triangle coplanar and meeting
};
// Requires a non-degenerate triangle; a degenerate segment (p == q) is a point.
SegmentTriangleContact classifySegmentTriangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b,
                                               const Vec3& c);
inline bool segmentIntersectsTriangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c) {
  return classifySegmentTriangle(p, q, a, b, c) != SegmentTriangleContact::kDisjoint;
}

// Closed triangles (boundaries included) share at least one point. Both
// triangles must be non-degenerate.
bool trianglesIntersect(const Vec3& a0, const Vec3& a1, const Vec3& a2, const Vec3& b0, const Vec3& b1,
                        const Vec3& b2);

// Triangles (v, a, b) and (v, c, d) share the vertex v: true when they have a
// common point other than v (their corners at v overlap). Both non-degenerate.
bool trianglesOverlapBeyondSharedVertex(const Vec3& v, const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// Triangles (u, v, a) and (u, v, b) share the edge uv: true when they have a
// common point off that edge (coplanar and folded onto each other, with a and
// b on the same side of uv). Both non-degenerate.
bool trianglesOverlapBeyondSharedEdge(const Vec3& u, const Vec3& v, const Vec3& a, const Vec3& b);

enum class TetrahedronLocation { kOutside, kInside, kOnBoundary };
// Where p lies relative to the closed tetrahedron (a, b, c, d) of either
// orientation. A flat tetrahedron has no interior: p is then kOnBoundary if
// it lies in the flat set, else kOutside.
TetrahedronLocation locatePointInTetrahedron(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c,
                                             const Vec3& d);

}  // namespace grainmesh
