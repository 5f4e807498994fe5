// Separation check by exact ray casting through the triangle grid.
#include "grainmesh/verify/separation.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>

#include "grainmesh/errors.hpp"
#include "grainmesh/mesh/predicates.hpp"
#include "verify/fast_predicates.hpp"

namespace grainmesh {
namespace {

// Fixed, generic ray directions (no simple rational ratios, so rays from grid
// points do not run along mesh edges or through grid-aligned vertices).
constexpr std::array<Vec3, 16> kRayDirections{{
    {0.8628410, 0.4137219, 0.2903366},  {-0.3271593, 0.8812407, 0.3412151},
    {0.2519873, -0.3687271, 0.8947317}, {-0.7211093, -0.5153271, 0.4639113},
    {0.5347119, -0.7919613, -0.2951707}, {-0.1893367, 0.2711097, -0.9437991},
    {0.6643201, 0.5851393, -0.4651517}, {-0.9103313, 0.1317789, -0.3923411},
    {0.3319731, 0.9313711, -0.1493563}, {0.1071739, -0.9617071, 0.2520337},
    {-0.4927163, -0.2263517, -0.8403119}, {0.7712903, -0.1873321, 0.6083931},
    {-0.2380713, 0.6097371, 0.7560919}, {0.9531377, -0.2877413, -0.0931713},
    {-0.6129371, -0.7707113, -0.1739171}, {0.4467301, 0.3297119, 0.8317633},
}};

enum class RayOutcome { kSeen, kOnSurface, kDegenerate };

struct Hit {
  int32_t triangle;
  double tLow, tHigh;
  int side;  // +1: the start point is in front of the triangle (label1 side)
};

// Per-thread scratch: hits of the current ray and a mailbox so a triangle
// listed in several cells is tested once per ray.
struct RayScratch {
  std::vector<Hit> hits;
  std::vector<uint32_t> testedStamp;
  uint32_t stamp = 0;
  int64_t triangleTests = 0;
};

inline int exactSign(const DeterminantEstimate& estimate, const Vec3& a, const Vec3& b, const Vec3& c,
                     const Vec3& d) {
  if (estimate.value > estimate.errorBound) return 1;
  if (-estimate.value > estimate.errorBound) return -1;
  return orient3d(a, b, c, d);
}

class RayCaster {
 public:
  RayCaster(const SurfaceMesh& mesh, const TriangleGrid& grid) : mesh_(mesh), grid_(grid) {
    const auto signs = verify_detail::ExactSigns::forMesh(mesh);
    degenerate_.resize(mesh.triangles.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, mesh.triangles.size(), 8192), [&](const auto& range) {
      for (size_t t = range.begin(); t < range.end(); ++t) {
        const auto& v = mesh.triangles[t];
        degenerate_[t] = v[0] == v[1] || v[1] == v[2] || v[0] == v[2] ||
                         signs.isDegenerateTriangleFast(mesh.vertices[v[0]], mesh.vertices[v[1]],
                                                                 mesh.vertices[v[2]]);
      }
    });
    double diagonal = 0;
    for (int k = 0; k < 3; ++k) {
      const double extent = static_cast<double>(grid.cells()[k]) * grid.cellSize()[k];
      diagonal += extent * extent;
    }
    // A power of two, so p + direction * length is exact for p = 0 (tests
    // rely on it to aim rays exactly at vertices).
    rayLength_ = std::exp2(std::ceil(std::log2(4.0 * std::sqrt(diagonal) + 1.0)));
    const double largestCell = std::max({grid.cellSize()[0], grid.cellSize()[1], grid.cellSize()[2]});
    initialLength_ = rayLength_;
    while (initialLength_ / 8 >= 4 * largestCell) initialLength_ /= 8;
  }

  const std::vector<uint8_t>& degenerate() const { return degenerate_; }

  // The label seen from p, trying directions until one is not degenerate.
  int32_t labelSeen(const Vec3& p, int maxDirections, RayScratch& scratch, int& retries, int32_t& triangle) const {
    retries = 0;
    const int directions = std::clamp(maxDirections, 1, static_cast<int>(kRayDirections.size()));
    for (int attempt = 0; attempt < directions; ++attempt) {
      int32_t label = 0;
      const RayOutcome outcome = cast(p, kRayDirections[attempt], scratch, label, triangle);
      if (outcome == RayOutcome::kSeen) return label;
      if (outcome == RayOutcome::kOnSurface) return kSeenOnSurface;
      ++retries;
    }
    triangle = -1;
    return kSeenUnresolved;
  }

