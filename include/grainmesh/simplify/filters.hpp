#pragma once
// Floating-point filters with rigorous error bounds for the simplifier's
// intersection tests: a certain answer is exact, an uncertain one (0) sends
// the caller to the exact predicates of mesh/predicates.hpp.
//
// PlaneFilter evaluates det[b - a, c - a, p - a] (the sign orient3d(a, b, c,
// p) gives) for many p with the cross product computed once. Each evaluation
// has the structure of orient3d's own filter (two-term minors of the first
// two difference vectors times the third), so Shewchuk's bound
// (7 + 56 eps) eps * permanent applies; we use 8 eps.
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>

#include "grainmesh/mesh/predicates.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

class PlaneFilter {
 public:
  static constexpr double kBound = 8.0 * (std::numeric_limits<double>::epsilon() / 2);

  PlaneFilter() = default;
  PlaneFilter(const Vec3& a, const Vec3& b, const Vec3& c) : origin_(a) {
    const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    const double uyvz = uy * vz, uzvy = uz * vy, uzvx = uz * vx, uxvz = ux * vz, uxvy = ux * vy, uyvx = uy * vx;
    normal_ = {uyvz - uzvy, uzvx - uxvz, uxvy - uyvx};
    coefficient_ = {std::fabs(uyvz) + std::fabs(uzvy), std::fabs(uzvx) + std::fabs(uxvz),
                    std::fabs(uxvy) + std::fabs(uyvx)};
  }
  // The determinant at p and a bound on its error.
  void evaluate(const Vec3& p, double& det, double& bound) const {
    const double wx = p[0] - origin_[0], wy = p[1] - origin_[1], wz = p[2] - origin_[2];
    det = normal_[0] * wx + normal_[1] * wy + normal_[2] * wz;
    bound = kBound * (coefficient_[0] * std::fabs(wx) + coefficient_[1] * std::fabs(wy) + coefficient_[2] * std::fabs(wz));
  }
  static int signOf(double det, double bound) { return det > bound ? 1 : (-det > bound ? -1 : 0); }
  // +1 / -1 when the sign is certain, 0 when it may be zero.
  int side(const Vec3& p) const {
    const double wx = p[0] - origin_[0], wy = p[1] - origin_[1], wz = p[2] - origin_[2];
    const double det = normal_[0] * wx + normal_[1] * wy + normal_[2] * wz;
    const double bound =
        kBound * (coefficient_[0] * std::fabs(wx) + coefficient_[1] * std::fabs(wy) + coefficient_[2] * std::fabs(wz));
    if (det > bound) return 1;
    if (-det > bound) return -1;
    return 0;
  }
  // +1 / -1 when the whole box centre +- half lies strictly on that side, 0
  // otherwise. A culling shortcut whose margin is many orders of magnitude
  // above the rounding error (the rounding of the centre included).
  int boxSide(const Vec3& centre, const Vec3& half) const {
    const double wx = centre[0] - origin_[0], wy = centre[1] - origin_[1], wz = centre[2] - origin_[2];
    const double det = normal_[0] * wx + normal_[1] * wy + normal_[2] * wz;
    const double radius =
        std::fabs(normal_[0]) * half[0] + std::fabs(normal_[1]) * half[1] + std::fabs(normal_[2]) * half[2];
    const double coefficients = coefficient_[0] + coefficient_[1] + coefficient_[2];
    const double reach = std::fabs(wx) + std::fabs(wy) + std::fabs(wz) + half[0] + half[1] + half[2];
    const double magnitude = std::fabs(centre[0]) + std::fabs(centre[1]) + std::fabs(centre[2]);
    const double slack = radius + 1e-9 * coefficients * reach + 1e-12 * coefficients * magnitude;
    if (det > slack) return 1;
    if (-det > slack) return -1;
    return 0;
  }
  const Vec3& normal() const { return normal_; }
  const Vec3& origin() const { return origin_; }
  // Per-axis factors of the bound: evaluate's bound is
  // kBound * sum_a coefficients()[a] * |p[a] - origin()[a]|.
  const Vec3& coefficients() const { return coefficient_; }

 private:
  Vec3 origin_{}, normal_{}, coefficient_{};
};

// orient3d(a, b, c, d) from a plain double evaluation when its error bound
// (Shewchuk's, kOrient3dErrorBound) allows: +1 / -1 certain, 0 undecided.
inline int orient3dFiltered(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  const double wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
  const double vywz = vy * wz, vzwy = vz * wy, vzwx = vz * wx, vxwz = vx * wz, vxwy = vx * wy, vywx = vy * wx;
  const double det = ux * (vywz - vzwy) + uy * (vzwx - vxwz) + uz * (vxwy - vywx);
  const double permanent = std::fabs(ux) * (std::fabs(vywz) + std::fabs(vzwy)) +
                           std::fabs(uy) * (std::fabs(vzwx) + std::fabs(vxwz)) +
                           std::fabs(uz) * (std::fabs(vxwy) + std::fabs(vywx));
  const double bound = kOrient3dErrorBound * permanent;
  return det > bound ? 1 : (-det > bound ? -1 : 0);
}

