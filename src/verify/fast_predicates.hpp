#pragma once
// Inline versions of the exact predicates of mesh/predicates.hpp for the
// verifier's hot loops. Each sign is still exact: the floating-point filter
// decides when its error bound allows; otherwise an exactness certificate
// (every difference, product and sum of the plain evaluation had zero rounding
// error, checked with two-sum and fma) shows that the plain value is the exact
// determinant, which is the common case for midpoint surfaces, whose vertices
// lie on a half-voxel lattice and whose coplanar neighbours give exact zeros;
// only when neither applies the expansion arithmetic of mesh/predicates.cpp
// is called.
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <span>

#include "grainmesh/mesh/predicates.hpp"

namespace grainmesh::verify_detail {

// Rounding error of a + b (Knuth's two-sum), exact.
inline double sumError(double a, double b, double sum) {
  const double bVirtual = sum - a;
  const double aVirtual = sum - bVirtual;
  return (a - aVirtual) + (b - bVirtual);
}
inline double productError(double a, double b, double product) { return std::fma(a, b, -product); }

inline int signOf(double value) { return (value > 0) - (value < 0); }

// Shewchuk's ccwerrboundA, the bound orient2dFast filters with.
inline constexpr double kOrient2dErrorBound = (3.0 + 16.0 * 0x1p-53) * 0x1p-53;

inline Vec2 projectDropping(const Vec3& p, int droppedAxis) {
  switch (droppedAxis) {
    case 0: return {p[1], p[2]};
    case 1: return {p[2], p[0]};
    default: return {p[0], p[1]};
  }
}

// A non-degenerate triangle prepared for many tests against it: its normal
// (u x v of the corner differences, as the plain orient3d evaluates it) and
// the magnitudes that bound that evaluation's rounding, so the side of a
// point costs a dot product unless the point is (nearly) in the plane.
struct TrianglePlane {
  std::array<const Vec3*, 3> corner{};
  Vec3 normal{}, magnitude{};
  int axis = 2;  // a coordinate axis the triangle projects faithfully along (see ExactSigns::preparePlane)
  // Fixed-point mode: corner 0 and the normal in integers, exact, filled
  // when the floating-point filter first fails (a cache, hence mutable).
  mutable bool fixedReady = false;
  mutable std::array<int64_t, 3> fixedAnchor{};
  mutable std::array<__int128, 3> fixedNormal{};

  TrianglePlane() = default;
  TrianglePlane(const Vec3& a, const Vec3& b, const Vec3& c) : corner{&a, &b, &c} {
    const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    const double uyvz = uy * vz, uzvy = uz * vy, uzvx = uz * vx, uxvz = ux * vz, uxvy = ux * vy, uyvx = uy * vx;
    normal = {uyvz - uzvy, uzvx - uxvz, uxvy - uyvx};
    magnitude = {std::fabs(uyvz) + std::fabs(uzvy), std::fabs(uzvx) + std::fabs(uxvz), std::fabs(uxvy) + std::fabs(uyvx)};
  }
};

// Exact signs for the verifier's hot loops. Modes, fastest first:
//  - fixed point (fixedScale > 0): every coordinate that will be passed is an
//    integer multiple of 1 / fixedScale below 2^40 / fixedScale (true of PLY
//    float coordinates of voxel-sized meshes), so after the floating-point
//    filter the determinant is evaluated exactly in 128-bit integers;
//  - otherwise filter, then the exactness certificate, then expansions.
class ExactSigns {
 public:
  ExactSigns() = default;
  // Fixed-point mode if every coordinate of `mesh` and every value of
  // `extraValues` fits (see above).
  static ExactSigns forMesh(const SurfaceMesh& mesh, std::span<const double> extraValues = {});
  bool fixedPoint() const { return fixedScale_ > 0; }
  // In fixed-point mode: the coordinates as exact integers (units of
  // 1 / fixedScale, magnitudes below 2^40).
  std::array<int64_t, 3> fixedCoordinates(const Vec3& p) const { return {toFixed(p[0]), toFixed(p[1]), toFixed(p[2])}; }

