#include "grainmesh/verify/mesh_checks.hpp"

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cstdlib>
#include <cmath>
#include <numbers>

#include "grainmesh/errors.hpp"
#include "grainmesh/mesh/predicates.hpp"
#include "verify/fast_predicates.hpp"

namespace grainmesh {
namespace {

constexpr int64_t kChunk = 4096;  // fixed work units, so merged results do not depend on scheduling

bool repeatsVertex(const std::array<int32_t, 3>& v) { return v[0] == v[1] || v[1] == v[2] || v[0] == v[2]; }

struct EdgeUse {
  uint64_t key;      // (v0 << 32) | v1 with v0 < v1
  int32_t triangle;
  int8_t direction;  // +1 when the triangle runs v0 -> v1
  bool operator<(const EdgeUse& other) const {
    return key != other.key ? key < other.key : triangle < other.triangle;
  }
};

enum class EdgeKind { kOpen, kManifold, kBoundary, kNonManifold };

struct LabelUse {
  int32_t label;
  int count;
  int first, second;  // indices into uses
};

// Classifies one edge from its uses (see the header); sets `windingError`.
// `labels` is scratch space.
EdgeKind classifyEdge(const EdgeUse* uses, size_t n, const SurfaceMesh& mesh, bool& windingError,
                      std::vector<LabelUse>& labels) {
  windingError = false;
  if (n == 1) return EdgeKind::kOpen;
  // Each label must occur in exactly two of the triangles.
  labels.clear();
  for (size_t i = 0; i < n; ++i) {
    for (int32_t label : mesh.triangleLabels[uses[i].triangle]) {
      auto it = std::find_if(labels.begin(), labels.end(), [&](const LabelUse& use) { return use.label == label; });
      if (it == labels.end()) {
        labels.push_back({label, 1, static_cast<int>(i), -1});
      } else {
        if (++it->count == 2) it->second = static_cast<int>(i);
      }
    }
  }
  for (const LabelUse& use : labels) {
    if (use.count != 2) return EdgeKind::kNonManifold;
  }
  // 2-regular: a single cycle iff walking it visits every triangle.
  size_t steps = 0;
  int current = 0;
  int32_t label = mesh.triangleLabels[uses[0].triangle][0];
  do {
    const auto& pair = mesh.triangleLabels[uses[current].triangle];
    label = pair[0] == label ? pair[1] : pair[0];  // leave the triangle through its other label
    const LabelUse& next = *std::find_if(labels.begin(), labels.end(), [&](const LabelUse& u) { return u.label == label; });
    current = next.first == current ? next.second : next.first;
    ++steps;
  } while (current != 0 && steps <= n);
  if (steps != n) return EdgeKind::kNonManifold;
  // Winding: per region, the two bounding triangles oriented out of the region
  // must run the edge in opposite directions.
  for (const LabelUse& use : labels) {
    const auto outward = [&](int i) {
      const int side = mesh.triangleLabels[uses[i].triangle][0] == use.label ? 1 : -1;
      return uses[i].direction * side;
    };
    if (outward(use.first) == outward(use.second)) windingError = true;
  }
  return n == 2 ? EdgeKind::kManifold : EdgeKind::kBoundary;
}

std::vector<uint8_t> degenerateFlags(const SurfaceMesh& mesh) {
  const auto signs = verify_detail::ExactSigns::forMesh(mesh);
  std::vector<uint8_t> flags(mesh.triangles.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, mesh.triangles.size(), 8192), [&](const auto& range) {
    for (size_t t = range.begin(); t < range.end(); ++t) {
      const auto& v = mesh.triangles[t];
      flags[t] = repeatsVertex(v) || signs.isDegenerateTriangleFast(mesh.vertices[v[0]], mesh.vertices[v[1]],
                                                                    mesh.vertices[v[2]]);
    }
  });
  return flags;
}

}  // namespace

void validateMeshIndices(const SurfaceMesh& mesh) {
  if (mesh.triangleLabels.size() != mesh.triangles.size()) {
    throw InputError(fmt::format("mesh has {} triangles but {} label pairs", mesh.triangles.size(),
                                 mesh.triangleLabels.size()));
  }
  const auto vertexCount = static_cast<int64_t>(mesh.vertices.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int32_t v : mesh.triangles[t]) {
      if (v < 0 || v >= vertexCount) {
        throw InputError(fmt::format("mesh triangle {} refers to vertex {}, expected 0..{}", t, v, vertexCount - 1));
      }
    }
  }
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    for (double x : mesh.vertices[v]) {
      if (!std::isfinite(x)) throw InputError(fmt::format("mesh vertex {} has a non-finite coordinate", v));
    }
  }
}

