// Collision tests against the implicit domain (paper section 5.2), by
// rasterising bounding boxes over the cube grid. See collision.hpp.
#include "grainmesh/simplify/collision.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/tet_domain.hpp"
#include "grainmesh/mesh/predicates.hpp"
#include "grainmesh/simplify/filters.hpp"

namespace grainmesh {
namespace {

struct CubeRange {
  std::array<int64_t, 3> lo{}, hi{};  // inclusive cube min corners
};

// Cubes whose closure may meet the box [boxMin, boxMax]; false when that
// reaches beyond the loaded domain.
bool cubesOfBox(const DomainLabels& domain, const Vec3& boxMin, const Vec3& boxMax, CubeRange& range) {
  const VolumeHeader& header = domain.header();
  constexpr double kMargin = 1e-6;
  for (int axis = 0; axis < 3; ++axis) {
    const int64_t begin = domain.cubeBegin()[axis], end = domain.cubeEnd()[axis];
    // Exact containment in the loaded vertex box first (world coordinates
    // compared as computed for the domain vertices).
    if (!(boxMin[axis] >= domain.coordinate(axis, begin) && boxMax[axis] <= domain.coordinate(axis, end))) {
      return false;
    }
    const double low = (boxMin[axis] - header.origin[axis]) / header.spacing[axis];
    const double high = (boxMax[axis] - header.origin[axis]) / header.spacing[axis];
    // Cube c spans [c, c + 1] in index units; take one more where rounding
    // could matter.
    const double lowFloor = std::floor(low);
    int64_t first = static_cast<int64_t>(lowFloor);
    if (low - lowFloor < kMargin) --first;
    const double highFloor = std::floor(high);
    int64_t last = static_cast<int64_t>(highFloor);
    if (high - highFloor > 1 - kMargin) ++last;
    first = std::max(first, begin);
    last = std::min(last, end - 1);
    if (first > last) return false;
    range.lo[axis] = first;
    range.hi[axis] = last;
  }
  return true;
}

void boundingBox(std::span<const Vec3* const> points, Vec3& lo, Vec3& hi) {
  lo = *points[0];
  hi = *points[0];
  for (const Vec3* p : points.subspan(1)) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], (*p)[a]);
      hi[a] = std::max(hi[a], (*p)[a]);
    }
  }
}

// Labels of the eight corners of the cube with min corner (x, y, z).
inline void cubeLabels(const DomainLabels& domain, int64_t x, int64_t y, int64_t z, int32_t labels[8]) {
  const int32_t* base = domain.data() + domain.offset(x, y, z);
  const int64_t sy = domain.strideY(), sz = domain.strideZ();
  labels[0] = base[0];
  labels[1] = base[1];
  labels[2] = base[sy];
  labels[3] = base[sy + 1];
  labels[4] = base[sz];
  labels[5] = base[sz + 1];
  labels[6] = base[sz + sy];
  labels[7] = base[sz + sy + 1];
}

// Exact: the closed triangle (a, b, c) meets the closed simplex spanned by
// the `count` points (a vertex, edge, face or tetrahedron of the domain).
bool triangleMeetsSimplex(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3* const* s, int count) {
  switch (count) {
    case 1:
      return classifySegmentTriangle(*s[0], *s[0], a, b, c) != SegmentTriangleContact::kDisjoint;
    case 2:
      return segmentIntersectsTriangle(*s[0], *s[1], a, b, c);
    case 3:
      return trianglesIntersect(a, b, c, *s[0], *s[1], *s[2]);
    default: {
      for (const Vec3* p : {&a, &b, &c}) {
        if (locatePointInTetrahedron(*p, *s[0], *s[1], *s[2], *s[3]) != TetrahedronLocation::kOutside) return true;
      }
      static constexpr int kFaces[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
      for (const auto& f : kFaces) {
        if (trianglesIntersect(a, b, c, *s[f[0]], *s[f[1]], *s[f[2]])) return true;
      }
      return false;
    }
  }
}

// Exact: the closed segment [p, q] meets the closed tetrahedron t.
bool segmentMeetsTetrahedron(const Vec3& p, const Vec3& q, const Vec3* const* t) {
  // Quick exact rejection: both ends strictly beyond one face.
  static constexpr int kFaces[4][4] = {{1, 2, 3, 0}, {0, 2, 3, 1}, {0, 1, 3, 2}, {0, 1, 2, 3}};
  for (const auto& f : kFaces) {
    const int inside = orient3d(*t[f[0]], *t[f[1]], *t[f[2]], *t[f[3]]);
    const int sp = orient3d(*t[f[0]], *t[f[1]], *t[f[2]], p);
    if (sp == 0 || sp == inside) continue;
    const int sq = orient3d(*t[f[0]], *t[f[1]], *t[f[2]], q);
    if (sq != 0 && sq != inside) return false;
  }
  if (locatePointInTetrahedron(p, *t[0], *t[1], *t[2], *t[3]) != TetrahedronLocation::kOutside) return true;
  if (locatePointInTetrahedron(q, *t[0], *t[1], *t[2], *t[3]) != TetrahedronLocation::kOutside) return true;
  for (const auto& f : kFaces) {
    if (segmentIntersectsTriangle(p, q, *t[f[0]], *t[f[1]], *t[f[2]])) return true;
  }
  return false;
}

bool boxesOverlap(const Vec3& lo0, const Vec3& hi0, const Vec3& lo1, const Vec3& hi1) {
  for (int a = 0; a < 3; ++a) {
    if (hi0[a] < lo1[a] || hi1[a] < lo0[a]) return false;
  }
  return true;
}

}  // namespace