// A triangle's plane and, through each edge, a plane roughly perpendicular
// to it: the triangle lies in the closed half-space on its third vertex's
// side, so a set strictly on the other side of one is disjoint from it (or
// meets it only on that edge's line, if it touches the edge's plane there).
class TriangleFilter {
 public:
  TriangleFilter() = default;
  TriangleFilter(const Vec3& a, const Vec3& b, const Vec3& c) : plane_(a, b, c) {
    const Vec3* v[3] = {&a, &b, &c};
    const Vec3& n = plane_.normal();
    const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int e = 0; e < 3; ++e) {
      inside_[e] = 0;
      if (!(length > 0) || !std::isfinite(length)) continue;
      const Vec3& p = *v[e];
      const Vec3& q = *v[(e + 1) % 3];
      const Vec3& opposite = *v[(e + 2) % 3];
      const double edge = std::sqrt((q[0] - p[0]) * (q[0] - p[0]) + (q[1] - p[1]) * (q[1] - p[1]) +
                                    (q[2] - p[2]) * (q[2] - p[2]));
      const double scale = edge / length;
      // Any point off the line pq defines a valid plane; p + scaled normal is one.
      const Vec3 lifted{p[0] + n[0] * scale, p[1] + n[1] * scale, p[2] + n[2] * scale};
      edges_[e] = PlaneFilter(p, q, lifted);
      inside_[e] = edges_[e].side(opposite);  // 0 (unusable) if uncertain
    }
  }
  int side(const Vec3& p) const { return plane_.side(p); }
  int boxSide(const Vec3& centre, const Vec3& half) const { return plane_.boxSide(centre, half); }
  // p is certainly strictly outside the plane of edge e (from corner e to e+1).
  bool outside(int e, const Vec3& p) const {
    if (inside_[e] == 0) return false;
    const int s = edges_[e].side(p);
    return s != 0 && s != inside_[e];
  }
  // The whole box is certainly strictly outside the plane of some edge.
  bool boxOutside(const Vec3& centre, const Vec3& half) const {
    for (int e = 0; e < 3; ++e) {
      if (inside_[e] != 0 && edges_[e].boxSide(centre, half) == -inside_[e]) return true;
    }
    return false;
  }
  const PlaneFilter& plane() const { return plane_; }
  const PlaneFilter& edgePlane(int e) const { return edges_[e]; }
  // Side of the triangle's interior relative to edge plane e (0: unusable).
  int insideSign(int e) const { return inside_[e]; }

 private:
  PlaneFilter plane_;
  std::array<PlaneFilter, 3> edges_{};
  std::array<int, 3> inside_{};
};

// orient2dProjected (mesh/predicates.hpp: the same axes and sign) from a
// plain evaluation when Shewchuk's bound (ccwerrboundA) allows: +1 / -1
// certain, 0 undecided.
inline int orient2dProjectedFiltered(const Vec3& a, const Vec3& b, const Vec3& c, int dropped) {
  const int x = (dropped + 1) % 3, y = (dropped + 2) % 3;
  const double left = (a[x] - c[x]) * (b[y] - c[y]);
  const double right = (a[y] - c[y]) * (b[x] - c[x]);
  const double det = left - right;
  const double bound = (3.0 + 16.0 * 0x1p-53) * 0x1p-53 * (std::fabs(left) + std::fabs(right));
  return det > bound ? 1 : (-det > bound ? -1 : 0);
}

// The axis of the largest |normal| component: dropping it projects a
// triangle of that normal onto a proper triangle.
inline int dominantAxis(const Vec3& normal) {
  const double x = std::fabs(normal[0]), y = std::fabs(normal[1]), z = std::fabs(normal[2]);
  return x >= y && x >= z ? 0 : (y >= z ? 1 : 2);
}

// The projections of the corners p and q lie strictly beyond one of the
// lines through v along the edges (v, e1), (v, e2) of the triangle (v, e1, e2),
// on the side away from it, and that triangle's projection is proper.
inline bool wedgeSeparates(const Vec3& v, const Vec3& e1, const Vec3& e2, const Vec3& p, const Vec3& q,
                           int dropped) {
  const int side = orient2dProjectedFiltered(v, e1, e2, dropped);
  if (side == 0) return false;
  auto beyond = [&](const Vec3& edge, int away) {
    return orient2dProjectedFiltered(v, edge, p, dropped) == away &&
           orient2dProjectedFiltered(v, edge, q, dropped) == away;
  };
  return beyond(e1, -side) || beyond(e2, side);
}