VertexStars VertexStars::build(const SurfaceMesh& mesh) {
  VertexStars stars;
  const size_t vertexCount = mesh.vertices.size();
  const auto triangleCount = static_cast<int64_t>(mesh.triangles.size());
  // Count into offsets[v + 1], prefix sum, fill through offsets[v] used as
  // cursors (each ends at the next star's start), shift back, sort each star.
  stars.offsets_.assign(vertexCount + 1, 0);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, triangleCount, 16384), [&](const auto& range) {
    for (int64_t t = range.begin(); t < range.end(); ++t) {
      const auto& v = mesh.triangles[t];
      if (repeatsVertex(v)) continue;
      for (int32_t vertex : v) {
        std::atomic_ref<int64_t>(stars.offsets_[vertex + 1]).fetch_add(1, std::memory_order_relaxed);
      }
    }
  });
  for (size_t v = 0; v < vertexCount; ++v) stars.offsets_[v + 1] += stars.offsets_[v];
  stars.triangles_.resize(static_cast<size_t>(stars.offsets_.back()));
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, triangleCount, 16384), [&](const auto& range) {
    for (int64_t t = range.begin(); t < range.end(); ++t) {
      const auto& v = mesh.triangles[t];
      if (repeatsVertex(v)) continue;
      for (int32_t vertex : v) {
        const int64_t slot = std::atomic_ref<int64_t>(stars.offsets_[vertex]).fetch_add(1, std::memory_order_relaxed);
        stars.triangles_[static_cast<size_t>(slot)] = static_cast<int32_t>(t);
      }
    }
  });
  for (size_t v = vertexCount; v > 0; --v) stars.offsets_[v] = stars.offsets_[v - 1];
  stars.offsets_[0] = 0;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, vertexCount, 16384), [&](const auto& range) {
    for (size_t v = range.begin(); v < range.end(); ++v) {
      std::sort(stars.triangles_.begin() + stars.offsets_[v], stars.triangles_.begin() + stars.offsets_[v + 1]);
    }
  });
  return stars;
}

EdgeCheckStats checkEdges(const SurfaceMesh& mesh, const MeshCheckOptions& options) {
  return checkEdges(mesh, VertexStars::build(mesh), options);
}

EdgeCheckStats checkEdges(const SurfaceMesh& mesh, const VertexStars& stars, const MeshCheckOptions& options) {
  // Each edge is classified at its lower vertex, from that vertex's star;
  // fixed chunks of vertices, merged in order, so the listed edges are the
  // first ones in (v0, v1) order whatever the scheduling.
  const int32_t vertexCount = stars.vertexCount();
  const int64_t chunks = (vertexCount + kChunk - 1) / kChunk;
  std::vector<EdgeCheckStats> results(static_cast<size_t>(chunks));
  std::vector<int32_t> boundaryDegree(mesh.vertices.size(), 0);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, chunks, 1), [&](const auto& range) {
    std::vector<EdgeUse> uses;
    std::vector<LabelUse> labels;
    for (int64_t chunk = range.begin(); chunk < range.end(); ++chunk) {
      EdgeCheckStats& stats = results[static_cast<size_t>(chunk)];
      const auto last = static_cast<int32_t>(std::min<int64_t>(vertexCount, (chunk + 1) * kChunk));
      for (auto v = static_cast<int32_t>(chunk * kChunk); v < last; ++v) {
        uses.clear();
        for (const int32_t t : stars.around(v)) {
          const auto& corners = mesh.triangles[t];
          const int i = corners[0] == v ? 0 : (corners[1] == v ? 1 : 2);
          const int32_t next = corners[(i + 1) % 3], previous = corners[(i + 2) % 3];
          // The triangle runs v -> next and previous -> v.
          const uint64_t low = uint64_t{static_cast<uint32_t>(v)} << 32;
          if (next > v) uses.push_back({low | static_cast<uint32_t>(next), t, 1});
          if (previous > v) uses.push_back({low | static_cast<uint32_t>(previous), t, -1});
        }
        std::sort(uses.begin(), uses.end());
        for (size_t begin = 0; begin < uses.size();) {
          size_t end = begin + 1;
          while (end < uses.size() && uses[end].key == uses[begin].key) ++end;
          const size_t n = end - begin;
          bool windingError = false;
          const EdgeKind kind = classifyEdge(uses.data() + begin, n, mesh, windingError, labels);
          const EdgeRecord record{v, static_cast<int32_t>(uses[begin].key & 0xffffffffu), static_cast<int32_t>(n)};
          ++stats.edges;
          switch (kind) {
            case EdgeKind::kOpen:
              ++stats.openEdges;
              if (stats.listedOpen.size() < options.maxListed) stats.listedOpen.push_back(record);
              break;
            case EdgeKind::kManifold: ++stats.manifoldEdges; break;
            case EdgeKind::kBoundary:
              ++stats.boundaryEdges;
              if (n > 3) ++stats.boundaryEdgesWithMoreThanThreeFacets;
              std::atomic_ref<int32_t>(boundaryDegree[record.v0]).fetch_add(1, std::memory_order_relaxed);
              std::atomic_ref<int32_t>(boundaryDegree[record.v1]).fetch_add(1, std::memory_order_relaxed);
              break;
            case EdgeKind::kNonManifold:
              ++stats.nonManifoldEdges;
              if (stats.listedNonManifold.size() < options.maxListed) stats.listedNonManifold.push_back(record);
              break;
          }
          if (windingError) {
            ++stats.windingErrors;
            if (stats.listedWinding.size() < options.maxListed) stats.listedWinding.push_back(record);
          }
          begin = end;
        }
      }
    }
  });
  EdgeCheckStats stats;
  auto append = [&](std::vector<EdgeRecord>& to, const std::vector<EdgeRecord>& from) {
    for (const EdgeRecord& record : from) {
      if (to.size() < options.maxListed) to.push_back(record);
    }
  };
  for (const EdgeCheckStats& result : results) {
    stats.edges += result.edges;
    stats.manifoldEdges += result.manifoldEdges;
    stats.boundaryEdges += result.boundaryEdges;
    stats.boundaryEdgesWithMoreThanThreeFacets += result.boundaryEdgesWithMoreThanThreeFacets;
    stats.openEdges += result.openEdges;
    stats.nonManifoldEdges += result.nonManifoldEdges;
    stats.windingErrors += result.windingErrors;
    append(stats.listedOpen, result.listedOpen);
    append(stats.listedNonManifold, result.listedNonManifold);
    append(stats.listedWinding, result.listedWinding);
  }
  for (int32_t degree : boundaryDegree) stats.boundaryVertices += (degree != 0 && degree != 2) ? 1 : 0;
  return stats;
}