 private:
  // Casts segments of growing length along `direction` until one meets a
  // triangle or leaves the grid: short segments cross few triangle planes,
  // so most triangles are rejected by the cheap plane test.
  RayOutcome cast(const Vec3& p, const Vec3& direction, RayScratch& scratch, int32_t& label,
                  int32_t& triangle) const {
    for (double length = initialLength_;; length *= 8) {
      const double segment = std::min(length, rayLength_);
      bool needLonger = false;
      const RayOutcome outcome = castSegment(p, direction, segment, scratch, label, triangle, needLonger);
      if (!needLonger) return outcome;
      if (segment >= rayLength_) {
        // Cannot happen (the full length leaves the grid), but if it did the
        // ray met nothing: it sees the void.
        label = kVoidLabel;
        triangle = -1;
        return RayOutcome::kSeen;
      }
    }
  }

  RayOutcome castSegment(const Vec3& p, const Vec3& direction, double length, RayScratch& scratch, int32_t& label,
                         int32_t& triangle, bool& needLonger) const {
    needLonger = false;
    if (scratch.testedStamp.size() != mesh_.triangles.size()) {
      scratch.testedStamp.assign(mesh_.triangles.size(), 0);
      scratch.stamp = 0;
    }
    if (++scratch.stamp == 0) {
      std::fill(scratch.testedStamp.begin(), scratch.testedStamp.end(), 0);
      scratch.stamp = 1;
    }
    scratch.hits.clear();
    // The ray is the exact segment from p to q; its parameter t runs from 0
    // at p to 1 at q.
    Vec3 q, d;
    for (int k = 0; k < 3; ++k) {
      q[k] = p[k] + direction[k] * length;
      d[k] = q[k] - p[k];
    }
    // 3-D DDA through the cells, jumping over empty blocks of cells.
    std::array<int64_t, 3> cell{}, step{};
    std::array<double, 3> tMax{}, tDelta{};
    double margin = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
      const double h = grid_.cellSize()[k];
      if (d[k] > 0) {
        step[k] = 1;
        tDelta[k] = h / d[k];
      } else if (d[k] < 0) {
        step[k] = -1;
        tDelta[k] = -h / d[k];
      } else {
        step[k] = 0;
        tDelta[k] = std::numeric_limits<double>::infinity();
      }
      margin = std::min(margin, 1e-6 * tDelta[k]);
    }
    // Sets cell and tMax for the point at parameter t (cell coordinates
    // `forced` override the computed ones on the axes given).
    auto locate = [&](double t, int forcedAxis, int64_t forcedCell) {
      for (int k = 0; k < 3; ++k) {
        cell[k] = k == forcedAxis ? forcedCell : grid_.cellCoordinate(p[k] + t * d[k], k);
        const double h = grid_.cellSize()[k];
        const double low = grid_.origin()[k] + static_cast<double>(cell[k]) * h;
        if (step[k] > 0) {
          tMax[k] = (low + h - p[k]) / d[k];
        } else if (step[k] < 0) {
          tMax[k] = (low - p[k]) / d[k];
        } else {
          tMax[k] = std::numeric_limits<double>::infinity();
        }
      }
    };
    locate(0.0, -1, 0);
    constexpr int64_t B = TriangleGrid::kBlockCells;
    while (true) {
      if (scratch.hits.empty() && grid_.blockIsEmpty(cell[0] / B, cell[1] / B, cell[2] / B)) {
        // Leave the block through the nearest of its exit faces. Rounding of
        // the new position is covered by the cells' padding.
        int axis = 0;
        double tBlock = std::numeric_limits<double>::infinity();
        for (int k = 0; k < 3; ++k) {
          if (step[k] == 0) continue;
          const int64_t boundary = (cell[k] / B + (step[k] > 0 ? 1 : 0)) * B;
          const double world = grid_.origin()[k] + static_cast<double>(boundary) * grid_.cellSize()[k];
          const double t = (world - p[k]) / d[k];
          if (t < tBlock) {
            tBlock = t;
            axis = k;
          }
        }
        const int64_t next = (cell[axis] / B + (step[axis] > 0 ? 1 : 0)) * B - (step[axis] > 0 ? 0 : 1);
        if (next < 0 || next >= grid_.cells()[axis]) break;
        if (tBlock >= 1.0) {
          needLonger = true;
          return RayOutcome::kSeen;
        }
        locate(tBlock, axis, next);
        continue;
      }
      const int64_t index = grid_.cellIndex(cell[0], cell[1], cell[2]);
      for (int32_t t : grid_.trianglesInCell(index)) {
        if (scratch.testedStamp[t] == scratch.stamp) continue;
        scratch.testedStamp[t] = scratch.stamp;
        if (degenerate_[t]) continue;
        ++scratch.triangleTests;
        const RayOutcome outcome = testTriangle(p, q, d, t, scratch.hits);
        if (outcome != RayOutcome::kSeen) {
          triangle = t;
          return outcome;
        }
      }
      const int axis = tMax[0] < tMax[1] ? (tMax[0] < tMax[2] ? 0 : 2) : (tMax[1] < tMax[2] ? 1 : 2);
      const double tExit = tMax[axis];
      if (!scratch.hits.empty() && nearestHit(scratch.hits).tHigh < tExit - margin) break;
      if (tExit >= 1.0) {
        // The segment ends in this cell.
        if (scratch.hits.empty()) {
          needLonger = true;
          return RayOutcome::kSeen;
        }
        break;
      }
      cell[axis] += step[axis];
      if (cell[axis] < 0 || cell[axis] >= grid_.cells()[axis]) break;
      tMax[axis] += tDelta[axis];
    }
    if (scratch.hits.empty()) {
      label = kVoidLabel;
      triangle = -1;
      return RayOutcome::kSeen;
    }
    const Hit& nearest = nearestHit(scratch.hits);
    for (const Hit& other : scratch.hits) {
      if (&other != &nearest && other.tLow <= nearest.tHigh) return RayOutcome::kDegenerate;  // cannot order
    }
    const auto& labels = mesh_.triangleLabels[nearest.triangle];
    label = nearest.side > 0 ? labels[1] : labels[0];
    triangle = nearest.triangle;
    return RayOutcome::kSeen;
  }