  int orient2dFast(const Vec2& a, const Vec2& b, const Vec2& c) const {
    const double bax = b[0] - a[0], bay = b[1] - a[1], cax = c[0] - a[0], cay = c[1] - a[1];
    const double left = bax * cay, right = bay * cax;
    const double det = left - right;
    const double bound = kOrient2dErrorBound * (std::fabs(left) + std::fabs(right));
    if (det > bound || -det > bound) return signOf(det);
    if (fixedScale_ > 0) return orient2dExactFixed(a, b, c);
    const double error = std::fabs(sumError(b[0], -a[0], bax)) + std::fabs(sumError(b[1], -a[1], bay)) +
                         std::fabs(sumError(c[0], -a[0], cax)) + std::fabs(sumError(c[1], -a[1], cay)) +
                         std::fabs(productError(bax, cay, left)) + std::fabs(productError(bay, cax, right)) +
                         std::fabs(sumError(left, -right, det));
    if (error == 0 && std::isfinite(det)) return signOf(det);
    return grainmesh::orient2d(a, b, c);
  }


  int orient2dProjectedFast(const Vec3& a, const Vec3& b, const Vec3& c, int droppedAxis) const {
    return orient2dFast(projectDropping(a, droppedAxis), projectDropping(b, droppedAxis),
                        projectDropping(c, droppedAxis));
  }

  // Sign of det[b-a, c-a, d-a] (same convention as grainmesh::orient3d).
  int orient3dFast(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) const {
    const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    const double wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
    const double vywz = vy * wz, vzwy = vz * wy, vzwx = vz * wx, vxwz = vx * wz, vxwy = vx * wy, vywx = vy * wx;
    const double m0 = vywz - vzwy, m1 = vzwx - vxwz, m2 = vxwy - vywx;
    const double p0 = ux * m0, p1 = uy * m1, p2 = uz * m2;
    const double s01 = p0 + p1;
    const double det = s01 + p2;
    const double permanent = std::fabs(ux) * (std::fabs(vywz) + std::fabs(vzwy)) +
                             std::fabs(uy) * (std::fabs(vzwx) + std::fabs(vxwz)) +
                             std::fabs(uz) * (std::fabs(vxwy) + std::fabs(vywx));
    const double bound = kOrient3dErrorBound * permanent;
    if (det > bound || -det > bound) return signOf(det);
    if (fixedScale_ > 0) return orient3dExactFixed(a, b, c, d);
    double error = std::fabs(sumError(b[0], -a[0], ux)) + std::fabs(sumError(b[1], -a[1], uy)) +
                   std::fabs(sumError(b[2], -a[2], uz)) + std::fabs(sumError(c[0], -a[0], vx)) +
                   std::fabs(sumError(c[1], -a[1], vy)) + std::fabs(sumError(c[2], -a[2], vz)) +
                   std::fabs(sumError(d[0], -a[0], wx)) + std::fabs(sumError(d[1], -a[1], wy)) +
                   std::fabs(sumError(d[2], -a[2], wz));
    error += std::fabs(productError(vy, wz, vywz)) + std::fabs(productError(vz, wy, vzwy)) +
             std::fabs(productError(vz, wx, vzwx)) + std::fabs(productError(vx, wz, vxwz)) +
             std::fabs(productError(vx, wy, vxwy)) + std::fabs(productError(vy, wx, vywx));
    error += std::fabs(sumError(vywz, -vzwy, m0)) + std::fabs(sumError(vzwx, -vxwz, m1)) +
             std::fabs(sumError(vxwy, -vywx, m2));
    error += std::fabs(productError(ux, m0, p0)) + std::fabs(productError(uy, m1, p1)) +
             std::fabs(productError(uz, m2, p2));
    error += std::fabs(sumError(p0, p1, s01)) + std::fabs(sumError(s01, p2, det));
    // Zero errors with finite values (no overflow; an underflowed product has a
    // nonzero fma residual or is an exact zero) make `det` exact.
    if (error == 0 && std::isfinite(det)) return signOf(det);
    return grainmesh::orient3d(a, b, c, d);
  }


  // The same answers as the functions of mesh/predicates.hpp with these names,
  // built on the inline signs above.

  // A coordinate plane onto which triangle (a, b, c) projects without
  // collapsing, or -1 if it is degenerate.
  int nondegenerateProjectionFast(const Vec3& a, const Vec3& b, const Vec3& c) const {
    for (int axis = 2; axis >= 0; --axis) {
      if (orient2dProjectedFast(a, b, c, axis) != 0) return axis;
    }
    return -1;
  }

