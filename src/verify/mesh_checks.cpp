#include "grainmesh/verify/mesh_checks.hpp"

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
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

// Classifies one edge from its uses (see the header); sets `windingError`.
EdgeKind classifyEdge(const EdgeUse* uses, size_t n, const SurfaceMesh& mesh, bool& windingError) {
  windingError = false;
  if (n == 1) return EdgeKind::kOpen;
  // Each label must occur in exactly two of the triangles.
  struct LabelUse {
    int32_t label;
    int count;
    int first, second;  // indices into uses
  };
  std::vector<LabelUse> labels;
  labels.reserve(2 * n);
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

// The bounding box of triangle t meets the box [low, high] (exact comparisons).
bool boxOverlaps(const SurfaceMesh& mesh, const Vec3& low, const Vec3& high, const std::array<int32_t, 3>& t) {
  for (int k = 0; k < 3; ++k) {
    const double a = mesh.vertices[t[0]][k], b = mesh.vertices[t[1]][k], c = mesh.vertices[t[2]][k];
    if (std::max({a, b, c}) < low[k] || high[k] < std::min({a, b, c})) return false;
  }
  return true;
}

// Exact test of a pair of non-degenerate triangles, allowing contact only at
// the vertices they share by index.
bool pairIntersects(const verify_detail::ExactSigns& signs, const SurfaceMesh& mesh, const std::array<int32_t, 3>& s, const std::array<int32_t, 3>& t,
                    bool& duplicate) {
  duplicate = false;
  int shared = 0;
  int sharedInS[3] = {-1, -1, -1};  // position in t of each corner of s
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (s[i] == t[j]) {
        sharedInS[i] = j;
        ++shared;
      }
    }
  }
  const auto& P = mesh.vertices;
  if (shared == 3) {
    duplicate = true;
    return true;
  }
  if (shared == 0) return signs.trianglesIntersectFast(P[s[0]], P[s[1]], P[s[2]], P[t[0]], P[t[1]], P[t[2]]);
  if (shared == 2) {
    int sOther = 0;
    while (sharedInS[sOther] >= 0) ++sOther;
    int tOther = 0;
    while (t[tOther] == s[(sOther + 1) % 3] || t[tOther] == s[(sOther + 2) % 3]) ++tOther;
    return signs.trianglesOverlapBeyondSharedEdgeFast(P[s[(sOther + 1) % 3]], P[s[(sOther + 2) % 3]], P[s[sOther]],
                                                P[t[tOther]]);
  }
  int sShared = 0;
  while (sharedInS[sShared] < 0) ++sShared;
  const int tShared = sharedInS[sShared];
  return signs.trianglesOverlapBeyondSharedVertexFast(P[s[sShared]], P[s[(sShared + 1) % 3]], P[s[(sShared + 2) % 3]],
                                                P[t[(tShared + 1) % 3]], P[t[(tShared + 2) % 3]]);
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

