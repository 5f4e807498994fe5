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

inline Vec2 projectDropping(const Vec3& p, int droppedAxis) {
  switch (droppedAxis) {
    case 0: return {p[1], p[2]};
    case 1: return {p[2], p[0]};
    default: return {p[0], p[1]};
  }
}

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

  int orient2dFast(const Vec2& a, const Vec2& b, const Vec2& c) const {
    const double bax = b[0] - a[0], bay = b[1] - a[1], cax = c[0] - a[0], cay = c[1] - a[1];
    const double left = bax * cay, right = bay * cax;
    const double det = left - right;
    const double bound = (3.0 + 16.0 * 0x1p-53) * 0x1p-53 * (std::fabs(left) + std::fabs(right));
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

 private:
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
  // The finest power of two any coordinate needs, and the largest magnitude.
  int needed = 0;
  double largest = 0;
  bool representable = true;
  auto account = [&](double x) {
    if (!std::isfinite(x)) {
      representable = false;
      return;
    }
    if (x == 0) return;
    int exponent = 0;
    const double mantissa = std::frexp(std::fabs(x), &exponent);  // x = mantissa * 2^exponent
    const auto bits = static_cast<uint64_t>(std::ldexp(mantissa, 53));
    const int lowest = exponent - 53 + std::countr_zero(bits);  // x is an odd multiple of 2^lowest
    needed = std::max(needed, -lowest);
    largest = std::max(largest, std::fabs(x));
  };
  for (const Vec3& p : mesh.vertices) {
    for (double x : p) account(x);
  }
  for (double x : extraValues) account(x);
  ExactSigns signs;
  if (representable && needed <= 60 && std::ldexp(largest, needed) < 0x1p40) signs.fixedScale_ = std::ldexp(1.0, needed);
  return signs;
}

}  // namespace grainmesh::verify_detail