  bool isDegenerateTriangleFast(const Vec3& a, const Vec3& b, const Vec3& c) const {
    return nondegenerateProjectionFast(a, b, c) < 0;
  }

  // Closed 2-D segments [p, q] and [a, b] meet.
  bool segmentsIntersect2dFast(const Vec2& p, const Vec2& q, const Vec2& a, const Vec2& b) const {
    const int o1 = orient2dFast(p, q, a), o2 = orient2dFast(p, q, b);
    if (o1 != 0 && o1 == o2) return false;
    const int o3 = orient2dFast(a, b, p), o4 = orient2dFast(a, b, q);
    if (o3 != 0 && o3 == o4) return false;
    if (o1 == 0 && o2 == 0 && o3 == 0 && o4 == 0) {
      for (int k = 0; k < 2; ++k) {
        if (std::max(p[k], q[k]) < std::min(a[k], b[k]) || std::max(a[k], b[k]) < std::min(p[k], q[k])) return false;
      }
    }
    return true;
  }

  // Point in a closed non-degenerate 2-D triangle of either orientation.
  bool pointInTriangle2dFast(const Vec2& p, const Vec2& a, const Vec2& b, const Vec2& c) const {
    const int o1 = orient2dFast(a, b, p), o2 = orient2dFast(b, c, p);
    if (o1 * o2 < 0) return false;
    const int o3 = orient2dFast(c, a, p);
    const bool anyPositive = o1 > 0 || o2 > 0 || o3 > 0;
    const bool anyNegative = o1 < 0 || o2 < 0 || o3 < 0;
    return !(anyPositive && anyNegative);
  }

  // Closed segment [p, q] meets closed non-degenerate triangle (a, b, c).
  bool segmentIntersectsTriangleFast(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c) const {
    const int sp = orient3dFast(a, b, c, p), sq = orient3dFast(a, b, c, q);
    if (sp != 0 && sp == sq) return false;
    if (sp == 0 && sq == 0) {
      const int axis = nondegenerateProjectionFast(a, b, c);
      const Vec2 pp = projectDropping(p, axis), pq = projectDropping(q, axis);
      const Vec2 pa = projectDropping(a, axis), pb = projectDropping(b, axis), pc = projectDropping(c, axis);
      return pointInTriangle2dFast(pp, pa, pb, pc) || pointInTriangle2dFast(pq, pa, pb, pc) ||
             segmentsIntersect2dFast(pp, pq, pa, pb) || segmentsIntersect2dFast(pp, pq, pb, pc) ||
             segmentsIntersect2dFast(pp, pq, pc, pa);
    }
    const int e1 = orient3dFast(p, q, a, b), e2 = orient3dFast(p, q, b, c);
    if (e1 * e2 < 0) return false;
    const int e3 = orient3dFast(p, q, c, a);
    const bool anyPositive = e1 > 0 || e2 > 0 || e3 > 0;
    const bool anyNegative = e1 < 0 || e2 < 0 || e3 < 0;
    return !(anyPositive && anyNegative);
  }

  // Coplanar closed non-degenerate triangles share a point: no edge line of
  // either strictly separates the other triangle (separating axis theorem; a
  // strictly separating line of two disjoint triangles can be moved onto an
  // edge of one of them). `axis` is a projection faithful for both.
  bool coplanarTrianglesIntersect(const Vec3& a0, const Vec3& a1, const Vec3& a2, const Vec3& b0,
                                         const Vec3& b1, const Vec3& b2, int axis) const {
    const Vec2 a[3] = {projectDropping(a0, axis), projectDropping(a1, axis), projectDropping(a2, axis)};
    const Vec2 b[3] = {projectDropping(b0, axis), projectDropping(b1, axis), projectDropping(b2, axis)};
    auto separates = [this](const Vec2* first, const Vec2* second) {
      const int sigma = orient2dFast(first[0], first[1], first[2]);
      for (int i = 0; i < 3; ++i) {
        const Vec2& p = first[i];
        const Vec2& q = first[(i + 1) % 3];
        bool allOutside = true;
        for (int j = 0; j < 3 && allOutside; ++j) allOutside = orient2dFast(p, q, second[j]) * sigma < 0;
        if (allOutside) return true;
      }
      return false;
    };
    return !separates(a, b) && !separates(b, a);
  }

