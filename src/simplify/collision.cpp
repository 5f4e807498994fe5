// Collision tests against the implicit domain (paper section 5.2), by
// rasterising bounding boxes over the cube grid. See collision.hpp.
#include "grainmesh/simplify/collision.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <atomic>
#include <cstdio>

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
// orient3d, the inline filter first.
int orient3dSign(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const int sign = orient3dFiltered(a, b, c, d);
  return sign != 0 ? sign : orient3d(a, b, c, d);
}

bool segmentMeetsTetrahedron(const Vec3& p, const Vec3& q, const Vec3* const* t) {
  // Quick exact rejection: both ends strictly beyond one face.
  static constexpr int kFaces[4][4] = {{1, 2, 3, 0}, {0, 2, 3, 1}, {0, 1, 3, 2}, {0, 1, 2, 3}};
  for (const auto& f : kFaces) {
    const int inside = orient3dSign(*t[f[0]], *t[f[1]], *t[f[2]], *t[f[3]]);
    const int sp = orient3dSign(*t[f[0]], *t[f[1]], *t[f[2]], p);
    if (sp == 0 || sp == inside) continue;
    const int sq = orient3dSign(*t[f[0]], *t[f[1]], *t[f[2]], q);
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

DomainLabels::DomainLabels(const VolumeHeader& header, int64_t knownZBegin, int64_t knownZEnd)
    : header_(header), sourceOrigin_(header.origin) {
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

namespace {

// The header of the voxel box [begin, end) of a volume or domain of `full`'s
// geometry. Throws ConfigError for a box outside it.
VolumeHeader boxHeader(const VolumeHeader& full, const std::array<int64_t, 3>& begin,
                       const std::array<int64_t, 3>& end) {
  const std::array<int64_t, 3> n{full.dims.nx, full.dims.ny, full.dims.nz};
  VolumeHeader header = full;
  header.knownSlices.clear();
  std::array<int64_t, 3> size{};
  for (int a = 0; a < 3; ++a) {
    if (begin[a] < 0 || begin[a] >= end[a] || end[a] > n[a]) {
      throw ConfigError(fmt::format("simplify: voxel box [{}, {}) on axis {} is not within 0..{}", begin[a], end[a], a,
                                    n[a]));
    }
    size[a] = end[a] - begin[a];
    header.origin[a] = full.origin[a] + full.spacing[a] * static_cast<double>(begin[a]);
  }
  header.dims.nx = size[0];
  header.dims.ny = size[1];
  header.dims.nz = size[2];
  return header;
}

}  // namespace

DomainLabels DomainLabels::fromVolumeBox(VolumeReader& volume, const std::array<int64_t, 3>& begin,
                                         const std::array<int64_t, 3>& end) {
  const VolumeHeader& full = volume.header();
  const std::array<int64_t, 3> n{full.dims.nx, full.dims.ny, full.dims.nz};
  const VolumeHeader header = boxHeader(full, begin, end);
  const std::array<int64_t, 3> size{header.dims.nx, header.dims.ny, header.dims.nz};
  DomainLabels domain(header);
  domain.volumeOffset_ = begin;
  domain.sourceOrigin_ = full.origin;
  // A cube needs all eight corners: the box's own voxels, or the void padding
  // where the box reaches the volume's faces.
  for (int a = 0; a < 3; ++a) {
    domain.cubeBegin_[a] = begin[a] == 0 ? -1 : 0;
    domain.cubeEnd_[a] = end[a] == n[a] ? size[a] : size[a] - 1;
  }
  std::vector<int32_t> slice(static_cast<size_t>(full.dims.sliceVoxels()));
  std::vector<int32_t> part(static_cast<size_t>(size[0] * size[1]));
  for (int64_t z = begin[2]; z < end[2]; ++z) {
    volume.readLabels(z, slice);
    for (int64_t y = 0; y < size[1]; ++y) {
      const int32_t* row = slice.data() + (begin[1] + y) * n[0] + begin[0];
      for (int64_t x = 0; x < size[0]; ++x) {
        if (row[x] < kVoidLabel) {
          throw InputError(fmt::format("{}: slice {} has label {} at voxel ({}, {}); simplification needs a fully "
                                       "segmented volume (labels >= -1): interpolate it first",
                                       volume.source(), z, row[x], begin[0] + x, begin[1] + y));
        }
      }
      std::copy_n(row, size[0], part.data() + y * size[0]);
    }
    domain.setSlice(z - begin[2], part);
  }
  return domain;
}

DomainLabels DomainLabels::crop(const std::array<int64_t, 3>& begin, const std::array<int64_t, 3>& end) const {
  const std::array<int64_t, 3> n{header_.dims.nx, header_.dims.ny, header_.dims.nz};
  const VolumeHeader header = boxHeader(header_, begin, end);
  const std::array<int64_t, 3> size{header.dims.nx, header.dims.ny, header.dims.nz};
  DomainLabels domain(header);
  for (int a = 0; a < 3; ++a) domain.volumeOffset_[a] = volumeOffset_[a] + begin[a];
  domain.sourceOrigin_ = sourceOrigin_;
  for (int a = 0; a < 3; ++a) {
    // Inside: the box's own cubes; at a face of this domain: its state there.
    domain.cubeBegin_[a] = std::max(cubeBegin_[a], begin[a] == 0 ? int64_t{-1} : begin[a]) - begin[a];
    domain.cubeEnd_[a] = std::min(cubeEnd_[a], end[a] == n[a] ? n[a] : end[a] - 1) - begin[a];
  }
  for (int64_t z = 0; z < size[2]; ++z) {
    for (int64_t y = 0; y < size[1]; ++y) {
      const int32_t* from = labels_.data() + offset(begin[0], begin[1] + y, begin[2] + z);
      std::copy_n(from, size[0], domain.labels_.data() + domain.offset(0, y, z));
    }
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

namespace {

// Codes of a domain vertex against a triangle: bits certainly set, so a set
// of vertices whose codes share a bit lies strictly beyond one plane and
// misses the triangle. The plane bits come first; the edge-plane bits only
// where the plane alone does not decide (kEdgesKnown).
constexpr uint8_t kAbovePlane = 1, kBelowPlane = 2, kOutsideEdge0 = 4;  // edge e: kOutsideEdge0 << e
constexpr uint8_t kCullBits = 0x1f;
constexpr uint8_t kEdgesKnown = 0x40;
constexpr double kEps = std::numeric_limits<double>::epsilon() / 2;

// The corners of a cube grouped by label: one corner mask (bit k = corner k)
// per label, ascending by lowest corner.
struct CornerClasses {
  uint8_t mask[8];
  int count = 0;
};
CornerClasses cornerClasses(const int32_t labels[8]) {
  CornerClasses classes;
  for (int i = 0; i < 8; ++i) {
    unsigned same = 0;
    for (int j = 0; j < 8; ++j) same |= static_cast<unsigned>(labels[j] == labels[i]) << j;
    // Corner i starts a class when no lower corner has its label.
    if ((same & ((1u << i) - 1)) == 0) classes.mask[classes.count++] = static_cast<uint8_t>(same);
  }
  return classes;
}

// Byte k of kByteMask[m] is 0xff where bit k of m is set.
constexpr std::array<uint64_t, 256> makeByteMasks() {
  std::array<uint64_t, 256> masks{};
  for (unsigned m = 0; m < 256; ++m) {
    for (unsigned k = 0; k < 8; ++k) {
      if (m & (1u << k)) masks[m] |= uint64_t{0xff} << (8 * k);
    }
  }
  return masks;
}
constexpr std::array<uint64_t, 256> kByteMask = makeByteMasks();

// The corners of `mask` share a cull bit: the simplex they span lies
// strictly beyond one plane and misses the triangle.
bool shareCullBit(uint64_t packedCodes, uint8_t mask) {
  uint64_t all = packedCodes | ~kByteMask[mask];
  all &= all >> 32;
  all &= all >> 16;
  all &= all >> 8;
  return (all & kCullBits) != 0;
}

// Every interior element of a cube is spanned by corners of one label: when
// each label's corners share a cull bit, none can meet the triangle.
bool labelGroupsCulled(const CornerClasses& classes, uint64_t packedCodes) {
  for (int c = 0; c < classes.count; ++c) {
    if (!shareCullBit(packedCodes, classes.mask[c])) return false;
  }
  return true;
}

enum class Contact { kDisjoint, kMeets, kUnknown };

// A simplex crossing the triangle's plane (corners strictly on both sides)
// meets it in the convex hull of the points where its edges cross. Edge
// plane e at the crossing x of segment pm (dp > 0 > dm the plane
// determinants) has the sign of D = dp E(m) - dm E(p); D's error is bounded
// from the inputs' bounds. Disjoint when every crossing lies certainly beyond
// one edge plane; meets when one crossing lies certainly inside all three.
Contact crossingContact(const TriangleFilter& filter, const std::array<double, 8>* const* terms, int count) {
  // A corner possibly on the plane is itself a common point of simplex and
  // plane: undecided here.
  for (int i = 0; i < count; ++i) {
    if (!(std::fabs((*terms[i])[0]) > (*terms[i])[1])) return Contact::kUnknown;
  }
  int usable = 0;
  for (int e = 0; e < 3; ++e) usable += filter.insideSign(e) != 0;
  bool allOutside[3] = {true, true, true};
  for (int i = 0; i < count; ++i) {
    const auto& p = *terms[i];
    if (!(p[0] > 0)) continue;  // below
    for (int j = 0; j < count; ++j) {
      const auto& m = *terms[j];
      if (!(m[0] < 0)) continue;  // above
      int inside = 0;
      for (int e = 0; e < 3; ++e) {
        const int wanted = filter.insideSign(e);
        if (wanted == 0) {
          allOutside[e] = false;
          continue;
        }
        const size_t k = static_cast<size_t>(2 + 2 * e);
        const double dp = p[0], bp = p[1], dm = m[0], bm = m[1];
        const double ep = p[k], gp = p[k + 1], em = m[k], gm = m[k + 1];
        const double first = dp * em, second = dm * ep;
        const double d = first - second;
        const double bound = 2 * (bp * std::fabs(em) + gm * std::fabs(dp) + bp * gm + bm * std::fabs(ep) +
                                  gp * std::fabs(dm) + bm * gp) +
                             4 * kEps * (std::fabs(first) + std::fabs(second));
        const int sign = d > bound ? 1 : (-d > bound ? -1 : 0);
        if (sign == wanted) {
          ++inside;
          allOutside[e] = false;
        } else if (sign == 0) {
          allOutside[e] = false;
        }
      }
      if (usable == 3 && inside == 3) return Contact::kMeets;
    }
  }
  for (bool outside : allOutside) {
    if (outside) return Contact::kDisjoint;
  }
  return Contact::kUnknown;
}

// A plane filter's determinant and bound over the vertex grid of a box are
// sums of one term per axis: normal[a] * w and coefficient[a] * |w| with
// w = coordinate - origin[a]. Summed in evaluate's order, they give exactly
// its values, for a few additions per vertex.
struct SeparablePlane {
  const double* det[3];
  const double* bound[3];
  void evaluate(int64_t ix, int64_t iy, int64_t iz, double& d, double& b) const {
    d = det[0][ix] + det[1][iy] + det[2][iz];
    b = PlaneFilter::kBound * (bound[0][ix] + bound[1][iy] + bound[2][iz]);
  }
};

// Fills 2 * (counts[0] + counts[1] + counts[2]) doubles at `out`.
SeparablePlane separablePlane(const PlaneFilter& plane, const double* const coords[3], const int64_t counts[3],
                              double* out) {
  SeparablePlane terms{};
  for (int axis = 0; axis < 3; ++axis) {
    const double origin = plane.origin()[axis], normal = plane.normal()[axis];
    const double coefficient = plane.coefficients()[axis];
    terms.det[axis] = out;
    terms.bound[axis] = out + counts[axis];
    for (int64_t i = 0; i < counts[axis]; ++i) {
      const double w = coords[axis][i] - origin;
      out[i] = normal * w;
      out[counts[axis] + i] = coefficient * std::fabs(w);
    }
    out += 2 * counts[axis];
  }
  return terms;
}

uint8_t edgeCode(const TriangleFilter& filter, const SeparablePlane edgeTerms[3], int64_t ix, int64_t iy, int64_t iz,
                 std::array<double, 8>& terms) {
  uint8_t code = kEdgesKnown;
  for (int e = 0; e < 3; ++e) {
    const int inside = filter.insideSign(e);
    const size_t k = static_cast<size_t>(2 + 2 * e);
    if (inside == 0) {
      terms[k] = 0;
      terms[k + 1] = std::numeric_limits<double>::infinity();
      continue;
    }
    edgeTerms[e].evaluate(ix, iy, iz, terms[k], terms[k + 1]);
    const int s = PlaneFilter::signOf(terms[k], terms[k + 1]);
    if (s != 0 && s != inside) code |= static_cast<uint8_t>(kOutsideEdge0 << e);
  }
  return code;
}

}  // namespace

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
  // The vertex grid of the range: per-axis coordinates, then the separable
  // terms of the triangle's plane and (built when a cube needs them) of its
  // three edge planes.
  const int64_t counts[3] = {range.hi[0] - range.lo[0] + 2, range.hi[1] - range.lo[1] + 2,
                             range.hi[2] - range.lo[2] + 2};
  const int64_t nvx = counts[0], nvy = counts[1];
  const int64_t axisTotal = counts[0] + counts[1] + counts[2];
  if (scratch.axisTerms.size() < static_cast<size_t>(9 * axisTotal)) {
    scratch.axisTerms.resize(static_cast<size_t>(9 * axisTotal));
  }
  double* const axisData = scratch.axisTerms.data();
  double* const coords[3] = {axisData, axisData + counts[0], axisData + counts[0] + counts[1]};
  for (int axis = 0; axis < 3; ++axis) {
    for (int64_t i = 0; i < counts[axis]; ++i) coords[axis][i] = domain.coordinate(axis, range.lo[axis] + i);
  }
  const PlaneFilter plane(a, b, c);
  const SeparablePlane planeTerms = separablePlane(plane, coords, counts, axisData + axisTotal);
  TriangleFilter filter;
  SeparablePlane edgeTerms[3]{};
  bool edgesBuilt = false;
  // Plane codes of every vertex of the range: cheaper in one tight loop than
  // on demand per cube.
  const size_t vertexCount = static_cast<size_t>(counts[0] * counts[1] * counts[2]);
  if (scratch.codes.size() < vertexCount) {
    scratch.codes.resize(vertexCount);
    scratch.terms.resize(vertexCount);
  }
  {
    size_t v = 0;
    for (int64_t iz = 0; iz < counts[2]; ++iz) {
      for (int64_t iy = 0; iy < counts[1]; ++iy) {
        for (int64_t ix = 0; ix < counts[0]; ++ix, ++v) {
          double det, bound;
          planeTerms.evaluate(ix, iy, iz, det, bound);
          scratch.terms[v][0] = det;
          scratch.terms[v][1] = bound;
          scratch.codes[v] = det > bound ? kAbovePlane : (-det > bound ? kBelowPlane : 0);
        }
      }
    }
  }
  const int64_t cornerOffset[8] = {0, 1, nvx, nvx + 1, nvx * nvy, nvx * nvy + 1, nvx * nvy + nvx, nvx * nvy + nvx + 1};
  CollisionCounters& counters = scratch.counters;
  for (int64_t z = range.lo[2]; z <= range.hi[2]; ++z) {
    for (int64_t y = range.lo[1]; y <= range.hi[1]; ++y) {
      for (int64_t x = range.lo[0]; x <= range.hi[0]; ++x) {
        const int64_t ix = x - range.lo[0], iy = y - range.lo[1], iz = z - range.lo[2];
        const int64_t base = (iz * nvy + iy) * nvx + ix;
        uint64_t packed = 0;  // corner k's code in byte k
        for (int k = 0; k < 8; ++k) {
          packed |= uint64_t{scratch.codes[static_cast<size_t>(base + cornerOffset[k])]} << (8 * k);
        }
        // Wholly on one side of the triangle's plane.
        if (shareCullBit(packed, 0xff)) continue;
        int32_t labels[8];
        cubeLabels(domain, x, y, z, labels);
        const CornerClasses classes = cornerClasses(labels);
        if (labelGroupsCulled(classes, packed)) continue;
        // The plane does not decide: add the edge planes.
        if (!edgesBuilt) {
          filter = TriangleFilter(a, b, c);
          for (int e = 0; e < 3; ++e) {
            if (filter.insideSign(e) != 0) {
              edgeTerms[e] = separablePlane(filter.edgePlane(e), coords, counts, axisData + (3 + 2 * e) * axisTotal);
            }
          }
          edgesBuilt = true;
        }
        packed = 0;
        for (int k = 0; k < 8; ++k) {
          const size_t v = static_cast<size_t>(base + cornerOffset[k]);
          uint8_t& stored = scratch.codes[v];
          if (!(stored & kEdgesKnown)) {
            stored |= edgeCode(filter, edgeTerms, ix + (k & 1), iy + ((k >> 1) & 1), iz + ((k >> 2) & 1),
                               scratch.terms[v]);
          }
          packed |= uint64_t{stored} << (8 * k);
        }
        if (shareCullBit(packed, 0xff)) continue;
        ++counters.cubes;
        if (labelGroupsCulled(classes, packed)) continue;
        Vec3 cubeCorners[8];
        for (int k = 0; k < 8; ++k) {
          cubeCorners[k] = {coords[0][ix + (k & 1)], coords[1][iy + ((k >> 1) & 1)], coords[2][iz + ((k >> 2) & 1)]};
        }
        // Interior elements already tested in this cube (corner masks): the
        // five tetrahedra share faces and edges.
        uint8_t testedMasks[20];
        int testedCount = 0;
        const auto& tets = cubeTetrahedra(domain.cubeParity(x, y, z));
        for (const auto& tet : tets) {
          const auto tetMask = static_cast<uint8_t>((1u << tet[0]) | (1u << tet[1]) | (1u << tet[2]) | (1u << tet[3]));
          if (shareCullBit(packed, tetMask)) continue;
          ++counters.tetrahedra;
          // The interior elements of this tetrahedron: one simplex per label,
          // spanned by the corners carrying it.
          for (int group = 0; group < classes.count; ++group) {
            const auto mask = static_cast<uint8_t>(classes.mask[group] & tetMask);
            if (mask == 0 || shareCullBit(packed, mask)) continue;
            bool seen = false;
            for (int t = 0; t < testedCount && !seen; ++t) seen = testedMasks[t] == mask;
            if (seen) continue;
            if (testedCount < 20) testedMasks[testedCount++] = mask;
            int members[4];
            int count = 0;
            for (unsigned bits = mask; bits != 0; bits &= bits - 1) members[count++] = __builtin_ctz(bits);
            const Vec3* points[4];
            const std::array<double, 8>* terms[4];
            for (int m = 0; m < count; ++m) {
              points[m] = &cubeCorners[members[m]];
              terms[m] = &scratch.terms[static_cast<size_t>(base + cornerOffset[members[m]])];
            }
            Vec3 groupLo, groupHi;
            boundingBox(std::span<const Vec3* const>(points, static_cast<size_t>(count)), groupLo, groupHi);
            if (!boxesOverlap(lo, hi, groupLo, groupHi)) continue;
            if (count > 1) {
              const Contact contact = crossingContact(filter, terms, count);
              if (contact == Contact::kMeets) return true;
              if (contact == Contact::kDisjoint) continue;
            }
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
        bool cornersKnown = false;  // only needed where a tetrahedron has fewer than three labels
        for (const auto& tet : cubeTetrahedra(domain.cubeParity(x, y, z))) {
          int distinct = 1;
          for (int i = 1; i < 4; ++i) {
            bool seen = false;
            for (int j = 0; j < i; ++j) seen = seen || labels[tet[j]] == labels[tet[i]];
            distinct += !seen;
          }
          if (distinct >= 3) continue;
          if (!cornersKnown) {
            for (int k = 0; k < 8; ++k) {
              const auto o = cubeCornerOffset(k);
              corners[k] = domain.vertexPosition(x + o[0], y + o[1], z + o[2]);
            }
            cornersKnown = true;
          }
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
  // The orientation (often exact arithmetic: swept tetrahedra are thin) and
  // the face filters are built at the first candidate point; most boxes hold
  // none. orient3d with p in place of corner f is a plane side of p: the
  // face opposite f, with the sign of the argument permutation.
  int orientation = 0;
  PlaneFilter faces[4];
  bool facesBuilt = false;
  constexpr int faceSign[4] = {-1, 1, -1, 1};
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
        if (!facesBuilt) {
          orientation = orient3d(p0, p1, p2, p3);
          faces[0] = PlaneFilter(p1, p2, p3);
          faces[1] = PlaneFilter(p0, p2, p3);
          faces[2] = PlaneFilter(p0, p1, p3);
          faces[3] = PlaneFilter(p0, p1, p2);
          facesBuilt = true;
        }
        if (orientation == 0) {
          if (locatePointInTetrahedron(point, p0, p1, p2, p3) != TetrahedronLocation::kOutside) return true;
          continue;
        }
        // Inside or on the boundary iff no barycentric sign opposes the
        // orientation; filtered per face, exact where the filter is unsure.
        bool outside = false;
        for (int f = 0; f < 4 && !outside; ++f) {
          int sign = faceSign[f] * faces[f].side(point);
          if (sign == 0) {
            switch (f) {
              case 0: sign = orient3d(point, p1, p2, p3); break;
              case 1: sign = orient3d(p0, point, p2, p3); break;
              case 2: sign = orient3d(p0, p1, point, p3); break;
              default: sign = orient3d(p0, p1, p2, point); break;
            }
          }
          outside = sign == -orientation;
        }
        if (outside) continue;
        return true;
      }
    }
  }
  return false;
}

}  // namespace grainmesh