DomainLabels::DomainLabels(const VolumeHeader& header, int64_t knownZBegin, int64_t knownZEnd) : header_(header) {
  const Dims& d = header.dims;
  if (d.nx <= 0 || d.ny <= 0 || d.nz <= 0) {
    throw ConfigError(fmt::format("simplify: empty domain {} x {} x {}", d.nx, d.ny, d.nz));
  }
  if (knownZEnd < 0) knownZEnd = d.nz;
  if (knownZBegin < 0 || knownZBegin >= knownZEnd || knownZEnd > d.nz) {
    throw ConfigError(fmt::format("simplify: known slice range [{}, {}) is not within 0..{}", knownZBegin, knownZEnd,
                                  d.nz));
  }
  strideY_ = d.nx + 2;
  strideZ_ = strideY_ * (d.ny + 2);
  labels_.assign(static_cast<size_t>(strideZ_ * (d.nz + 2)), kVoidLabel);
  cubeBegin_ = {-1, -1, knownZBegin == 0 ? int64_t{-1} : knownZBegin};
  // Vertex slices known: [zLow, zHigh); a cube needs both of its slices.
  const int64_t zHigh = knownZEnd == d.nz ? d.nz + 1 : knownZEnd;
  cubeEnd_ = {d.nx, d.ny, zHigh - 1};
}

DomainLabels DomainLabels::fromVolume(VolumeReader& volume) {
  const VolumeHeader& header = volume.header();
  DomainLabels domain(header);
  std::vector<int32_t> slice(static_cast<size_t>(header.dims.sliceVoxels()));
  for (int64_t z = 0; z < header.dims.nz; ++z) {
    volume.readLabels(z, slice);
    for (size_t i = 0; i < slice.size(); ++i) {
      if (slice[i] < kVoidLabel) {
        throw InputError(fmt::format("{}: slice {} has label {} at voxel ({}, {}); simplification needs a fully "
                                     "segmented volume (labels >= -1): interpolate it first",
                                     volume.source(), z, slice[i], static_cast<int64_t>(i) % header.dims.nx,
                                     static_cast<int64_t>(i) / header.dims.nx));
      }
    }
    domain.setSlice(z, slice);
  }
  return domain;
}

void DomainLabels::setSlice(int64_t z, std::span<const int32_t> labels) {
  const Dims& d = header_.dims;
  if (z < 0 || z >= d.nz || static_cast<int64_t>(labels.size()) != d.sliceVoxels()) {
    throw ConfigError(fmt::format("simplify: slice {} with {} labels does not fit a {} x {} x {} domain", z,
                                  labels.size(), d.nx, d.ny, d.nz));
  }
  for (int64_t y = 0; y < d.ny; ++y) {
    std::copy_n(labels.data() + y * d.nx, d.nx, labels_.data() + offset(0, y, z));
  }
}

bool insideDomainBox(const DomainLabels& domain, const Vec3& p) {
  for (int a = 0; a < 3; ++a) {
    if (!(p[a] >= domain.coordinate(a, domain.cubeBegin()[a]) && p[a] <= domain.coordinate(a, domain.cubeEnd()[a]))) {
      return false;
    }
  }
  return true;
}