  bool trianglesIntersectFast(const Vec3& a0, const Vec3& a1, const Vec3& a2, const Vec3& b0, const Vec3& b1,
                                     const Vec3& b2) const {
    const int s0 = orient3dFast(a0, a1, a2, b0), s1 = orient3dFast(a0, a1, a2, b1), s2 = orient3dFast(a0, a1, a2, b2);
    if (s0 != 0 && s0 == s1 && s1 == s2) return false;
    if (s0 == 0 && s1 == 0 && s2 == 0) {
      // Coplanar: both project faithfully along the first triangle's axis.
      return coplanarTrianglesIntersect(a0, a1, a2, b0, b1, b2, nondegenerateProjectionFast(a0, a1, a2));
    }
    const int t0 = orient3dFast(b0, b1, b2, a0), t1 = orient3dFast(b0, b1, b2, a1), t2 = orient3dFast(b0, b1, b2, a2);
    if (t0 != 0 && t0 == t1 && t1 == t2) return false;
    return segmentIntersectsTriangleFast(a0, a1, b0, b1, b2) || segmentIntersectsTriangleFast(a1, a2, b0, b1, b2) ||
           segmentIntersectsTriangleFast(a2, a0, b0, b1, b2) || segmentIntersectsTriangleFast(b0, b1, a0, a1, a2) ||
           segmentIntersectsTriangleFast(b1, b2, a0, a1, a2) || segmentIntersectsTriangleFast(b2, b0, a0, a1, a2);
  }

  // Within the plane of the non-degenerate triangle (v, a, b), projected along
  // `axis`: the direction from v to x lies in the closed wedge of a - v, b - v.
  bool directionInWedgeFast(const Vec3& v, const Vec3& a, const Vec3& b, const Vec3& x, int axis) const {
    const Vec2 pv = projectDropping(v, axis), pa = projectDropping(a, axis), pb = projectDropping(b, axis),
               px = projectDropping(x, axis);
    const int sigma = orient2dFast(pv, pa, pb);
    return orient2dFast(pv, pa, px) * sigma >= 0 && orient2dFast(pv, px, pb) * sigma >= 0;
  }

  bool trianglesOverlapBeyondSharedVertexFast(const Vec3& v, const Vec3& a, const Vec3& b, const Vec3& c,
                                                     const Vec3& d) const {
    const int sc = orient3dFast(v, a, b, c), sd = orient3dFast(v, a, b, d);
    if (sc == sd && sc != 0) return false;
    const int axis = nondegenerateProjectionFast(v, a, b);
    if (sc == 0 && sd == 0) {
      return directionInWedgeFast(v, a, b, c, axis) || directionInWedgeFast(v, a, b, d, axis) ||
             directionInWedgeFast(v, c, d, a, axis) || directionInWedgeFast(v, c, d, b, axis);
    }
    if (sc == 0) return directionInWedgeFast(v, a, b, c, axis);
    if (sd == 0) return directionInWedgeFast(v, a, b, d, axis);
    const int e1 = orient3dFast(c, d, v, a), e2 = orient3dFast(c, d, b, v);
    return e1 * sd >= 0 && e2 * sd >= 0;
  }

  bool trianglesOverlapBeyondSharedEdgeFast(const Vec3& u, const Vec3& v, const Vec3& a, const Vec3& b) const {
    if (orient3dFast(u, v, a, b) != 0) return false;
    const int axis = nondegenerateProjectionFast(u, v, a);
    return orient2dProjectedFast(u, v, a, axis) == orient2dProjectedFast(u, v, b, axis);
  }

  // ---- Tests on prepared planes (same answers as the functions above) ----

  // Fills plane.axis: the largest normal component when the orient2d bound
  // shows it is nonzero, else the first nonzero one of z, y, x (exact).
  void preparePlane(TrianglePlane& plane) const {
    const Vec3& n = plane.normal;
    const int largest = std::fabs(n[0]) > std::fabs(n[1]) ? (std::fabs(n[0]) > std::fabs(n[2]) ? 0 : 2)
                                                          : (std::fabs(n[1]) > std::fabs(n[2]) ? 1 : 2);
    // The normal's components are the projected orient2d values (dropping
    // x: (y, z), y: (z, x), z: (x, y)), evaluated like orient2dFast.
    if (std::fabs(n[largest]) > kOrient2dErrorBound * plane.magnitude[largest]) {
      plane.axis = largest;
    } else {
      plane.axis = nondegenerateProjectionFast(*plane.corner[0], *plane.corner[1], *plane.corner[2]);
    }
  }