  static const Hit& nearestHit(const std::vector<Hit>& hits) {
    size_t best = 0;
    for (size_t i = 1; i < hits.size(); ++i) {
      if (hits[i].tLow < hits[best].tLow) best = i;
    }
    return hits[best];
  }

  // Adds a crossing of segment pq with triangle t to `hits`; reports a
  // degenerate contact or p on the triangle instead.
  RayOutcome testTriangle(const Vec3& p, const Vec3& q, const Vec3& d, int32_t t, std::vector<Hit>& hits) const {
    const auto& v = mesh_.triangles[t];
    const Vec3& a = mesh_.vertices[v[0]];
    const Vec3& b = mesh_.vertices[v[1]];
    const Vec3& c = mesh_.vertices[v[2]];
    const TrianglePlaneEstimator plane(a, b, c);
    const DeterminantEstimate ep = plane.at(p);
    const DeterminantEstimate eq = plane.at(q);
    // Plain values decide most triangles: both ends clearly on one side.
    if ((ep.value > ep.errorBound && eq.value > eq.errorBound) ||
        (-ep.value > ep.errorBound && -eq.value > eq.errorBound)) {
      return RayOutcome::kSeen;
    }
    const int sp = exactSign(ep, a, b, c, p), sq = exactSign(eq, a, b, c, q);
    if (sp != 0 && sp == sq) return RayOutcome::kSeen;
    if (sp == 0 && sq == 0) {
      // The ray lies in the triangle's plane.
      if (classifySegmentTriangle(p, q, a, b, c) == SegmentTriangleContact::kDisjoint) return RayOutcome::kSeen;
      return classifySegmentTriangle(p, p, a, b, c) == SegmentTriangleContact::kDisjoint ? RayOutcome::kDegenerate
                                                                                          : RayOutcome::kOnSurface;
    }
    // Edge orientations orient3d(p, q, x, y) = (q - p) . ((x - p) x (y - p)),
    // filtered in floating point (differences times minors of differences:
    // the orient3d bound), exact where the filter cannot decide.
    const Vec3 pa{a[0] - p[0], a[1] - p[1], a[2] - p[2]}, pb{b[0] - p[0], b[1] - p[1], b[2] - p[2]},
        pc{c[0] - p[0], c[1] - p[1], c[2] - p[2]};
    auto edgeSign = [&](const Vec3& x, const Vec3& y, const Vec3& xWorld, const Vec3& yWorld) {
      const double m0a = x[1] * y[2], m0b = x[2] * y[1], m1a = x[2] * y[0], m1b = x[0] * y[2], m2a = x[0] * y[1],
                   m2b = x[1] * y[0];
      const double det = d[0] * (m0a - m0b) + d[1] * (m1a - m1b) + d[2] * (m2a - m2b);
      const double permanent = std::fabs(d[0]) * (std::fabs(m0a) + std::fabs(m0b)) +
                               std::fabs(d[1]) * (std::fabs(m1a) + std::fabs(m1b)) +
                               std::fabs(d[2]) * (std::fabs(m2a) + std::fabs(m2b));
      const double bound = kOrient3dErrorBound * permanent;
      if (det > bound) return 1;
      if (-det > bound) return -1;
      return orient3d(p, q, xWorld, yWorld);
    };
    const int e1 = edgeSign(pa, pb, a, b);
    const int e2 = edgeSign(pb, pc, b, c);
    if ((e1 > 0 && e2 < 0) || (e1 < 0 && e2 > 0)) return RayOutcome::kSeen;
    const int e3 = edgeSign(pc, pa, c, a);
    const bool anyPositive = e1 > 0 || e2 > 0 || e3 > 0;
    const bool anyNegative = e1 < 0 || e2 < 0 || e3 < 0;
    if (anyPositive && anyNegative) return RayOutcome::kSeen;  // the line misses the triangle
    if (sp == 0) return RayOutcome::kOnSurface;                 // p lies in the closed triangle
    if (e1 == 0 || e2 == 0 || e3 == 0 || sq == 0) return RayOutcome::kDegenerate;  // through an edge or vertex
    // A proper crossing at t = |det_p| / (|det_p| + |det_q|), bounded with
    // the estimates' error bounds (widened for the rounding of this formula).
    const double vp = std::fabs(ep.value), vq = std::fabs(eq.value);
    const double pLow = std::max(0.0, vp - ep.errorBound), pHigh = vp + ep.errorBound;
    const double qLow = std::max(0.0, vq - eq.errorBound), qHigh = vq + eq.errorBound;
    const double tLow = pLow / (pHigh + qHigh) * (1 - 1e-14);
    const double denominator = pLow + qLow;
    const double tHigh = denominator > 0 ? std::min(1.0, pHigh / denominator * (1 + 1e-14)) : 1.0;
    hits.push_back({t, tLow, tHigh, sp});
    return RayOutcome::kSeen;
  }