namespace {

// Counts and the smallest intersecting pairs of one fixed work unit.
struct PairResults {
  int64_t candidates = 0, intersecting = 0, duplicates = 0;
  std::vector<TrianglePair> listed;
};

bool pairLess(const TrianglePair& x, const TrianglePair& y) {
  return x.first != y.first ? x.first < y.first : x.second < y.second;
}

// Keeps the `limit` smallest pairs of `pairs`, ascending.
void keepSmallest(std::vector<TrianglePair>& pairs, size_t limit) {
  std::sort(pairs.begin(), pairs.end(), pairLess);
  if (pairs.size() > limit) pairs.resize(limit);
}

void recordIntersection(PairResults& result, int32_t s, int32_t t, bool duplicate, size_t maxListed) {
  ++result.intersecting;
  result.duplicates += duplicate ? 1 : 0;
  result.listed.push_back({s, t});
  if (result.listed.size() > 2 * maxListed + 64) keepSmallest(result.listed, maxListed);
}

// The pair tests around a vertex v in fixed point: every corner as its exact
// integer offset from v (divided by the star's common power of two), every
// sign an exact integer expression: in 64 bits when the offsets are below
// 2^20, else in 128 bits (offsets < 2^41, cross products < 2^83, dot
// products < 2^125). The same answers as the ExactSigns tests on planes,
// without their filters, which fail on the exact zeros of coplanar fans.
using Offset = std::array<int64_t, 3>;

// W: int64_t when the offsets are below 2^20 (cross products < 2^41, dot
// products < 2^63), else __int128.
template <typename W>
std::array<W, 3> cross(const Offset& x, const Offset& y) {
  return {static_cast<W>(x[1]) * y[2] - static_cast<W>(x[2]) * y[1],
          static_cast<W>(x[2]) * y[0] - static_cast<W>(x[0]) * y[2],
          static_cast<W>(x[0]) * y[1] - static_cast<W>(x[1]) * y[0]};
}
template <typename W>
int signOfWide(W x) {
  return (x > 0) - (x < 0);
}
template <typename W>
int dotSign(const std::array<W, 3>& n, const Offset& w) {
  return signOfWide<W>(n[0] * w[0] + n[1] * w[1] + n[2] * w[2]);
}
// orient2d of (v, v + x, v + y) projected along `axis`: the cross product's component.
template <typename W>
int projectedSign(const Offset& x, const Offset& y, int axis) {
  const int i = axis == 2 ? 0 : axis + 1, j = axis == 0 ? 2 : axis - 1;
  return signOfWide<W>(static_cast<W>(x[i]) * y[j] - static_cast<W>(x[j]) * y[i]);
}

template <typename W>
struct FixedStarEntry {
  Offset next, previous;   // corners minus v
  std::array<W, 3> normal;  // next x previous
  int axis;                 // the largest normal component (nonzero)
};

template <typename W>
void prepareFixedEntry(FixedStarEntry<W>& entry) {
  entry.normal = cross<W>(entry.next, entry.previous);
  auto magnitude = [](W x) { return x < 0 ? -x : x; };
  entry.axis = 2;
  for (int k = 1; k >= 0; --k) {
    if (magnitude(entry.normal[k]) > magnitude(entry.normal[entry.axis])) entry.axis = k;
  }
}

// trianglesOverlapBeyondSharedEdge: s = (v, w, sThird), t with third corner
// tThird (offsets from v).
template <typename W>
bool fixedOverlapBeyondSharedEdge(const FixedStarEntry<W>& s, const Offset& w, const Offset& sThird,
                                  const Offset& tThird) {
  if (dotSign<W>(s.normal, tThird) != 0) return false;
  return projectedSign<W>(w, sThird, s.axis) == projectedSign<W>(w, tThird, s.axis);
}

// trianglesOverlapBeyondSharedVertex for s = (v, a, b), t = (v, c, d).
template <typename W>
bool fixedOverlapBeyondSharedVertex(const FixedStarEntry<W>& s, const FixedStarEntry<W>& t) {
  const Offset &a = s.next, &b = s.previous, &c = t.next, &d = t.previous;
  const int sc = dotSign<W>(s.normal, c), sd = dotSign<W>(s.normal, d);
  if (sc == sd && sc != 0) return false;
  const int axis = s.axis;
  const int sigmaS = signOfWide<W>(s.normal[axis]);
  auto inWedgeS = [&](const Offset& x) {
    return projectedSign<W>(a, x, axis) * sigmaS >= 0 && projectedSign<W>(x, b, axis) * sigmaS >= 0;
  };
  if (sc == 0 && sd == 0) {
    // Coplanar wedges as arcs of directions (see ExactSigns).
    const int sigmaT = signOfWide<W>(t.normal[axis]);
    auto inWedgeT = [&](const Offset& x) {
      return projectedSign<W>(c, x, axis) * sigmaT >= 0 && projectedSign<W>(x, d, axis) * sigmaT >= 0;
    };
    return inWedgeT(sigmaS > 0 ? a : b) || inWedgeS(sigmaT > 0 ? c : d);
  }
  if (sc == 0) return inWedgeS(c);
  if (sd == 0) return inWedgeS(d);
  const int e1 = dotSign<W>(t.normal, a), e2 = -dotSign<W>(t.normal, b);
  return e1 * sd >= 0 && e2 * sd >= 0;
}

// A triangle around a vertex v, as the rotation (v, next, previous).
struct StarEntry {
  int32_t triangle, next, previous;
};

// Calls test(i, j, sharedEdgeEnd) for the pairs of `around` that v is the
// smallest shared vertex of (sharedEdgeEnd: the other shared vertex, or -1),
// recording duplicates and the pairs for which test returns true.
template <typename PairTest>
void forEachPairAtVertex(const std::vector<StarEntry>& around, int32_t v, PairResults& result, size_t maxListed,
                         const PairTest& test) {
  for (size_t i = 0; i < around.size(); ++i) {
    const StarEntry& s = around[i];
    for (size_t j = i + 1; j < around.size(); ++j) {
      const StarEntry& t = around[j];
      const bool nextShared = s.next == t.next || s.next == t.previous;
      const bool previousShared = s.previous == t.next || s.previous == t.previous;
      if ((nextShared && s.next < v) || (previousShared && s.previous < v)) continue;  // tested at a smaller vertex
      ++result.candidates;
      if (nextShared && previousShared) {
        recordIntersection(result, s.triangle, t.triangle, true, maxListed);
        continue;
      }
      const int32_t sharedEdgeEnd = nextShared ? s.next : (previousShared ? s.previous : -1);
      if (test(i, j, sharedEdgeEnd)) recordIntersection(result, s.triangle, t.triangle, false, maxListed);
    }
  }
}

template <typename W>
void testFixedStar(const std::vector<StarEntry>& around, std::vector<FixedStarEntry<W>>& entries, int32_t v,
                   PairResults& result, size_t maxListed) {
  for (auto& entry : entries) prepareFixedEntry(entry);
  forEachPairAtVertex(around, v, result, maxListed, [&](size_t i, size_t j, int32_t w) {
    const FixedStarEntry<W>&s = entries[i], &t = entries[j];
    if (w < 0) return fixedOverlapBeyondSharedVertex(s, t);
    const bool sNext = around[i].next == w;
    return fixedOverlapBeyondSharedEdge(s, sNext ? s.next : s.previous, sNext ? s.previous : s.next,
                                        around[j].next == w ? t.previous : t.next);
  });
}

// Pairs that share a vertex, each tested once: at the smallest vertex they
// share, in that vertex's star.
struct StarScratch {
  std::vector<StarEntry> around;
  std::vector<verify_detail::TrianglePlane> planes;
  std::vector<FixedStarEntry<int64_t>> narrow;
  std::vector<FixedStarEntry<__int128>> wide;
};

void testPairsAroundVertex(const SurfaceMesh& mesh, const verify_detail::ExactSigns& signs,
                           const std::vector<uint8_t>& degenerate, std::span<const int32_t> star, int32_t v,
                           StarScratch& scratch, PairResults& result, size_t maxListed) {
  auto& around = scratch.around;
  around.clear();
  for (const int32_t t : star) {
    if (degenerate[t]) continue;
    // The triangle as (v, next, previous), a rotation.
    const auto& c = mesh.triangles[t];
    const int i = c[0] == v ? 0 : (c[1] == v ? 1 : 2);
    around.push_back({t, c[(i + 1) % 3], c[(i + 2) % 3]});
  }
  if (around.size() < 2) return;
  const auto& P = mesh.vertices;
  if (signs.fixedPoint()) {
    // Exact integer offsets from v, divided by their common power of two
    // (every sign below is homogeneous in them).
    const Offset origin = signs.fixedCoordinates(P[v]);
    auto& narrow = scratch.narrow;
    narrow.resize(around.size());
    uint64_t bits = 0;
    for (size_t i = 0; i < around.size(); ++i) {
      const Offset n = signs.fixedCoordinates(P[around[i].next]), p = signs.fixedCoordinates(P[around[i].previous]);
      for (int k = 0; k < 3; ++k) {
        narrow[i].next[k] = n[k] - origin[k];
        narrow[i].previous[k] = p[k] - origin[k];
        bits |= static_cast<uint64_t>(std::abs(narrow[i].next[k]));
        bits |= static_cast<uint64_t>(std::abs(narrow[i].previous[k]));
      }
    }
    const int shift = bits == 0 ? 0 : std::countr_zero(bits);
    for (auto& entry : narrow) {
      for (int k = 0; k < 3; ++k) {
        entry.next[k] >>= shift;
        entry.previous[k] >>= shift;
      }
    }
    if ((bits >> shift) < (uint64_t{1} << 20)) {
      testFixedStar(around, narrow, v, result, maxListed);
    } else {
      auto& wide = scratch.wide;
      wide.resize(around.size());
      for (size_t i = 0; i < around.size(); ++i) {
        wide[i].next = narrow[i].next;
        wide[i].previous = narrow[i].previous;
      }
      testFixedStar(around, wide, v, result, maxListed);
    }
    return;
  }
  auto& planes = scratch.planes;
  planes.resize(around.size());
  for (size_t i = 0; i < around.size(); ++i) {
    planes[i] = verify_detail::TrianglePlane(P[v], P[around[i].next], P[around[i].previous]);
    signs.preparePlane(planes[i]);
  }
  forEachPairAtVertex(around, v, result, maxListed, [&](size_t i, size_t j, int32_t w) {
    const StarEntry &s = around[i], &t = around[j];
    if (w < 0) {
      return signs.trianglesOverlapBeyondSharedVertex(planes[i], planes[j], P[v], P[s.next], P[s.previous],
                                                      P[t.next], P[t.previous]);
    }
    const int32_t sThird = s.next == w ? s.previous : s.next, tThird = t.next == w ? t.previous : t.next;
    return signs.trianglesOverlapBeyondSharedEdge(planes[i], P[v], P[w], P[sThird], P[tThird]);
  });
}

// A triangle of a cell, prepared for the pair tests of that cell (cell
// range and plane when first needed).
struct CellEntry {
  int32_t triangle;
  std::array<int32_t, 3> corners;
  Vec3 low, high;
  std::array<int64_t, 3> lowCell, highCell;
  bool rangeReady, planeReady;
};

// Triangle flags of the intersection search.
constexpr uint8_t kDegenerate = 1;
// A cell range of more than this many cells: the pairs of the triangle are
// gathered from its cells (testLargeTrianglePairs) rather than found cell by
// cell, where finding the first common cell could cost the range's volume.
constexpr uint8_t kLarge = 2;
constexpr int64_t kLargeRangeCells = 27;

// Pairs of small triangles without a shared vertex whose bounding boxes
// overlap, each tested in the first cell (linear index) that lists both.
void testPairsInCell(const SurfaceMesh& mesh, const TriangleGrid& grid, const verify_detail::ExactSigns& signs,
                     const std::vector<uint8_t>& flags, int64_t cell, std::vector<CellEntry>& entries,
                     std::vector<verify_detail::TrianglePlane>& planes, PairResults& result, size_t maxListed) {
  const auto listed = grid.trianglesInCell(cell);
  if (listed.size() < 2) return;
  const auto& P = mesh.vertices;
  entries.clear();
  for (const int32_t t : listed) {
    if (flags[t] != 0) continue;  // degenerate, or large (testLargeTrianglePairs)
    CellEntry entry;
    entry.triangle = t;
    entry.corners = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      const double a = P[entry.corners[0]][k], b = P[entry.corners[1]][k], c = P[entry.corners[2]][k];
      entry.low[k] = std::min({a, b, c});
      entry.high[k] = std::max({a, b, c});
    }
    entry.rangeReady = entry.planeReady = false;
    entries.push_back(entry);
  }
  if (entries.size() < 2) return;
  planes.resize(entries.size());
  const std::array<int64_t, 3> here{cell % grid.cells()[0], (cell / grid.cells()[0]) % grid.cells()[1],
                                    cell / (grid.cells()[0] * grid.cells()[1])};
  auto plane = [&](size_t i) -> const verify_detail::TrianglePlane& {
    if (!entries[i].planeReady) {
      const auto& c = entries[i].corners;
      planes[i] = verify_detail::TrianglePlane(P[c[0]], P[c[1]], P[c[2]]);
      signs.preparePlane(planes[i]);
      entries[i].planeReady = true;
    }
    return planes[i];
  };
  auto range = [&](CellEntry& entry) {
    if (!entry.rangeReady) {
      grid.paddedCellRange(entry.low, entry.high, entry.lowCell, entry.highCell);
      entry.rangeReady = true;
    }
  };
  for (size_t i = 0; i < entries.size(); ++i) {
    CellEntry& s = entries[i];
    for (size_t j = i + 1; j < entries.size(); ++j) {
      CellEntry& t = entries[j];
      if (s.high[0] < t.low[0] || t.high[0] < s.low[0] || s.high[1] < t.low[1] || t.high[1] < s.low[1] ||
          s.high[2] < t.low[2] || t.high[2] < s.low[2]) {
        continue;
      }
      bool sharesVertex = false;
      for (int a = 0; a < 3; ++a) {
        sharesVertex = sharesVertex || s.corners[a] == t.corners[0] || s.corners[a] == t.corners[1] ||
                       s.corners[a] == t.corners[2];
      }
      if (sharesVertex) continue;  // tested around the vertex
      // Both are listed only within the intersection of their cell ranges;
      // its lowest corner is the first cell in linear order, and when that
      // is not this cell, the earlier cells of the range are looked up.
      range(s);
      range(t);
      std::array<int64_t, 3> first{}, last{};
      for (int k = 0; k < 3; ++k) {
        first[k] = std::max(s.lowCell[k], t.lowCell[k]);
        last[k] = std::min(s.highCell[k], t.highCell[k]);
      }
      if (first != here) {
        bool earlier = false;
        for (int64_t z = first[2]; z <= here[2] && !earlier; ++z) {
          for (int64_t y = first[1]; y <= last[1] && !earlier; ++y) {
            for (int64_t x = first[0]; x <= last[0]; ++x) {
              const int64_t index = grid.cellIndex(x, y, z);
              if (index >= cell) break;
              if (grid.listsTriangle(index, s.triangle) && grid.listsTriangle(index, t.triangle)) {
                earlier = true;
                break;
              }
            }
          }
        }
        if (earlier) continue;
      }
      ++result.candidates;
      if (signs.trianglesIntersect(plane(i), plane(j))) {
        recordIntersection(result, s.triangle, t.triangle, false, maxListed);
      }
    }
  }
}