  // Sign of orient3d(corner 0, corner 1, corner 2, d), exact. Also the sign
  // for any cyclic rotation of the corners (the same determinant).
  int side(const TrianglePlane& plane, const Vec3& d) const {
    const Vec3& a = *plane.corner[0];
    const double wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
    const double det = wx * plane.normal[0] + wy * plane.normal[1] + wz * plane.normal[2];
    const double permanent = std::fabs(wx) * plane.magnitude[0] + std::fabs(wy) * plane.magnitude[1] +
                             std::fabs(wz) * plane.magnitude[2];
    // w . (u x v) is a sum of differences times 2x2 minors of differences,
    // the form Shewchuk's orient3d bound covers.
    const double bound = kOrient3dErrorBound * permanent;
    if (det > bound) return 1;
    if (-det > bound) return -1;
    if (fixedScale_ > 0) return sideFixed(plane, d);
    return orient3dFast(a, *plane.corner[1], *plane.corner[2], d);
  }

  // Sign of the orient2d of the triangle's projection along `axis` (the
  // normal's component along it), exact.
  int projectedOrientation(const TrianglePlane& plane, int axis) const {
    if (std::fabs(plane.normal[axis]) > kOrient2dErrorBound * plane.magnitude[axis]) return signOf(plane.normal[axis]);
    return orient2dProjectedFast(*plane.corner[0], *plane.corner[1], *plane.corner[2], axis);
  }

  // Closed non-degenerate triangles meet; the answer of trianglesIntersectFast
  // from at most eight signs. Unless the triangles are coplanar or one
  // touches the other's plane at a single corner (then that corner must lie
  // in the other triangle), each meets the line of the two planes in a
  // segment, and the signs of two tetrahedra order the segments' ends
  // (Devillers and Guigue, "Faster triangle-triangle intersection tests",
  // INRIA RR-4488, 2002; here with corners on the other plane allowed).
  bool trianglesIntersect(const TrianglePlane& s, const TrianglePlane& t) const {
    const std::array<int, 3> tSides{side(s, *t.corner[0]), side(s, *t.corner[1]), side(s, *t.corner[2])};
    if (tSides[0] == tSides[1] && tSides[1] == tSides[2]) {
      if (tSides[0] != 0) return false;
      return coplanarTrianglesIntersect(*s.corner[0], *s.corner[1], *s.corner[2], *t.corner[0], *t.corner[1],
                                        *t.corner[2], s.axis);
    }
    const std::array<int, 3> sSides{side(t, *s.corner[0]), side(t, *s.corner[1]), side(t, *s.corner[2])};
    if (sSides[0] == sSides[1] && sSides[1] == sSides[2]) {
      if (sSides[0] != 0) return false;
      // Not reached with exact signs (s in t's plane puts t in s's plane).
      return coplanarTrianglesIntersect(*s.corner[0], *s.corner[1], *s.corner[2], *t.corner[0], *t.corner[1],
                                        *t.corner[2], s.axis);
    }
    auto inTriangle = [this](const Vec3& x, const TrianglePlane& plane) {
      const int axis = plane.axis;
      return pointInTriangle2dFast(projectDropping(x, axis), projectDropping(*plane.corner[0], axis),
                                   projectDropping(*plane.corner[1], axis), projectDropping(*plane.corner[2], axis));
    };
    if (const int k = touchingCorner(sSides); k >= 0) return inTriangle(*s.corner[k], t);
    if (const int k = touchingCorner(tSides); k >= 0) return inTriangle(*t.corner[k], s);
    // p1 strictly on one side of t's plane, q1 and r1 on the closed other
    // side (so s meets the plane in the segment between its points on p1q1
    // and p1r1); likewise p2 for s's plane. Each other triangle is reversed
    // if needed so that p1 and p2 are on the positive sides.
    const int i = loneCorner(sSides), j = loneCorner(tSides);
    const Vec3& p1 = *s.corner[i];
    const Vec3* q1 = s.corner[(i + 1) % 3];
    const Vec3* r1 = s.corner[(i + 2) % 3];
    const Vec3& p2 = *t.corner[j];
    const Vec3* q2 = t.corner[(j + 1) % 3];
    const Vec3* r2 = t.corner[(j + 2) % 3];
    if (sSides[i] < 0) std::swap(q2, r2);
    if (tSides[j] < 0) std::swap(q1, r1);
    // Along the line of the planes (direction n1 x n2), s covers
    // [on p1r1, on p1q1] and t [on p2q2, on p2r2]; orient3d(p1, q1, p2, q2)
    // has the sign of (t's start - s's end), orient3d(p1, r1, p2, r2) of
    // (t's end - s's start).
    return orient3dFast(p1, *q1, p2, *q2) <= 0 && orient3dFast(p1, *r1, p2, *r2) >= 0;
  }