// Triangles A = (v, a1, a2) and B = (v, c, d) meet only at v when their
// projections onto a coordinate plane do, and one projection is a proper
// triangle (the projection is then one-to-one on it): certain when a line
// through v along an edge of one leaves the other's two far corners strictly
// on its far side. Decides the (nearly) coplanar pairs of a flat region,
// which the plane filters cannot, without the exact predicates.
inline bool projectionsMeetOnlyAtVertex(const Vec3& v, const Vec3& a1, const Vec3& a2, const Vec3& c,
                                        const Vec3& d, int dropped) {
  return wedgeSeparates(v, a1, a2, c, d, dropped) || wedgeSeparates(v, c, d, a1, a2, dropped);
}

// Triangles (u, w, a) and (u, w, b) sharing the edge uw meet only on it when
// a and b project strictly to opposite sides of uw's line (the projection is
// then one-to-one on the first, which must be a proper triangle there).
inline bool projectionsMeetOnlyOnEdge(const Vec3& u, const Vec3& w, const Vec3& a, const Vec3& b, int dropped) {
  const int sideA = orient2dProjectedFiltered(u, w, a, dropped);
  return sideA != 0 && orient2dProjectedFiltered(u, w, b, dropped) == -sideA;
}

// One triangle (centre, from, to) of a fan around a vertex, in the
// triangle's own cyclic order.
struct FanSector {
  int32_t from = -1, to = -1;
  const Vec3* fromPosition = nullptr;
  const Vec3* toPosition = nullptr;
};

// The sectors form one closed fan around `centre` (each `from` once, the
// `to`s chaining through all of them back to the start) whose projection
// along a coordinate axis winds around the centre exactly once, every
// projected triangle turning the same way. The projection is then one-to-one
// on the fan (the sectors tile a star-shaped polygon), so no two of its
// triangles meet beyond the centre and the edges they share: the pair tests
// of the self-intersection test are settled in O(n) instead of O(n^2).
// Exact: signs from the filter, else from orient2dProjected; the winding
// count compares raw coordinates only. False (undecided) otherwise.
// `sectors` is reordered into the fan's order.
inline bool fanProjectsOnce(const Vec3& centre, std::span<FanSector> sectors) {
  const size_t n = sectors.size();
  if (n < 3) return false;
  // Chain the sectors: sector k + 1 starts where sector k ends.
  for (size_t k = 0; k + 1 < n; ++k) {
    size_t next = k + 1;
    while (next < n && sectors[next].from != sectors[k].to) ++next;
    if (next == n) return false;
    std::swap(sectors[k + 1], sectors[next]);
  }
  if (sectors[n - 1].to != sectors[0].from) return false;
  for (size_t k = 1; k < n; ++k) {
    if (sectors[k].from == sectors[0].from) return false;  // came round early: more than one cycle
  }
  Vec3 normal{0, 0, 0};
  for (const FanSector& sector : sectors) {
    const Vec3 &a = *sector.fromPosition, &b = *sector.toPosition;
    const double ux = a[0] - centre[0], uy = a[1] - centre[1], uz = a[2] - centre[2];
    const double wx = b[0] - centre[0], wy = b[1] - centre[1], wz = b[2] - centre[2];
    normal[0] += uy * wz - uz * wy;
    normal[1] += uz * wx - ux * wz;
    normal[2] += ux * wy - uy * wx;
  }
  const int dropped = dominantAxis(normal);
  const int vertical = (dropped + 2) % 3;
  int turn = 0, upward = 0;
  for (const FanSector& sector : sectors) {
    const Vec3 &a = *sector.fromPosition, &b = *sector.toPosition;
    int sign = orient2dProjectedFiltered(centre, a, b, dropped);
    if (sign == 0) sign = orient2dProjected(centre, a, b, dropped);
    if (sign == 0 || (turn != 0 && sign != turn)) return false;
    turn = sign;
    // Counter-clockwise sectors cross the centre's horizontal line upwards
    // only right of the centre (clockwise ones downwards), so these counts
    // are the winding number.
    const bool crosses = turn > 0 ? (a[vertical] < centre[vertical] && b[vertical] >= centre[vertical])
                                  : (b[vertical] < centre[vertical] && a[vertical] >= centre[vertical]);
    upward += crosses;
  }
  return upward == 1;
}

}  // namespace grainmesh