EdgeCheckStats checkEdges(const SurfaceMesh& mesh, const MeshCheckOptions& options) {
  std::vector<EdgeUse> uses;
  uses.reserve(3 * mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& v = mesh.triangles[t];
    if (repeatsVertex(v)) continue;  // reported as degenerate; its edges are meaningless
    for (int i = 0; i < 3; ++i) {
      const int32_t a = v[i], b = v[(i + 1) % 3];
      const uint64_t low = static_cast<uint32_t>(std::min(a, b)), high = static_cast<uint32_t>(std::max(a, b));
      uses.push_back({(low << 32) | high, static_cast<int32_t>(t), static_cast<int8_t>(a < b ? 1 : -1)});
    }
  }
  tbb::parallel_sort(uses.begin(), uses.end());
  EdgeCheckStats stats;
  std::vector<int32_t> boundaryDegree(mesh.vertices.size(), 0);
  for (size_t begin = 0; begin < uses.size();) {
    size_t end = begin + 1;
    while (end < uses.size() && uses[end].key == uses[begin].key) ++end;
    const size_t n = end - begin;
    bool windingError = false;
    const EdgeKind kind = classifyEdge(uses.data() + begin, n, mesh, windingError);
    const EdgeRecord record{static_cast<int32_t>(uses[begin].key >> 32),
                            static_cast<int32_t>(uses[begin].key & 0xffffffffu), static_cast<int32_t>(n)};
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
        ++boundaryDegree[record.v0];
        ++boundaryDegree[record.v1];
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
  for (int32_t degree : boundaryDegree) stats.boundaryVertices += (degree != 0 && degree != 2) ? 1 : 0;
  return stats;
}

IntersectionStats checkSelfIntersections(const SurfaceMesh& mesh, const TriangleGrid& grid,
                                         const MeshCheckOptions& options) {
  const std::vector<uint8_t> degenerate = degenerateFlags(mesh);
  // Triangles are visited cell by cell (each in the first cell that lists
  // it), so the data of nearby triangles is in cache whatever the order of
  // the triangle array; the counts are sums and the listed pairs the smallest
  // ones, so the result does not depend on the visiting order.
  const int64_t cellCount = grid.cells()[0] * grid.cells()[1] * grid.cells()[2];
  constexpr int64_t kCellChunk = 4096;
  const int64_t chunks = (cellCount + kCellChunk - 1) / kCellChunk;
  struct ChunkResult {
    int64_t candidates = 0, intersecting = 0, duplicates = 0;
    std::vector<TrianglePair> listed;
  };
  auto pairLess = [](const TrianglePair& x, const TrianglePair& y) {
    return x.first != y.first ? x.first < y.first : x.second < y.second;
  };
  // Keeps the `limit` smallest pairs of `pairs`, ascending.
  auto keepSmallest = [&](std::vector<TrianglePair>& pairs, size_t limit) {
    std::sort(pairs.begin(), pairs.end(), pairLess);
    if (pairs.size() > limit) pairs.resize(limit);
  };
  std::vector<ChunkResult> results(static_cast<size_t>(chunks));
  const auto signs = verify_detail::ExactSigns::forMesh(mesh);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, chunks, 1), [&](const auto& range) {
    std::vector<int64_t> cells;
    std::vector<int32_t> candidates;
    for (int64_t chunk = range.begin(); chunk < range.end(); ++chunk) {
      ChunkResult& result = results[chunk];
      for (int64_t home = chunk * kCellChunk; home < std::min(cellCount, (chunk + 1) * kCellChunk); ++home) {
        for (const int32_t s : grid.trianglesInCell(home)) {
          if (degenerate[s]) continue;
          cells.clear();
          grid.cellsOfTriangle(mesh, s, cells);
          if (cells.empty() || cells.front() != home) continue;  // visited in its first cell
          const auto& corners = mesh.triangles[s];
          Vec3 low, high;
          for (int k = 0; k < 3; ++k) {
            low[k] = std::min({mesh.vertices[corners[0]][k], mesh.vertices[corners[1]][k], mesh.vertices[corners[2]][k]});
            high[k] = std::max({mesh.vertices[corners[0]][k], mesh.vertices[corners[1]][k], mesh.vertices[corners[2]][k]});
          }
          // Later triangles of the cells, each once (sort + unique: the
          // lists are short, a per-triangle mailbox would be a cache miss).
          candidates.clear();
          for (int64_t cell : cells) {
            const auto listed = grid.trianglesInCell(cell);
            auto first = std::upper_bound(listed.begin(), listed.end(), s);
            candidates.insert(candidates.end(), first, listed.end());
          }
          std::sort(candidates.begin(), candidates.end());
          candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
          for (int32_t t : candidates) {
            if (degenerate[t] || !boxOverlaps(mesh, low, high, mesh.triangles[t])) continue;
            ++result.candidates;
            bool duplicate = false;
            if (!pairIntersects(signs, mesh, corners, mesh.triangles[t], duplicate)) continue;
            ++result.intersecting;
            result.duplicates += duplicate ? 1 : 0;
            result.listed.push_back({s, t});
            if (result.listed.size() > 2 * options.maxListed + 64) keepSmallest(result.listed, options.maxListed);
          }
        }
      }
      keepSmallest(result.listed, options.maxListed);
    }
  });
  IntersectionStats stats;
  for (const ChunkResult& result : results) {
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
  stats.edges = checkEdges(mesh, options);
  stats.intersections = checkSelfIntersections(mesh, grid, options);
  stats.quality = measureQuality(mesh);
  return stats;
}

}  // namespace grainmesh