  // trianglesOverlapBeyondSharedVertexFast for s = (v, a, b) and t = (v, c, d),
  // cyclic rotations of the triangles of the planes.
  bool trianglesOverlapBeyondSharedVertex(const TrianglePlane& s, const TrianglePlane& t, const Vec3& v,
                                          const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) const {
    const int sc = side(s, c), sd = side(s, d);
    if (sc == sd && sc != 0) return false;
    const int axis = s.axis;
    if (sc == 0 && sd == 0) {
      // Both in one plane. The wedges at v (each under 180 degrees) are arcs
      // of directions; two such arcs meet iff one contains the other's first
      // direction, counterclockwise in the projection.
      const Vec2 pv = projectDropping(v, axis), pa = projectDropping(a, axis), pb = projectDropping(b, axis),
                 pc = projectDropping(c, axis), pd = projectDropping(d, axis);
      const int sigmaS = projectedOrientation(s, axis), sigmaT = projectedOrientation(t, axis);
      auto inWedgeS = [&](const Vec2& x) {
        return orient2dFast(pv, pa, x) * sigmaS >= 0 && orient2dFast(pv, x, pb) * sigmaS >= 0;
      };
      auto inWedgeT = [&](const Vec2& x) {
        return orient2dFast(pv, pc, x) * sigmaT >= 0 && orient2dFast(pv, x, pd) * sigmaT >= 0;
      };
      // Counterclockwise, s runs a -> b if sigmaS > 0 and b -> a otherwise.
      const Vec2& sFirst = sigmaS > 0 ? pa : pb;
      const Vec2& tFirst = sigmaT > 0 ? pc : pd;
      return inWedgeT(sFirst) || inWedgeS(tFirst);
    }
    if (sc == 0) return directionInWedgeFast(v, a, b, c, axis);
    if (sd == 0) return directionInWedgeFast(v, a, b, d, axis);
    // c, d strictly on opposite sides: t meets the plane of s in a segment
    // from v; it must leave v into the wedge of s. orient3d(c, d, v, x) is
    // the side of x from t's plane.
    const int e1 = side(t, a), e2 = -side(t, b);
    return e1 * sd >= 0 && e2 * sd >= 0;
  }

  // trianglesOverlapBeyondSharedEdgeFast for s = (u, v, a), t = (v, u, b) or
  // (u, v, b) (any corner order): coplanar with a and b on one side of uv.
  bool trianglesOverlapBeyondSharedEdge(const TrianglePlane& s, const Vec3& u, const Vec3& v, const Vec3& a,
                                        const Vec3& b) const {
    if (side(s, b) != 0) return false;
    return orient2dProjectedFast(u, v, a, s.axis) == orient2dProjectedFast(u, v, b, s.axis);
  }