// The pairs without a shared vertex of a large triangle s with the small
// triangles and the later large ones, gathered from the cells of s.
void testLargeTrianglePairs(const SurfaceMesh& mesh, const TriangleGrid& grid, const verify_detail::ExactSigns& signs,
                            const std::vector<uint8_t>& flags, int32_t s, std::vector<int64_t>& cells,
                            std::vector<int32_t>& others, PairResults& result, size_t maxListed) {
  const auto& P = mesh.vertices;
  const auto& S = mesh.triangles[s];
  cells.clear();
  grid.cellsOfTriangle(mesh, s, cells);
  others.clear();
  for (const int64_t cell : cells) {
    for (const int32_t t : grid.trianglesInCell(cell)) {
      if (t != s && (flags[t] & kDegenerate) == 0 && ((flags[t] & kLarge) == 0 || t > s)) others.push_back(t);
    }
  }
  std::sort(others.begin(), others.end());
  others.erase(std::unique(others.begin(), others.end()), others.end());
  Vec3 low, high;
  for (int k = 0; k < 3; ++k) {
    low[k] = std::min({P[S[0]][k], P[S[1]][k], P[S[2]][k]});
    high[k] = std::max({P[S[0]][k], P[S[1]][k], P[S[2]][k]});
  }
  verify_detail::TrianglePlane sPlane(P[S[0]], P[S[1]], P[S[2]]);
  signs.preparePlane(sPlane);
  for (const int32_t t : others) {
    const auto& T = mesh.triangles[t];
    bool apart = false;
    for (int k = 0; k < 3 && !apart; ++k) {
      apart = std::max({P[T[0]][k], P[T[1]][k], P[T[2]][k]}) < low[k] ||
              high[k] < std::min({P[T[0]][k], P[T[1]][k], P[T[2]][k]});
    }
    if (apart) continue;
    bool sharesVertex = false;
    for (const int32_t a : S) sharesVertex = sharesVertex || a == T[0] || a == T[1] || a == T[2];
    if (sharesVertex) continue;  // tested around the vertex
    ++result.candidates;
    verify_detail::TrianglePlane tPlane(P[T[0]], P[T[1]], P[T[2]]);
    signs.preparePlane(tPlane);
    if (signs.trianglesIntersect(sPlane, tPlane)) {
      recordIntersection(result, std::min(s, t), std::max(s, t), false, maxListed);
    }
  }
}

}  // namespace