  const SurfaceMesh& mesh_;
  const TriangleGrid& grid_;
  std::vector<uint8_t> degenerate_;
  double rayLength_ = 1;
  double initialLength_ = 1;  // rayLength_ / 8^k, at least four cells
};

// The padded lattice of voxel centres: index i along axis k is the centre
// origin[k] + i * spacing[k], for i in [begin[k], end[k]).
struct Lattice {
  std::array<int64_t, 3> begin{}, end{};
  std::array<double, 3> origin{}, spacing{};

  double centre(int k, int64_t i) const { return origin[k] + static_cast<double>(i) * spacing[k]; }
  int64_t size(int k) const { return end[k] - begin[k]; }
  // A range [lo, hi] of indices containing every lattice point whose centre
  // lies in [low, high] (a superset, clamped to the lattice; lo > hi if empty).
  void pointRange(int k, double low, double high, int64_t& lo, int64_t& hi) const {
    lo = begin[k];
    hi = end[k] - 1;
    if (spacing[k] == 0) return;
    const double u0 = (low - origin[k]) / spacing[k], u1 = (high - origin[k]) / spacing[k];
    const double uLow = std::min(u0, u1), uHigh = std::max(u0, u1);
    if (!std::isfinite(uLow) || !std::isfinite(uHigh)) return;
    const double limit = 0x1p52;
    lo = std::max(lo, static_cast<int64_t>(std::clamp(std::floor(uLow) - 1, -limit, limit)));
    hi = std::min(hi, static_cast<int64_t>(std::clamp(std::ceil(uHigh) + 1, -limit, limit)));
  }
};

// Bits of the blocked-edge flags of a voxel: bit k (0..2) when the lattice
// segment to the next voxel along axis k meets a triangle, bit k + 3 for the
// segment to the previous one.