 private:
  // For the signs of a triangle's corners against the other's plane: the
  // corner in the plane when the other two are strictly on one side, else -1.
  static int touchingCorner(const std::array<int, 3>& sides) {
    for (int k = 0; k < 3; ++k) {
      if (sides[k] == 0 && sides[(k + 1) % 3] != 0 && sides[(k + 1) % 3] == sides[(k + 2) % 3]) return k;
    }
    return -1;
  }
  // A corner strictly on one side with the other two on the closed other
  // side (exists unless all three signs agree or touchingCorner applies).
  static int loneCorner(const std::array<int, 3>& sides) {
    for (int k = 0; k < 3; ++k) {
      if (sides[k] != 0 && sides[(k + 1) % 3] * sides[k] <= 0 && sides[(k + 2) % 3] * sides[k] <= 0) return k;
    }
    return 0;
  }
  // side() in 128-bit integers: differences < 2^41, normal components
  // < 2^83, products < 2^124, sum < 2^126.
  int sideFixed(const TrianglePlane& plane, const Vec3& d) const {
    if (!plane.fixedReady) {
      const Vec3 &a = *plane.corner[0], &b = *plane.corner[1], &c = *plane.corner[2];
      plane.fixedAnchor = {toFixed(a[0]), toFixed(a[1]), toFixed(a[2])};
      const __int128 ux = toFixed(b[0]) - plane.fixedAnchor[0], uy = toFixed(b[1]) - plane.fixedAnchor[1],
                     uz = toFixed(b[2]) - plane.fixedAnchor[2];
      const __int128 vx = toFixed(c[0]) - plane.fixedAnchor[0], vy = toFixed(c[1]) - plane.fixedAnchor[1],
                     vz = toFixed(c[2]) - plane.fixedAnchor[2];
      plane.fixedNormal = {uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx};
      plane.fixedReady = true;
    }
    const __int128 wx = toFixed(d[0]) - plane.fixedAnchor[0], wy = toFixed(d[1]) - plane.fixedAnchor[1],
                   wz = toFixed(d[2]) - plane.fixedAnchor[2];
    const __int128 det = wx * plane.fixedNormal[0] + wy * plane.fixedNormal[1] + wz * plane.fixedNormal[2];
    return (det > 0) - (det < 0);
  }
  int orient2dExactFixed(const Vec2& a, const Vec2& b, const Vec2& c) const {
    const __int128 bax = toFixed(b[0]) - toFixed(a[0]), bay = toFixed(b[1]) - toFixed(a[1]);
    const __int128 cax = toFixed(c[0]) - toFixed(a[0]), cay = toFixed(c[1]) - toFixed(a[1]);
    const __int128 det = bax * cay - bay * cax;
    return (det > 0) - (det < 0);
  }
  int orient3dExactFixed(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) const {
    const int64_t ax = toFixed(a[0]), ay = toFixed(a[1]), az = toFixed(a[2]);
    const __int128 ux = toFixed(b[0]) - ax, uy = toFixed(b[1]) - ay, uz = toFixed(b[2]) - az;
    const __int128 vx = toFixed(c[0]) - ax, vy = toFixed(c[1]) - ay, vz = toFixed(c[2]) - az;
    const __int128 wx = toFixed(d[0]) - ax, wy = toFixed(d[1]) - ay, wz = toFixed(d[2]) - az;
    // |differences| < 2^41, minors < 2^83, terms < 2^124: no overflow.
    const __int128 det = ux * (vy * wz - vz * wy) + uy * (vz * wx - vx * wz) + uz * (vx * wy - vy * wx);
    return (det > 0) - (det < 0);
  }
  int64_t toFixed(double x) const { return static_cast<int64_t>(x * fixedScale_); }

  double fixedScale_ = 0;
};

inline ExactSigns ExactSigns::forMesh(const SurfaceMesh& mesh, std::span<const double> extraValues) {
  // The finest power of two any coordinate needs, and the largest magnitude,
  // read off the bits (frexp and ldexp per coordinate cost more than the
  // rest of a mesh pass).
  int needed = 0;
  uint64_t largestBits = 0;  // |x| of finite doubles orders like its bits
  bool representable = true;
  auto account = [&](double x) {
    const uint64_t bits = std::bit_cast<uint64_t>(x) & ~(uint64_t{1} << 63);
    const int biased = static_cast<int>(bits >> 52);
    if (biased == 0x7ff) {
      representable = false;  // infinity or NaN
      return;
    }
    if (bits == 0) return;
    const uint64_t fraction = bits & ((uint64_t{1} << 52) - 1);
    // x = (fraction + 2^52 [normal]) * 2^(exponent - 1075); subnormals have exponent 1.
    const uint64_t significand = biased == 0 ? fraction : fraction | (uint64_t{1} << 52);
    const int lowest = std::max(biased, 1) - 1075 + std::countr_zero(significand);  // x is an odd multiple of 2^lowest
    needed = std::max(needed, -lowest);
    largestBits = std::max(largestBits, bits);
  };
  for (const Vec3& p : mesh.vertices) {
    for (double x : p) account(x);
  }
  for (double x : extraValues) account(x);
  ExactSigns signs;
  const double largest = std::bit_cast<double>(largestBits);
  if (representable && needed <= 60 && std::ldexp(largest, needed) < 0x1p40) {
    signs.fixedScale_ = std::ldexp(1.0, needed);
  }
  return signs;
}

}  // namespace grainmesh::verify_detail