IntersectionStats checkSelfIntersections(const SurfaceMesh& mesh, const TriangleGrid& grid,
                                         const MeshCheckOptions& options) {
  return checkSelfIntersections(mesh, grid, VertexStars::build(mesh), options);
}

IntersectionStats checkSelfIntersections(const SurfaceMesh& mesh, const TriangleGrid& grid, const VertexStars& stars,
                                         const MeshCheckOptions& options) {
  const std::vector<uint8_t> degenerate = degenerateFlags(mesh);
  const auto signs = verify_detail::ExactSigns::forMesh(mesh);
  const auto triangleCount = static_cast<int64_t>(mesh.triangles.size());
  std::vector<uint8_t> flags(degenerate.size());
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, triangleCount, 16384), [&](const auto& range) {
    for (int64_t t = range.begin(); t < range.end(); ++t) {
      if (degenerate[t]) {
        flags[t] = kDegenerate;
        continue;
      }
      const auto& c = mesh.triangles[t];
      Vec3 low, high;
      for (int k = 0; k < 3; ++k) {
        low[k] = std::min({mesh.vertices[c[0]][k], mesh.vertices[c[1]][k], mesh.vertices[c[2]][k]});
        high[k] = std::max({mesh.vertices[c[0]][k], mesh.vertices[c[1]][k], mesh.vertices[c[2]][k]});
      }
      std::array<int64_t, 3> lowCell, highCell;
      grid.paddedCellRange(low, high, lowCell, highCell);
      const int64_t cells =
          (highCell[0] - lowCell[0] + 1) * (highCell[1] - lowCell[1] + 1) * (highCell[2] - lowCell[2] + 1);
      flags[t] = cells > kLargeRangeCells ? kLarge : 0;
    }
  });
  std::vector<int32_t> large;
  for (int64_t t = 0; t < triangleCount; ++t) {
    if (flags[t] == kLarge) large.push_back(static_cast<int32_t>(t));
  }
  // Fixed work units (vertex chunks, cell chunks, chunks of large
  // triangles); the counts are sums and the listed pairs the smallest ones,
  // so the result does not depend on the scheduling.
  const int64_t vertexCount = stars.vertexCount();
  const int64_t vertexChunks = (vertexCount + kChunk - 1) / kChunk;
  const int64_t cellCount = grid.cells()[0] * grid.cells()[1] * grid.cells()[2];
  constexpr int64_t kCellChunk = 4096, kLargeChunk = 64;
  const int64_t cellChunks = (cellCount + kCellChunk - 1) / kCellChunk;
  const auto largeCount = static_cast<int64_t>(large.size());
  const int64_t largeChunks = (largeCount + kLargeChunk - 1) / kLargeChunk;
  std::vector<PairResults> results(static_cast<size_t>(vertexChunks + cellChunks + largeChunks));
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, vertexChunks + cellChunks + largeChunks, 1), [&](const auto& range) {
    StarScratch starScratch;
    std::vector<CellEntry> entries;
    std::vector<verify_detail::TrianglePlane> planes;
    std::vector<int64_t> cells;
    std::vector<int32_t> others;
    for (int64_t chunk = range.begin(); chunk < range.end(); ++chunk) {
      PairResults& result = results[static_cast<size_t>(chunk)];
      if (chunk < vertexChunks) {
        const int64_t last = std::min(vertexCount, (chunk + 1) * kChunk);
        for (int64_t v = chunk * kChunk; v < last; ++v) {
          testPairsAroundVertex(mesh, signs, degenerate, stars.around(static_cast<int32_t>(v)),
                                static_cast<int32_t>(v), starScratch, result, options.maxListed);
        }
      } else if (chunk < vertexChunks + cellChunks) {
        const int64_t cellChunk = chunk - vertexChunks;
        const int64_t last = std::min(cellCount, (cellChunk + 1) * kCellChunk);
        for (int64_t cell = cellChunk * kCellChunk; cell < last; ++cell) {
          testPairsInCell(mesh, grid, signs, flags, cell, entries, planes, result, options.maxListed);
        }
      } else {
        const int64_t largeChunk = chunk - vertexChunks - cellChunks;
        const int64_t last = std::min(largeCount, (largeChunk + 1) * kLargeChunk);
        for (int64_t i = largeChunk * kLargeChunk; i < last; ++i) {
          testLargeTrianglePairs(mesh, grid, signs, flags, large[static_cast<size_t>(i)], cells, others, result,
                                 options.maxListed);
        }
      }
      keepSmallest(result.listed, options.maxListed);
    }
  });
  IntersectionStats stats;
  for (const PairResults& result : results) {
    stats.candidatePairs += result.candidates;
    stats.intersectingPairs += result.intersecting;
    stats.duplicateTriangles += result.duplicates;
    stats.listed.insert(stats.listed.end(), result.listed.begin(), result.listed.end());
  }
  keepSmallest(stats.listed, options.maxListed);
  return stats;
}