// Marks the lattice segments that non-degenerate triangle `t` meets (closed
// segment against closed triangle, exact) in `flags`, the voxels of slices
// [z0, z1). A segment is marked exactly when it meets the triangle, except
// for segments in the triangle's plane, which are tested like any segment.
void markBlockedSegments(const verify_detail::ExactSigns& signs, const SurfaceMesh& mesh, int32_t t, const Lattice& lattice, int64_t z0, int64_t z1,
                         std::vector<uint8_t>& flags) {
  using namespace verify_detail;
  const auto& corner = mesh.triangles[t];
  const Vec3& A = mesh.vertices[corner[0]];
  const Vec3& B = mesh.vertices[corner[1]];
  const Vec3& C = mesh.vertices[corner[2]];
  Vec3 low, high;
  for (int k = 0; k < 3; ++k) {
    low[k] = std::min({A[k], B[k], C[k]});
    high[k] = std::max({A[k], B[k], C[k]});
  }
  const int64_t nx = lattice.size(0), ny = lattice.size(1);
  auto mark = [&](const std::array<int64_t, 3>& v, int axis) {
    // The segment from v to v + e_axis.
    auto set = [&](const std::array<int64_t, 3>& w, uint8_t bit) {
      if (w[2] < z0 || w[2] >= z1) return;
      uint8_t& cell = flags[static_cast<size_t>(((w[2] - z0) * ny + (w[1] - lattice.begin[1])) * nx +
                                                (w[0] - lattice.begin[0]))];
      std::atomic_ref<uint8_t> flag(cell);
      if ((flag.load(std::memory_order_relaxed) & bit) == 0) flag.fetch_or(bit, std::memory_order_relaxed);
    };
    set(v, static_cast<uint8_t>(1u << axis));
    std::array<int64_t, 3> w = v;
    ++w[axis];
    set(w, static_cast<uint8_t>(1u << (axis + 3)));
  };
  std::array<int64_t, 3> rangeLo{}, rangeHi{};
  for (int k = 0; k < 3; ++k) lattice.pointRange(k, low[k], high[k], rangeLo[k], rangeHi[k]);
  // The sides of lattice points, a dot product each unless near the plane.
  TrianglePlane plane(A, B, C);
  signs.preparePlane(plane);
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    int64_t bLo = rangeLo[b], bHi = rangeHi[b], cLo = rangeLo[c], cHi = rangeHi[c];
    const int64_t aLo = rangeLo[a], aHi = rangeHi[a];
    // Segments [i, i + 1] along a; along z only those with an end in the slab.
    int64_t iLo = std::max(aLo - 1, lattice.begin[a]), iHi = std::min(aHi, lattice.end[a] - 2);
    if (a == 2) {
      iLo = std::max(iLo, z0 - 1);
      iHi = std::min(iHi, z1 - 1);
    } else if (b == 2) {
      bLo = std::max(bLo, z0);
      bHi = std::min(bHi, z1 - 1);
    } else {
      cLo = std::max(cLo, z0);
      cHi = std::min(cHi, z1 - 1);
    }
    if (iLo > iHi) continue;
    const Vec2 pa = projectDropping(A, a), pb = projectDropping(B, a), pc = projectDropping(C, a);
    for (int64_t jb = bLo; jb <= bHi; ++jb) {
      const double wb = lattice.centre(b, jb);
      if (wb < low[b] || wb > high[b]) continue;
      for (int64_t jc = cLo; jc <= cHi; ++jc) {
        const double wc = lattice.centre(c, jc);
        if (wc < low[c] || wc > high[c]) continue;
        // The lattice line through (wb, wc) along a: does it meet the
        // closed triangle? Decided in the projection along a.
        Vec3 point{};
        point[b] = wb;
        point[c] = wc;
        const Vec2 pp = projectDropping(point, a);
        const int o1 = signs.orient2dFast(pa, pb, pp), o2 = signs.orient2dFast(pb, pc, pp);
        if (o1 * o2 < 0) continue;
        const int o3 = signs.orient2dFast(pc, pa, pp);
        if ((o1 > 0 || o2 > 0 || o3 > 0) && (o1 < 0 || o2 < 0 || o3 < 0)) continue;
        std::array<int64_t, 3> v{};
        v[b] = jb;
        v[c] = jc;
        if (o1 == 0 && o2 == 0 && o3 == 0) {
          // The triangle is parallel to a and the line lies in its plane.
          for (int64_t i = iLo; i <= iHi; ++i) {
            Vec3 p = point, q = point;
            p[a] = lattice.centre(a, i);
            q[a] = lattice.centre(a, i + 1);
            if (std::max(p[a], q[a]) < low[a] || std::min(p[a], q[a]) > high[a]) continue;
            if (!signs.segmentIntersectsTriangleFast(p, q, A, B, C)) continue;
            v[a] = i;
            mark(v, a);
          }
          continue;
        }
        // The line crosses the closed triangle at one point; a segment on
        // the line contains it iff its ends are not strictly on one side.
        Vec3 p = point;
        p[a] = lattice.centre(a, iLo);
        int previous = signs.side(plane, p);
        for (int64_t i = iLo; i <= iHi; ++i) {
          p[a] = lattice.centre(a, i + 1);
          const int next = signs.side(plane, p);
          if (previous == 0 || next == 0 || previous != next) {
            v[a] = i;
            mark(v, a);
          }
          previous = next;
        }
      }
    }
  }
}

// Triangles that may meet a lattice segment with an end in each slab of
// `slabSlices` slices (from lattice.begin[2]): lists per slab.
struct SlabTriangles {
  std::vector<int64_t> offsets;
  std::vector<int32_t> triangles;
};