bool triangleMeetsInteriorElement(const DomainLabels& domain, const Vec3& a, const Vec3& b, const Vec3& c,
                                  CollisionScratch& scratch) {
  const Vec3* corners[3] = {&a, &b, &c};
  Vec3 lo, hi;
  boundingBox(corners, lo, hi);
  CubeRange range;
  if (!cubesOfBox(domain, lo, hi, range)) {
    ++scratch.counters.refusedOutside;
    return true;
  }
  const TriangleFilter filter(a, b, c);
  // Sides of the domain vertices of the range against the triangle's plane,
  // computed when a cube needs them (kUnknownSide until then).
  constexpr int8_t kUnknownSide = 2;
  const int64_t nvx = range.hi[0] - range.lo[0] + 2, nvy = range.hi[1] - range.lo[1] + 2,
                nvz = range.hi[2] - range.lo[2] + 2;
  scratch.sides.assign(static_cast<size_t>(nvx * nvy * nvz), kUnknownSide);
  scratch.points.resize(static_cast<size_t>(nvx * nvy * nvz));
  const int64_t cornerOffset[8] = {0, 1, nvx, nvx + 1, nvx * nvy, nvx * nvy + 1, nvx * nvy + nvx, nvx * nvy + nvx + 1};
  const auto& spacing = domain.header().spacing;
  const Vec3 half{spacing[0] / 2, spacing[1] / 2, spacing[2] / 2};
  CollisionCounters& counters = scratch.counters;
  for (int64_t z = range.lo[2]; z <= range.hi[2]; ++z) {
    for (int64_t y = range.lo[1]; y <= range.hi[1]; ++y) {
      for (int64_t x = range.lo[0]; x <= range.hi[0]; ++x) {
        // Cull cubes wholly on one side of the triangle's plane or beyond
        // one of its edges before touching their corners.
        const Vec3 centre{domain.coordinate(0, x) + half[0], domain.coordinate(1, y) + half[1],
                          domain.coordinate(2, z) + half[2]};
        if (filter.boxSide(centre, half) != 0 || filter.boxOutside(centre, half)) continue;
        const int64_t base = ((z - range.lo[2]) * nvy + (y - range.lo[1])) * nvx + (x - range.lo[0]);
        int8_t side[8];
        int positive = 0, negative = 0;
        for (int k = 0; k < 8; ++k) {
          const size_t v = static_cast<size_t>(base + cornerOffset[k]);
          if (scratch.sides[v] == kUnknownSide) {
            const auto o = cubeCornerOffset(k);
            scratch.points[v] = domain.vertexPosition(x + o[0], y + o[1], z + o[2]);
            scratch.sides[v] = static_cast<int8_t>(filter.side(scratch.points[v]));
          }
          side[k] = scratch.sides[v];
          positive += side[k] > 0;
          negative += side[k] < 0;
        }
        if (positive == 8 || negative == 8) continue;
        ++counters.cubes;
        int32_t labels[8];
        cubeLabels(domain, x, y, z, labels);
        const auto& tets = cubeTetrahedra(cubeParity(x, y, z));
        for (const auto& tet : tets) {
          int tetPositive = 0, tetNegative = 0;
          for (int corner : tet) {
            tetPositive += side[corner] > 0;
            tetNegative += side[corner] < 0;
          }
          if (tetPositive == 4 || tetNegative == 4) continue;
          ++counters.tetrahedra;
          // The interior elements of this tetrahedron: one simplex per label,
          // spanned by the corners carrying it.
          bool done[4] = {false, false, false, false};
          for (int i = 0; i < 4; ++i) {
            if (done[i]) continue;
            int members[4];
            int count = 0;
            for (int j = i; j < 4; ++j) {
              if (!done[j] && labels[tet[j]] == labels[tet[i]]) {
                done[j] = true;
                members[count++] = tet[j];
              }
            }
            int groupPositive = 0, groupNegative = 0;
            const Vec3* points[4];
            Vec3 groupLo, groupHi;
            for (int m = 0; m < count; ++m) {
              const size_t v = static_cast<size_t>(base + cornerOffset[members[m]]);
              groupPositive += scratch.sides[v] > 0;
              groupNegative += scratch.sides[v] < 0;
              points[m] = &scratch.points[v];
            }
            if (groupPositive == count || groupNegative == count) continue;
            boundingBox(std::span<const Vec3* const>(points, static_cast<size_t>(count)), groupLo, groupHi);
            if (!boxesOverlap(lo, hi, groupLo, groupHi)) continue;
            bool separated = false;
            for (int e = 0; e < 3 && !separated; ++e) {
              int outside = 0;
              for (int m = 0; m < count; ++m) outside += filter.outside(e, *points[m]);
              separated = outside == count;
            }
            if (separated) continue;
            ++counters.exactTests;
            if (triangleMeetsSimplex(a, b, c, points, count)) return true;
          }
        }
      }
    }
  }
  return false;
}

