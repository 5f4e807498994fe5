// Separation check by exact ray casting through the triangle grid.
#include "grainmesh/verify/separation.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "grainmesh/errors.hpp"
#include "grainmesh/mesh/predicates.hpp"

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
    degenerate_.resize(mesh.triangles.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, mesh.triangles.size(), 8192), [&](const auto& range) {
      for (size_t t = range.begin(); t < range.end(); ++t) {
        const auto& v = mesh.triangles[t];
        degenerate_[t] = v[0] == v[1] || v[1] == v[2] || v[0] == v[2] ||
                         isDegenerateTriangle(mesh.vertices[v[0]], mesh.vertices[v[1]], mesh.vertices[v[2]]);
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

struct RowResult {
  int64_t checked = 0, unknown = 0, violations = 0, onSurface = 0, unresolved = 0, retries = 0, escaped = 0;
  std::vector<SeparationViolation> listed;
};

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

  const int64_t zBegin = -pad, zEnd = dims.nz + pad;
  const int64_t rowLength = dims.nx + 2 * pad, rowsPerSlice = dims.ny + 2 * pad;
  SeparationStats stats;
  std::vector<int32_t> slabLabels;
  progress.begin("verify: voxel separation", zEnd - zBegin);
  for (int64_t z0 = zBegin; z0 < zEnd; z0 += slab) {
    const int64_t z1 = std::min(zEnd, z0 + slab);
    // Read the slab's slices (void outside the volume).
    slabLabels.assign(static_cast<size_t>((z1 - z0) * dims.sliceVoxels()), kVoidLabel);
    for (int64_t z = std::max<int64_t>(z0, 0); z < std::min(z1, dims.nz); ++z) {
      volume.readLabels(z, std::span<int32_t>(slabLabels.data() + (z - z0) * dims.sliceVoxels(),
                                              static_cast<size_t>(dims.sliceVoxels())));
    }
    const int64_t rows = (z1 - z0) * rowsPerSlice;
    std::vector<RowResult> results(static_cast<size_t>(rows));
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, rows, 4), [&](const auto& range) {
      RayScratch& scratch = scratches.local();
      for (int64_t row = range.begin(); row < range.end(); ++row) {
        RowResult& result = results[row];
        const int64_t z = z0 + row / rowsPerSlice, y = row % rowsPerSlice - pad;
        const bool rowInside = z >= 0 && z < dims.nz && y >= 0 && y < dims.ny;
        for (int64_t i = 0; i < rowLength; ++i) {
          const int64_t x = i - pad;
          const bool inside = rowInside && x >= 0 && x < dims.nx;
          const int32_t expected =
              inside ? slabLabels[static_cast<size_t>(((z - z0) * dims.ny + y) * dims.nx + x)] : kVoidLabel;
          if (expected == kUnknownLabel) {
            ++result.unknown;
            continue;
          }
          ++result.checked;
          const std::array<int64_t, 3> voxel{x, y, z};
          Vec3 centre;
          for (int k = 0; k < 3; ++k) {
            centre[k] = header.origin[k] + static_cast<double>(voxel[k]) * header.spacing[k];
          }
          int retries = 0;
          int32_t triangle = -1;
          const int32_t seen = caster.labelSeen(centre, options.maxRayDirections, scratch, retries, triangle);
          result.retries += retries > 0 ? 1 : 0;
          if (seen == kVoidLabel && triangle < 0) ++result.escaped;
          if (seen == expected) continue;
          ++result.violations;
          if (seen == kSeenOnSurface) ++result.onSurface;
          if (seen == kSeenUnresolved) ++result.unresolved;
          if (result.listed.size() < options.maxListedViolations) {
            result.listed.push_back({voxel, expected, seen, triangle});
          }
        }
      }
    });
    for (RowResult& result : results) {
      stats.checkedVoxels += result.checked;
      stats.unknownVoxels += result.unknown;
      stats.violations += result.violations;
      stats.onSurfaceVoxels += result.onSurface;
      stats.unresolvedVoxels += result.unresolved;
      stats.rayRetries += result.retries;
      stats.escapedRays += result.escaped;
      for (const auto& violation : result.listed) {
        if (stats.listed.size() < options.maxListedViolations) stats.listed.push_back(violation);
      }
    }
    progress.update(z1 - zBegin);
  }
  progress.end();
  for (const RayScratch& scratch : scratches) stats.triangleTests += scratch.triangleTests;
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return stats;
}

}  // namespace grainmesh