SlabTriangles bucketTrianglesBySlab(const SurfaceMesh& mesh, const std::vector<uint8_t>& degenerate,
                                    const Lattice& lattice, int64_t slabSlices) {
  const int64_t slabs = (lattice.size(2) + slabSlices - 1) / slabSlices;
  auto slabRange = [&](size_t t, int64_t& first, int64_t& last) {
    const auto& v = mesh.triangles[t];
    const double low = std::min({mesh.vertices[v[0]][2], mesh.vertices[v[1]][2], mesh.vertices[v[2]][2]});
    const double high = std::max({mesh.vertices[v[0]][2], mesh.vertices[v[1]][2], mesh.vertices[v[2]][2]});
    int64_t lo, hi;
    lattice.pointRange(2, low, high, lo, hi);
    first = (lo - lattice.begin[2]) / slabSlices;
    last = std::min(slabs - 1, (hi - lattice.begin[2]) / slabSlices);
  };
  std::vector<std::atomic<int64_t>> counts(static_cast<size_t>(slabs) + 1);
  for (auto& count : counts) count.store(0, std::memory_order_relaxed);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, mesh.triangles.size(), 16384), [&](const auto& range) {
    std::vector<int64_t> local(static_cast<size_t>(slabs), 0);
    for (size_t t = range.begin(); t < range.end(); ++t) {
      if (degenerate[t]) continue;
      int64_t first, last;
      slabRange(t, first, last);
      for (int64_t s = first; s <= last; ++s) ++local[s];
    }
    for (int64_t s = 0; s < slabs; ++s) {
      if (local[s] != 0) counts[s + 1].fetch_add(local[s], std::memory_order_relaxed);
    }
  });
  SlabTriangles result;
  result.offsets.assign(static_cast<size_t>(slabs) + 1, 0);
  for (int64_t s = 0; s < slabs; ++s) result.offsets[s + 1] = result.offsets[s] + counts[s + 1].load();
  result.triangles.resize(static_cast<size_t>(result.offsets.back()));
  std::vector<std::atomic<int64_t>> cursor(static_cast<size_t>(slabs));
  for (int64_t s = 0; s < slabs; ++s) cursor[s].store(result.offsets[s], std::memory_order_relaxed);
  // Fill order within a slab does not matter: marking is an idempotent OR.
  tbb::parallel_for(tbb::blocked_range<size_t>(0, mesh.triangles.size(), 16384), [&](const auto& range) {
    for (size_t t = range.begin(); t < range.end(); ++t) {
      if (degenerate[t]) continue;
      int64_t first, last;
      slabRange(t, first, last);
      for (int64_t s = first; s <= last; ++s) {
        result.triangles[static_cast<size_t>(cursor[s].fetch_add(1, std::memory_order_relaxed))] =
            static_cast<int32_t>(t);
      }
    }
  });
  return result;
}

// No label seen yet (unknown voxel).
constexpr int32_t kNotSeen = std::numeric_limits<int32_t>::min();
bool isLabel(int32_t seen) { return seen >= kVoidLabel; }

}  // namespace

TriangleGridOptions separationGridOptions(const VolumeHeader& header, int paddingVoxels) {
  TriangleGridOptions options;
  const std::array<int64_t, 3> n{header.dims.nx, header.dims.ny, header.dims.nz};
  for (int k = 0; k < 3; ++k) {
    const double s = header.spacing[k];
    const double first = header.origin[k] + static_cast<double>(-paddingVoxels) * s;
    const double last = header.origin[k] + static_cast<double>(n[k] - 1 + paddingVoxels) * s;
    options.boundsMin[k] = std::min(first, last) - 0.5 * std::fabs(s);
    options.boundsMax[k] = std::max(first, last) + 0.5 * std::fabs(s);
    options.cellSize[k] = std::fabs(s);
  }
  // Faces a quarter voxel off the voxel centres: midpoint surfaces have their
  // vertices at centres and half-way between them.
  options.facePhase = Vec3{header.origin[0] + 0.25 * header.spacing[0], header.origin[1] + 0.25 * header.spacing[1],
                           header.origin[2] + 0.25 * header.spacing[2]};
  return options;
}

int32_t labelSeenFrom(const Vec3& p, const SurfaceMesh& mesh, const TriangleGrid& grid, int maxRayDirections,
                      int& retries) {
  const RayCaster caster(mesh, grid);
  RayScratch scratch;
  int32_t triangle = -1;
  return caster.labelSeen(p, maxRayDirections, scratch, retries, triangle);
}