QualityStats measureQuality(const SurfaceMesh& mesh) {
  const auto triangleCount = static_cast<int64_t>(mesh.triangles.size());
  const int64_t chunks = (triangleCount + kChunk - 1) / kChunk;
  struct ChunkResult {
    std::array<int64_t, 12> histogram{};
    double smallest = 180, sum = 0;
    int64_t count = 0;
  };
  std::vector<ChunkResult> results(static_cast<size_t>(chunks));
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, chunks, 1), [&](const auto& range) {
    for (int64_t chunk = range.begin(); chunk < range.end(); ++chunk) {
      ChunkResult& result = results[chunk];
      for (int64_t t = chunk * kChunk; t < std::min(triangleCount, (chunk + 1) * kChunk); ++t) {
        const auto& v = mesh.triangles[t];
        if (repeatsVertex(v)) continue;
        double minAngle = 180;
        for (int i = 0; i < 3; ++i) {
          const Vec3& o = mesh.vertices[v[i]];
          const Vec3& p = mesh.vertices[v[(i + 1) % 3]];
          const Vec3& q = mesh.vertices[v[(i + 2) % 3]];
          const Vec3 a{p[0] - o[0], p[1] - o[1], p[2] - o[2]}, b{q[0] - o[0], q[1] - o[1], q[2] - o[2]};
          const Vec3 cross{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
          const double sine = std::sqrt(cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]);
          const double cosine = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
          minAngle = std::min(minAngle, std::atan2(sine, cosine) * 180.0 / std::numbers::pi);
        }
        if (minAngle <= 0) continue;  // degenerate: counted by the degeneracy check
        ++result.histogram[std::min<size_t>(11, static_cast<size_t>(minAngle / 5.0))];
        result.smallest = std::min(result.smallest, minAngle);
        result.sum += minAngle;
        ++result.count;
      }
    }
  });
  QualityStats stats;
  double sum = 0, smallest = 180;
  int64_t count = 0;
  for (const ChunkResult& result : results) {
    for (size_t b = 0; b < 12; ++b) stats.minAngleHistogram[b] += result.histogram[b];
    sum += result.sum;
    count += result.count;
    smallest = std::min(smallest, result.smallest);
  }
  stats.smallestAngle = count > 0 ? smallest : 0;
  stats.meanMinAngle = count > 0 ? sum / static_cast<double>(count) : 0;
  return stats;
}

void checkTriangles(const SurfaceMesh& mesh, const MeshCheckOptions& options, MeshCheckStats& stats) {
  const std::vector<uint8_t> degenerate = degenerateFlags(mesh);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& labels = mesh.triangleLabels[t];
    if (labels[0] >= labels[1] || labels[0] < -1) {
      ++stats.badLabelTriangles;
      if (stats.listedBadLabels.size() < options.maxListed) stats.listedBadLabels.push_back(static_cast<int32_t>(t));
    }
    if (degenerate[t]) {
      ++stats.degenerateTriangles;
      if (stats.listedDegenerate.size() < options.maxListed) stats.listedDegenerate.push_back(static_cast<int32_t>(t));
    }
  }
}

MeshCheckStats checkMesh(const SurfaceMesh& mesh, const TriangleGrid& grid, const MeshCheckOptions& options) {
  validateMeshIndices(mesh);
  MeshCheckStats stats;
  checkTriangles(mesh, options, stats);
  const VertexStars stars = VertexStars::build(mesh);
  stats.edges = checkEdges(mesh, stars, options);
  stats.intersections = checkSelfIntersections(mesh, grid, stars, options);
  stats.quality = measureQuality(mesh);
  return stats;
}

}  // namespace grainmesh