bool segmentLeavesEdgeTetrahedra(const DomainLabels& domain, const Vec3& p, const Vec3& q,
                                 CollisionScratch& scratch) {
  const Vec3* ends[2] = {&p, &q};
  Vec3 lo, hi;
  boundingBox(ends, lo, hi);
  CubeRange range;
  if (!cubesOfBox(domain, lo, hi, range)) {
    ++scratch.counters.refusedOutside;
    return true;
  }
  CollisionCounters& counters = scratch.counters;
  for (int64_t z = range.lo[2]; z <= range.hi[2]; ++z) {
    for (int64_t y = range.lo[1]; y <= range.hi[1]; ++y) {
      for (int64_t x = range.lo[0]; x <= range.hi[0]; ++x) {
        ++counters.cubes;
        int32_t labels[8];
        cubeLabels(domain, x, y, z, labels);
        Vec3 corners[8];
        for (int k = 0; k < 8; ++k) {
          const auto o = cubeCornerOffset(k);
          corners[k] = domain.vertexPosition(x + o[0], y + o[1], z + o[2]);
        }
        for (const auto& tet : cubeTetrahedra(cubeParity(x, y, z))) {
          int distinct = 1;
          for (int i = 1; i < 4; ++i) {
            bool seen = false;
            for (int j = 0; j < i; ++j) seen = seen || labels[tet[j]] == labels[tet[i]];
            distinct += !seen;
          }
          if (distinct >= 3) continue;
          const Vec3* points[4] = {&corners[tet[0]], &corners[tet[1]], &corners[tet[2]], &corners[tet[3]]};
          Vec3 tetLo, tetHi;
          boundingBox(points, tetLo, tetHi);
          if (!boxesOverlap(lo, hi, tetLo, tetHi)) continue;
          ++counters.tetrahedra;
          ++counters.exactTests;
          if (segmentMeetsTetrahedron(p, q, points)) return true;
        }
      }
    }
  }
  return false;
}

bool tetrahedronContainsDomainVertex(const DomainLabels& domain, const Vec3& p0, const Vec3& p1, const Vec3& p2,
                                     const Vec3& p3, CollisionScratch& scratch) {
  const Vec3* corners[4] = {&p0, &p1, &p2, &p3};
  Vec3 lo, hi;
  boundingBox(corners, lo, hi);
  const VolumeHeader& header = domain.header();
  std::array<int64_t, 3> first{}, last{};
  for (int axis = 0; axis < 3; ++axis) {
    const double low = (lo[axis] - header.origin[axis]) / header.spacing[axis];
    const double high = (hi[axis] - header.origin[axis]) / header.spacing[axis];
    if (!std::isfinite(low) || !std::isfinite(high)) return true;
    // Candidates with a margin; the exact box test below decides.
    first[axis] = static_cast<int64_t>(std::floor(low));
    last[axis] = static_cast<int64_t>(std::ceil(high));
    if (first[axis] < domain.cubeBegin()[axis] || last[axis] > domain.cubeEnd()[axis]) {
      // Beyond the loaded vertices only if the box really reaches there.
      if (lo[axis] < domain.coordinate(axis, domain.cubeBegin()[axis]) ||
          hi[axis] > domain.coordinate(axis, domain.cubeEnd()[axis])) {
        ++scratch.counters.refusedOutside;
        return true;
      }
      first[axis] = std::max(first[axis], domain.cubeBegin()[axis]);
      last[axis] = std::min(last[axis], domain.cubeEnd()[axis]);
    }
  }
  const int orientation = orient3d(p0, p1, p2, p3);
  for (int64_t z = first[2]; z <= last[2]; ++z) {
    const double pz = domain.coordinate(2, z);
    if (pz < lo[2] || pz > hi[2]) continue;
    for (int64_t y = first[1]; y <= last[1]; ++y) {
      const double py = domain.coordinate(1, y);
      if (py < lo[1] || py > hi[1]) continue;
      for (int64_t x = first[0]; x <= last[0]; ++x) {
        const double px = domain.coordinate(0, x);
        if (px < lo[0] || px > hi[0]) continue;
        const Vec3 point{px, py, pz};
        ++scratch.counters.exactTests;
        if (orientation == 0) {
          if (locatePointInTetrahedron(point, p0, p1, p2, p3) != TetrahedronLocation::kOutside) return true;
          continue;
        }
        // Inside or on the boundary iff no barycentric sign opposes the orientation.
        if (orient3d(point, p1, p2, p3) == -orientation) continue;
        if (orient3d(p0, point, p2, p3) == -orientation) continue;
        if (orient3d(p0, p1, point, p3) == -orientation) continue;
        if (orient3d(p0, p1, p2, point) == -orientation) continue;
        return true;
      }
    }
  }
  return false;
}

}  // namespace grainmesh