SeparationStats checkSeparation(VolumeReader& volume, const SurfaceMesh& mesh, const TriangleGrid& grid,
                                const SeparationOptions& options, ProgressSink& progress) {
  const auto start = std::chrono::steady_clock::now();
  const VolumeHeader& header = volume.header();
  const Dims dims = header.dims;
  const int64_t pad = std::max(0, options.paddingVoxels);
  const int64_t slab = std::max(1, options.slabSlices);
  const RayCaster caster(mesh, grid);
  tbb::enumerable_thread_specific<RayScratch> scratches;

  Lattice lattice;
  const std::array<int64_t, 3> n{dims.nx, dims.ny, dims.nz};
  for (int k = 0; k < 3; ++k) {
    lattice.begin[k] = -pad;
    lattice.end[k] = n[k] + pad;
    lattice.origin[k] = header.origin[k];
    lattice.spacing[k] = header.spacing[k];
  }
  const int64_t zBegin = lattice.begin[2], zEnd = lattice.end[2];
  const int64_t rowLength = lattice.size(0), rowsPerSlice = lattice.size(1);
  const int64_t sliceLength = rowLength * rowsPerSlice;
  // Exact signs for the mesh and the voxel centres (both may be passed).
  std::vector<double> centres;
  for (int k = 0; k < 3; ++k) {
    for (int64_t i = lattice.begin[k]; i < lattice.end[k]; ++i) centres.push_back(lattice.centre(k, i));
  }
  const auto signs = verify_detail::ExactSigns::forMesh(mesh, centres);
  const SlabTriangles buckets = bucketTrianglesBySlab(mesh, caster.degenerate(), lattice, slab);

  SeparationStats stats;
  std::vector<int32_t> slabLabels, expected, seen, seenTriangle;
  std::vector<uint8_t> flags, castFlags;
  // The last slice of the previous slab (the -z neighbours of the first).
  std::vector<int32_t> previousSeen(static_cast<size_t>(sliceLength), kNotSeen), previousTriangle(previousSeen.size());
  std::vector<int32_t> previousExpected(previousSeen.size(), kUnknownLabel);
  progress.begin("verify: voxel separation", zEnd - zBegin);
  for (int64_t z0 = zBegin, slabIndex = 0; z0 < zEnd; z0 += slab, ++slabIndex) {
    const int64_t z1 = std::min(zEnd, z0 + slab);
    const int64_t slabVoxels = (z1 - z0) * sliceLength;
    // Read the slab's slices (void outside the volume) into padded layout.
    slabLabels.resize(static_cast<size_t>(dims.sliceVoxels()));
    expected.assign(static_cast<size_t>(slabVoxels), kVoidLabel);
    for (int64_t z = std::max<int64_t>(z0, 0); z < std::min(z1, dims.nz); ++z) {
      volume.readLabels(z, std::span<int32_t>(slabLabels.data(), static_cast<size_t>(dims.sliceVoxels())));
      for (int64_t y = 0; y < dims.ny; ++y) {
        std::copy_n(slabLabels.data() + y * dims.nx, dims.nx,
                    expected.data() + ((z - z0) * rowsPerSlice + y + pad) * rowLength + pad);
      }
    }
    // Lattice segments that meet the mesh (exact, parallel over triangles).
    flags.assign(static_cast<size_t>(slabVoxels), 0);
    const int64_t bucketBegin = buckets.offsets[slabIndex], bucketEnd = buckets.offsets[slabIndex + 1];
    tbb::parallel_for(tbb::blocked_range<int64_t>(bucketBegin, bucketEnd, 2048), [&](const auto& range) {
      for (int64_t e = range.begin(); e < range.end(); ++e) {
        markBlockedSegments(signs, mesh, buckets.triangles[static_cast<size_t>(e)], lattice, z0, z1, flags);
      }
    });
    // Voxels next to the surface (some segment to a neighbour meets it) cast
    // their own rays, in parallel over rows.
    seen.assign(static_cast<size_t>(slabVoxels), kNotSeen);
    seenTriangle.assign(static_cast<size_t>(slabVoxels), -1);
    castFlags.assign(static_cast<size_t>(slabVoxels), 0);
    auto voxelCentre = [&](int64_t x, int64_t y, int64_t z) {
      const std::array<int64_t, 3> voxel{x, y, z};
      Vec3 centre;
      for (int k = 0; k < 3; ++k) centre[k] = lattice.centre(k, voxel[k]);
      return centre;
    };
    auto castRay = [&](size_t index, int64_t x, int64_t y, int64_t z, RayScratch& scratch) {
      int retries = 0;
      int32_t triangle = -1;
      seen[index] = caster.labelSeen(voxelCentre(x, y, z), options.maxRayDirections, scratch, retries, triangle);
      seenTriangle[index] = triangle;
      castFlags[index] = static_cast<uint8_t>(1 | (retries > 0 ? 2 : 0));
    };
    // Whether the voxel may reach its -x, -y, -z neighbour by the lattice
    // segment between them: the segment meets no triangle and the
    // neighbour is checked (not unknown).
    auto reachesBack = [&](size_t index, int64_t x, int64_t y, int64_t z, int axis) {
      if ((flags[index] & (8u << axis)) != 0) return false;
      switch (axis) {
        case 0: return x > lattice.begin[0] && expected[index - 1] != kUnknownLabel;
        case 1: return y > lattice.begin[1] && expected[index - static_cast<size_t>(rowLength)] != kUnknownLabel;
        default:
          if (z > z0) return expected[index - static_cast<size_t>(sliceLength)] != kUnknownLabel;
          return z > zBegin && previousExpected[index] != kUnknownLabel;
      }
    };
    // Voxels that reach none of them cast their own rays, in parallel over
    // rows.
    const int64_t rows = (z1 - z0) * rowsPerSlice;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, rows, 4), [&](const auto& range) {
      RayScratch& scratch = scratches.local();
      for (int64_t row = range.begin(); row < range.end(); ++row) {
        const int64_t z = z0 + row / rowsPerSlice, y = row % rowsPerSlice + lattice.begin[1];
        for (int64_t i = 0; i < rowLength; ++i) {
          const size_t index = static_cast<size_t>(row * rowLength + i);
          if (expected[index] == kUnknownLabel) continue;
          const int64_t x = i + lattice.begin[0];
          if (reachesBack(index, x, y, z, 0) || reachesBack(index, x, y, z, 1) || reachesBack(index, x, y, z, 2)) {
            continue;
          }
          castRay(index, x, y, z, scratch);
        }
      }
    });
    // Every other voxel is joined to a -x, -y or -z neighbour by a segment
    // that meets no triangle, so a path from it through that neighbour's
    // centre sees what the neighbour sees (the first such neighbour that saw
    // a label; a ray of its own if none did). Sequential, in (z, y, x) order.
    RayScratch& scratch = scratches.local();
    for (int64_t z = z0; z < z1; ++z) {
      for (int64_t y = lattice.begin[1]; y < lattice.end[1]; ++y) {
        for (int64_t x = lattice.begin[0]; x < lattice.end[0]; ++x) {
          const size_t index = static_cast<size_t>(((z - z0) * rowsPerSlice + (y - lattice.begin[1])) * rowLength +
                                                   (x - lattice.begin[0]));
          const int32_t label = expected[index];
          if (label == kUnknownLabel) {
            ++stats.unknownVoxels;
            continue;
          }
          ++stats.checkedVoxels;
          if (castFlags[index] == 0) {
            if (reachesBack(index, x, y, z, 0) && isLabel(seen[index - 1])) {
              seen[index] = seen[index - 1];
              seenTriangle[index] = seenTriangle[index - 1];
            } else if (reachesBack(index, x, y, z, 1) && isLabel(seen[index - rowLength])) {
              seen[index] = seen[index - rowLength];
              seenTriangle[index] = seenTriangle[index - rowLength];
            } else if (z > z0 && reachesBack(index, x, y, z, 2) && isLabel(seen[index - sliceLength])) {
              seen[index] = seen[index - sliceLength];
              seenTriangle[index] = seenTriangle[index - sliceLength];
            } else if (z == z0 && reachesBack(index, x, y, z, 2) && isLabel(previousSeen[index])) {
              seen[index] = previousSeen[index];
              seenTriangle[index] = previousTriangle[index];
            } else {
              castRay(index, x, y, z, scratch);
            }
          }
          if (castFlags[index] != 0) {
            ++stats.raysCast;
            stats.rayRetries += (castFlags[index] & 2) ? 1 : 0;
            if (seen[index] == kVoidLabel && seenTriangle[index] < 0) ++stats.escapedRays;
          }
          const int32_t seenLabel = seen[index];
          if (seenLabel == label) continue;
          ++stats.violations;
          if (seenLabel == kSeenOnSurface) ++stats.onSurfaceVoxels;
          if (seenLabel == kSeenUnresolved) ++stats.unresolvedVoxels;
          if (stats.listed.size() < options.maxListedViolations) {
            stats.listed.push_back({{x, y, z}, label, seenLabel, seenTriangle[index]});
          }
        }
      }
    }
    std::copy_n(expected.data() + (z1 - 1 - z0) * sliceLength, sliceLength, previousExpected.data());
    std::copy_n(seen.data() + (z1 - 1 - z0) * sliceLength, sliceLength, previousSeen.data());
    std::copy_n(seenTriangle.data() + (z1 - 1 - z0) * sliceLength, sliceLength, previousTriangle.data());
    progress.update(z1 - zBegin);
  }
  progress.end();
  for (const RayScratch& raysScratch : scratches) stats.triangleTests += raysScratch.triangleTests;
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return stats;
}

}  // namespace grainmesh
