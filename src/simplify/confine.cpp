#include "grainmesh/simplify/confine.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "grainmesh/extract/tet_domain.hpp"
#include "grainmesh/mesh/predicates.hpp"
#include "grainmesh/simplify/filters.hpp"

namespace grainmesh {

namespace {

bool meetsTetrahedron(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3 (&t)[4]) {
  for (const Vec3* p : {&a, &b, &c}) {
    if (locatePointInTetrahedron(*p, t[0], t[1], t[2], t[3]) != TetrahedronLocation::kOutside) return true;
  }
  static constexpr int kFaces[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
  for (const auto& f : kFaces) {
    if (trianglesIntersect(a, b, c, t[f[0]], t[f[1]], t[f[2]])) return true;
  }
  return false;
}

// Some plane certainly separates the triangle from the tetrahedron strictly:
// the triangle's own plane, a face plane of the tetrahedron, or the plane
// through a triangle edge perpendicular to the triangle. Certain signs only
// (filters.hpp), so a "true" is a proof of disjointness; the caller falls
// back to the exact test otherwise.
bool certainlyApart(const TriangleFilter& triangle, const Vec3 (&corners)[3], const Vec3 (&t)[4]) {
  int first = triangle.side(t[0]);
  if (first != 0) {
    bool allSame = true;
    for (int i = 1; i < 4 && allSame; ++i) allSame = triangle.side(t[i]) == first;
    if (allSame) return true;
  }
  static constexpr int kFaces[4][4] = {{1, 2, 3, 0}, {0, 2, 3, 1}, {0, 1, 3, 2}, {0, 1, 2, 3}};
  for (const auto& f : kFaces) {
    const PlaneFilter face(t[f[0]], t[f[1]], t[f[2]]);
    const int inside = face.side(t[f[3]]);
    if (inside == 0) continue;
    bool allOutside = true;
    for (int i = 0; i < 3 && allOutside; ++i) allOutside = face.side(corners[i]) == -inside;
    if (allOutside) return true;
  }
  for (int e = 0; e < 3; ++e) {
    bool allOutside = true;
    for (int i = 0; i < 4 && allOutside; ++i) allOutside = triangle.outside(e, t[i]);
    if (allOutside) return true;
  }
  return false;
}

// The cubes whose closed boxes may meet the box [lo, hi]: cube k spans
// [k, k + 1] in index units, widened by a margin so rounding can only add
// cubes. False when they reach beyond the loaded domain (or a coordinate is
// not finite).
bool cubeRangeOfBox(const DomainLabels& domain, const Vec3& lo, const Vec3& hi, std::array<int64_t, 3>& first,
                    std::array<int64_t, 3>& last) {
  const VolumeHeader& header = domain.header();
  for (int axis = 0; axis < 3; ++axis) {
    const double low = (lo[axis] - header.origin[axis]) / header.spacing[axis];
    const double high = (hi[axis] - header.origin[axis]) / header.spacing[axis];
    if (!std::isfinite(low) || !std::isfinite(high)) return false;
    first[axis] = static_cast<int64_t>(std::floor(low - 1e-6));
    last[axis] = static_cast<int64_t>(std::floor(high + 1e-6));
    if (first[axis] < domain.cubeBegin()[axis] || last[axis] > domain.cubeEnd()[axis] - 1) return false;
  }
  return true;
}

// True at the first tetrahedron of the cubes [first, last] with a corner
// label outside `allowed` for which meets(corners) is true.
template <class Meets>
bool anyForeignTetrahedron(const DomainLabels& domain, const std::array<int64_t, 3>& first,
                           const std::array<int64_t, 3>& last, const std::array<int32_t, 2>& allowed, Meets&& meets) {
  for (int64_t z = first[2]; z <= last[2]; ++z) {
    for (int64_t y = first[1]; y <= last[1]; ++y) {
      for (int64_t x = first[0]; x <= last[0]; ++x) {
        int32_t labels[8];
        bool foreign = false;
        for (int k = 0; k < 8; ++k) {
          const auto o = cubeCornerOffset(k);
          labels[k] = domain.label(x + o[0], y + o[1], z + o[2]);
          foreign |= labels[k] != allowed[0] && labels[k] != allowed[1];
        }
        if (!foreign) continue;
        for (const auto& tet : cubeTetrahedra(domain.cubeParity(x, y, z))) {
          bool tetForeign = false;
          for (int corner : tet) tetForeign |= labels[corner] != allowed[0] && labels[corner] != allowed[1];
          if (!tetForeign) continue;
          Vec3 points[4];
          for (int i = 0; i < 4; ++i) {
            const auto o = cubeCornerOffset(tet[i]);
            points[i] = domain.vertexPosition(x + o[0], y + o[1], z + o[2]);
          }
          if (meets(points)) return true;
        }
      }
    }
  }
  return false;
}

}  // namespace

bool triangleMeetsForeignTetrahedron(const DomainLabels& domain, const Vec3& a, const Vec3& b, const Vec3& c,
                                     const std::array<int32_t, 2>& allowed) {
  Vec3 lo{}, hi{};
  for (int axis = 0; axis < 3; ++axis) {
    lo[axis] = std::min({a[axis], b[axis], c[axis]});
    hi[axis] = std::max({a[axis], b[axis], c[axis]});
  }
  std::array<int64_t, 3> first{}, last{};
  if (!cubeRangeOfBox(domain, lo, hi, first, last)) return true;
  const Vec3 corners[3] = {a, b, c};
  std::optional<TriangleFilter> filter;  // built at the first tetrahedron that needs it
  return anyForeignTetrahedron(domain, first, last, allowed, [&](const Vec3 (&points)[4]) {
    // Bounding boxes apart on an axis: certainly disjoint (the corner
    // coordinates are exact grid values, the comparison exact).
    for (int axis = 0; axis < 3; ++axis) {
      double tlo = points[0][axis], thi = points[0][axis];
      for (int i = 1; i < 4; ++i) {
        tlo = std::min(tlo, points[i][axis]);
        thi = std::max(thi, points[i][axis]);
      }
      if (thi < lo[axis] || tlo > hi[axis]) return false;
    }
    if (!filter) filter.emplace(a, b, c);
    if (certainlyApart(*filter, corners, points)) return false;
    return meetsTetrahedron(a, b, c, points);
  });
}

bool pointInForeignTetrahedron(const DomainLabels& domain, const Vec3& p, const std::array<int32_t, 2>& allowed) {
  std::array<int64_t, 3> first{}, last{};
  if (!cubeRangeOfBox(domain, p, p, first, last)) return true;
  return anyForeignTetrahedron(domain, first, last, allowed, [&](const Vec3 (&points)[4]) {
    return locatePointInTetrahedron(p, points[0], points[1], points[2], points[3]) != TetrahedronLocation::kOutside;
  });
}

}  // namespace grainmesh
