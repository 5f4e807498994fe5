#include "grainmesh/mesh/topology.hpp"

#include <sys/mman.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <tuple>

namespace grainmesh {
namespace {

// A vector of `count` copies of `value` whose pages are requested as
// transparent huge pages before they are first touched (page faults dominate
// otherwise on large meshes).
template <class T>
std::vector<T> largeVector(size_t count, const T& value) {
  std::vector<T> vector;
  vector.reserve(count);
  constexpr uintptr_t kHugePage = uintptr_t{2} << 20;
  const size_t bytes = vector.capacity() * sizeof(T);
  if (bytes >= 2 * kHugePage) {
    const auto begin = reinterpret_cast<uintptr_t>(vector.data());
    const uintptr_t alignedBegin = (begin + kHugePage - 1) & ~(kHugePage - 1);
    const uintptr_t alignedEnd = (begin + bytes) & ~(kHugePage - 1);
    if (alignedEnd > alignedBegin) {
      ::madvise(reinterpret_cast<void*>(alignedBegin), alignedEnd - alignedBegin, MADV_HUGEPAGE);  // a hint only
    }
  }
  vector.resize(count, value);
  return vector;
}

// A mesh edge with three or more triangles. Most have exactly three; the
// rest keep their full list in `extra`.
struct CurveEdge {
  int32_t a = 0, b = 0;  // a < b
  std::array<int32_t, 3> triangles{};
  uint32_t triangleCount = 0;
  int64_t extra = -1;  // index into the extra triangle lists, for more than three
};

struct EdgeScan {
  TopologyChecks counts;
  std::vector<CurveEdge> curveEdges;
  std::vector<std::vector<int32_t>> extraTriangles;
};

// Vertex -> incident triangles (in no particular order).
struct Incidence {
  std::vector<uint32_t> offsets;
  std::vector<int32_t> triangles;
};

Incidence buildIncidence(const SurfaceMesh& mesh) {
  const size_t vertexCount = mesh.vertices.size(), triangleCount = mesh.triangles.size();
  if (3 * triangleCount >= std::numeric_limits<uint32_t>::max()) {
    throw std::length_error("analyzeTopology: more than 2^32 triangle corners");
  }
  // Count into offsets[v + 1], prefix-sum, then fill with offsets[v] as the
  // cursor (which ends as offsets[v + 1]), shifting back afterwards.
  Incidence incidence;
  incidence.offsets = largeVector<uint32_t>(vertexCount + 1, 0);
  auto& offsets = incidence.offsets;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, triangleCount, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t t = range.begin(); t != range.end(); ++t)
      for (int32_t v : mesh.triangles[t])
        std::atomic_ref<uint32_t>(offsets[static_cast<size_t>(v) + 1]).fetch_add(1, std::memory_order_relaxed);
  });
  std::partial_sum(offsets.begin(), offsets.end(), offsets.begin());
  incidence.triangles = largeVector<int32_t>(offsets.back(), 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, triangleCount, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t t = range.begin(); t != range.end(); ++t) {
      for (int32_t v : mesh.triangles[t]) {
        const uint32_t slot =
            std::atomic_ref<uint32_t>(offsets[static_cast<size_t>(v)]).fetch_add(1, std::memory_order_relaxed);
        incidence.triangles[slot] = static_cast<int32_t>(t);
      }
    }
  });
  for (size_t v = vertexCount; v > 0; --v) offsets[v] = offsets[v - 1];
  offsets[0] = 0;
  return incidence;
}

// Concurrent union-find over an int32 array (the facet id array, reused):
// roots only ever link under smaller roots, so each component's root is its
// smallest member whatever the order of the unions.
class ConcurrentUnionFind {
 public:
  explicit ConcurrentUnionFind(std::vector<int32_t>& parent) : parent_(parent) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, parent.size(), 1 << 16), [&](const tbb::blocked_range<size_t>& range) {
      for (size_t i = range.begin(); i != range.end(); ++i) parent_[i] = static_cast<int32_t>(i);
    });
  }
  int32_t find(int32_t x) {
    for (;;) {
      int32_t p = at(x).load(std::memory_order_acquire);
      if (p == x) return x;
      const int32_t grandparent = at(p).load(std::memory_order_acquire);
      // Path halving; a failed exchange only means someone else shortened it.
      if (grandparent != p) at(x).compare_exchange_weak(p, grandparent);
      x = grandparent;
    }
  }
  void unite(int32_t a, int32_t b) {
    for (;;) {
      a = find(a);
      b = find(b);
      if (a == b) return;
      if (a < b) std::swap(a, b);  // link the larger root under the smaller
      int32_t expected = a;
      if (at(a).compare_exchange_strong(expected, b)) return;
    }
  }

 private:
  std::atomic_ref<int32_t> at(int32_t i) { return std::atomic_ref<int32_t>(parent_[static_cast<size_t>(i)]); }
  std::vector<int32_t>& parent_;
};

void addCounts(TopologyChecks& total, const TopologyChecks& part) {
  total.manifoldEdges += part.manifoldEdges;
  total.curveEdges += part.curveEdges;
  total.openEdges += part.openEdges;
  total.foldEdges += part.foldEdges;
  total.misorientedEdges += part.misorientedEdges;
}

std::vector<int32_t> unionSorted(std::vector<int32_t> values) {
  std::sort(values.begin(), values.end());
  values.erase(std::unique(values.begin(), values.end()), values.end());
  return values;
}

bool sameLabels(const std::array<int32_t, 2>& p, const std::array<int32_t, 2>& q) {
  return p[0] == q[0] && p[1] == q[1];
}

// Every mesh edge classified once, at its smaller vertex: the edges (v, w > v)
// of v's triangles, grouped by w. Manifold edges join their triangles' facets.
std::vector<CurveEdge> scanEdges(const SurfaceMesh& mesh, const Incidence& incidence, ConcurrentUnionFind& components,
                                 TopologyChecks& checks, std::vector<std::vector<int32_t>>& extraTriangles) {
  const auto& triangles = mesh.triangles;
  const auto& labels = mesh.triangleLabels;
  struct Spoke {
    int32_t other;     // w
    int32_t triangle;  // incident triangle
    bool forward;      // the triangle runs the edge as v -> w
    bool operator<(const Spoke& s) const { return std::tie(other, triangle) < std::tie(s.other, s.triangle); }
  };
  tbb::enumerable_thread_specific<EdgeScan> scans;
  // Vertices are visited in triangle order (each claimed by whichever
  // triangle reaches it first), which keeps the incident triangles in cache;
  // the results do not depend on the order.
  std::vector<uint8_t> claimed = largeVector<uint8_t>(mesh.vertices.size(), 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, triangles.size(), 4096), [&](const tbb::blocked_range<size_t>& range) {
    EdgeScan& scan = scans.local();
    if (scan.curveEdges.capacity() == 0) scan.curveEdges.reserve(triangles.size() / 32 + 16);
    std::vector<Spoke> spokes;
    for (size_t corner = 3 * range.begin(); corner != 3 * range.end(); ++corner) {
      const int32_t v = triangles[corner / 3][corner % 3];
      const auto vertex = static_cast<size_t>(v);
      std::atomic_ref<uint8_t> claim(claimed[vertex]);
      if (claim.load(std::memory_order_relaxed) || claim.exchange(1, std::memory_order_relaxed)) continue;
      spokes.clear();
      for (uint32_t i = incidence.offsets[vertex]; i < incidence.offsets[vertex + 1]; ++i) {
        const int32_t t = incidence.triangles[i];
        const auto& triangle = triangles[static_cast<size_t>(t)];
        const int k = triangle[0] == v ? 0 : (triangle[1] == v ? 1 : 2);
        const int32_t next = triangle[(k + 1) % 3], previous = triangle[(k + 2) % 3];
        if (next > v) spokes.push_back({next, t, true});
        if (previous > v) spokes.push_back({previous, t, false});
      }
      std::sort(spokes.begin(), spokes.end());
      for (size_t begin = 0; begin < spokes.size();) {
        size_t end = begin + 1;
        while (end < spokes.size() && spokes[end].other == spokes[begin].other) ++end;
        const size_t count = end - begin;
        if (count == 1) {
          ++scan.counts.openEdges;
        } else if (count == 2) {
          const Spoke& p = spokes[begin];
          const Spoke& q = spokes[begin + 1];
          if (!sameLabels(labels[static_cast<size_t>(p.triangle)], labels[static_cast<size_t>(q.triangle)])) {
            ++scan.counts.foldEdges;
          } else {
            ++scan.counts.manifoldEdges;
            if (p.forward == q.forward) ++scan.counts.misorientedEdges;
            components.unite(p.triangle, q.triangle);
          }
        } else {
          ++scan.counts.curveEdges;
          CurveEdge edge;
          edge.a = v;
          edge.b = spokes[begin].other;
          edge.triangleCount = static_cast<uint32_t>(count);
          for (size_t k = 0; k < 3; ++k) edge.triangles[k] = spokes[begin + k].triangle;
          if (count > 3) {
            edge.extra = static_cast<int64_t>(scan.extraTriangles.size());
            std::vector<int32_t> all;
            for (size_t k = begin; k < end; ++k) all.push_back(spokes[k].triangle);
            scan.extraTriangles.push_back(std::move(all));
          }
          scan.curveEdges.push_back(edge);
        }
        begin = end;
      }
    }
  });
  std::vector<CurveEdge> curveEdges;
  size_t total = 0;
  for (const auto& scan : scans) total += scan.curveEdges.size();
  curveEdges.reserve(total);
  for (auto& scan : scans) {
    addCounts(checks, scan.counts);
    for (auto& edge : scan.curveEdges) {
      if (edge.extra >= 0) {
        extraTriangles.push_back(std::move(scan.extraTriangles[static_cast<size_t>(edge.extra)]));
        edge.extra = static_cast<int64_t>(extraTriangles.size()) - 1;
      }
      curveEdges.push_back(edge);
    }
    scan.curveEdges = {};
  }
  std::sort(curveEdges.begin(), curveEdges.end(),
            [](const CurveEdge& p, const CurveEdge& q) { return std::tie(p.a, p.b) < std::tie(q.a, q.b); });
  return curveEdges;
}

// Facet ids (by first triangle: the component roots), counts and bounds.
void numberFacets(const SurfaceMesh& mesh, ConcurrentUnionFind& components, MeshTopology& topology) {
  const size_t triangleCount = mesh.triangles.size();
  // The union-find lives in triangleFacet: flatten it to roots first.
  auto& facetOf = topology.triangleFacet;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, triangleCount, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
    for (size_t t = range.begin(); t != range.end(); ++t) {
      const int32_t root = components.find(static_cast<int32_t>(t));
      std::atomic_ref<int32_t>(facetOf[t]).store(root, std::memory_order_relaxed);
    }
  });
  for (size_t t = 0; t < triangleCount; ++t) {
    const int32_t root = facetOf[t];
    if (root == static_cast<int32_t>(t)) {
      facetOf[t] = static_cast<int32_t>(topology.facets.size());
      Facet facet;
      facet.label0 = mesh.triangleLabels[t][0];
      facet.label1 = mesh.triangleLabels[t][1];
      facet.firstTriangle = static_cast<int32_t>(t);
      topology.facets.push_back(facet);
    } else {
      facetOf[t] = facetOf[static_cast<size_t>(root)];  // root < t: already numbered
    }
  }
  struct Accumulator {
    int64_t triangles = 0;
    Vec3 low{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
             std::numeric_limits<double>::infinity()};
    Vec3 high{-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
              -std::numeric_limits<double>::infinity()};
  };
  const size_t facetCount = topology.facets.size();
  tbb::enumerable_thread_specific<std::vector<Accumulator>> accumulators;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, triangleCount, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
    auto& local = accumulators.local();
    if (local.empty()) local.resize(facetCount);
    for (size_t t = range.begin(); t != range.end(); ++t) {
      Accumulator& a = local[static_cast<size_t>(facetOf[t])];
      ++a.triangles;
      for (int32_t v : mesh.triangles[t]) {
        const Vec3& p = mesh.vertices[static_cast<size_t>(v)];
        for (int axis = 0; axis < 3; ++axis) {
          a.low[axis] = std::min(a.low[axis], p[axis]);
          a.high[axis] = std::max(a.high[axis], p[axis]);
        }
      }
    }
  });
  for (auto& facet : topology.facets) {
    facet.boundsMin = Accumulator{}.low;
    facet.boundsMax = Accumulator{}.high;
  }
  for (const auto& local : accumulators) {
    for (size_t f = 0; f < local.size(); ++f) {
      Facet& facet = topology.facets[f];
      facet.triangleCount += local[f].triangles;
      for (int axis = 0; axis < 3; ++axis) {
        facet.boundsMin[axis] = std::min(facet.boundsMin[axis], local[f].low[axis]);
        facet.boundsMax[axis] = std::max(facet.boundsMax[axis], local[f].high[axis]);
      }
    }
  }
}

}  // namespace

std::vector<int32_t> curveEdgeCounts(const SurfaceMesh& mesh) {
  const Incidence incidence = buildIncidence(mesh);
  const size_t vertexCount = mesh.vertices.size();
  std::vector<int32_t> counts(vertexCount, -1);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, vertexCount, 4096), [&](const tbb::blocked_range<size_t>& range) {
    std::vector<int32_t> neighbours;
    for (size_t v = range.begin(); v != range.end(); ++v) {
      if (incidence.offsets[v] == incidence.offsets[v + 1]) continue;
      neighbours.clear();
      for (uint32_t i = incidence.offsets[v]; i < incidence.offsets[v + 1]; ++i) {
        for (int32_t u : mesh.triangles[static_cast<size_t>(incidence.triangles[i])]) {
          if (static_cast<size_t>(u) != v) neighbours.push_back(u);
        }
      }
      // Each neighbour appears once per triangle on the edge to it.
      std::sort(neighbours.begin(), neighbours.end());
      int32_t curveEdges = 0;
      for (size_t i = 0; i < neighbours.size();) {
        size_t j = i;
        while (j < neighbours.size() && neighbours[j] == neighbours[i]) ++j;
        curveEdges += j - i >= 3;
        i = j;
      }
      counts[v] = curveEdges;
    }
  });
  return counts;
}

MeshTopology analyzeTopology(const SurfaceMesh& mesh, const TopologyOptions& options) {
  MeshTopology topology;
  topology.triangleFacet = largeVector<int32_t>(mesh.triangles.size(), 0);
  ConcurrentUnionFind components(topology.triangleFacet);
  std::vector<std::vector<int32_t>> extraTriangles;
  std::vector<CurveEdge> curveEdges;
  {
    const Incidence incidence = buildIncidence(mesh);
    curveEdges = scanEdges(mesh, incidence, components, topology.checks, extraTriangles);
  }
  numberFacets(mesh, components, topology);

  // Facet set of each curve edge (three ascending ids for regular edges;
  // irregular ones keep their full set aside), and the three-facet check.
  struct EdgeFacets {
    std::array<int32_t, 3> facets{-1, -1, -1};
    int64_t extra = -1;  // index into extraFacets when not exactly three facets
    bool operator==(const EdgeFacets&) const = default;
  };
  std::vector<EdgeFacets> edgeFacets(curveEdges.size());
  std::vector<std::vector<int32_t>> extraFacets;
  for (size_t e = 0; e < curveEdges.size(); ++e) {
    const CurveEdge& edge = curveEdges[e];
    std::vector<int32_t> facets;
    if (edge.extra >= 0) {
      for (int32_t t : extraTriangles[static_cast<size_t>(edge.extra)])
        facets.push_back(topology.triangleFacet[static_cast<size_t>(t)]);
    } else {
      for (int32_t t : edge.triangles) facets.push_back(topology.triangleFacet[static_cast<size_t>(t)]);
    }
    facets = unionSorted(std::move(facets));
    if (edge.triangleCount == 3 && facets.size() == 3) {
      std::copy(facets.begin(), facets.end(), edgeFacets[e].facets.begin());
    } else {
      ++topology.checks.curveEdgesNotThreeFacets;
      edgeFacets[e].extra = static_cast<int64_t>(extraFacets.size());
      extraFacets.push_back(std::move(facets));
    }
  }
  auto facetList = [&](size_t e) {
    if (edgeFacets[e].extra >= 0) return extraFacets[static_cast<size_t>(edgeFacets[e].extra)];
    return std::vector<int32_t>(edgeFacets[e].facets.begin(), edgeFacets[e].facets.end());
  };

  // Curve-edge graph over the (compactly numbered) curve vertices.
  std::vector<int32_t> curveVertices;
  curveVertices.reserve(2 * curveEdges.size());
  for (const auto& edge : curveEdges) {
    curveVertices.push_back(edge.a);
    curveVertices.push_back(edge.b);
  }
  curveVertices = unionSorted(std::move(curveVertices));
  auto compact = [&](int32_t vertex) {
    return static_cast<size_t>(std::lower_bound(curveVertices.begin(), curveVertices.end(), vertex) -
                               curveVertices.begin());
  };
  std::vector<std::array<size_t, 2>> edgeEnds(curveEdges.size());
  std::vector<int64_t> edgeOffsets(curveVertices.size() + 1, 0);
  for (size_t e = 0; e < curveEdges.size(); ++e) {
    edgeEnds[e] = {compact(curveEdges[e].a), compact(curveEdges[e].b)};
    ++edgeOffsets[edgeEnds[e][0] + 1];
    ++edgeOffsets[edgeEnds[e][1] + 1];
  }
  std::partial_sum(edgeOffsets.begin(), edgeOffsets.end(), edgeOffsets.begin());
  std::vector<int32_t> vertexEdges(static_cast<size_t>(edgeOffsets.back()));
  {
    std::vector<int64_t> cursor(edgeOffsets.begin(), edgeOffsets.end() - 1);
    for (size_t e = 0; e < curveEdges.size(); ++e) {
      vertexEdges[static_cast<size_t>(cursor[edgeEnds[e][0]]++)] = static_cast<int32_t>(e);
      vertexEdges[static_cast<size_t>(cursor[edgeEnds[e][1]]++)] = static_cast<int32_t>(e);
    }
  }
  auto degree = [&](size_t c) { return edgeOffsets[c + 1] - edgeOffsets[c]; };
  const bool list = options.listBoundaryElements;
  std::vector<int32_t> boundaryVertexOf(curveVertices.size(), -1);
  for (size_t c = 0; c < curveVertices.size(); ++c) {
    if (degree(c) != 2) {
      boundaryVertexOf[c] = static_cast<int32_t>(topology.boundaryVertexCount++);
      if (list) {
        BoundaryVertex vertex;
        vertex.vertex = curveVertices[c];
        topology.boundaryVertices.push_back(vertex);
      }
      if (degree(c) != 4) ++topology.checks.boundaryVerticesNotFourEdges;
    }
  }

  // Walks from curve vertex `start` along `firstEdge` until a boundary vertex
  // (or back to `start` for a loop).
  std::vector<char> visited(curveEdges.size(), 0);
  auto walk = [&](size_t start, int32_t firstEdge) {
    BoundaryEdge polyline;
    const auto id = static_cast<int32_t>(topology.boundaryEdgeCount++);
    const EdgeFacets firstFacets = edgeFacets[static_cast<size_t>(firstEdge)];
    const std::vector<int32_t> firstList = facetList(static_cast<size_t>(firstEdge));
    std::vector<int32_t> facets;  // the union along the polyline (listed only)
    if (list) facets = firstList;
    bool varying = false;
    size_t current = start;
    int32_t edge = firstEdge;
    if (list) polyline.vertices.push_back(curveVertices[start]);
    for (;;) {
      visited[static_cast<size_t>(edge)] = 1;
      if (!(edgeFacets[static_cast<size_t>(edge)] == firstFacets)) {
        const auto more = facetList(static_cast<size_t>(edge));
        if (more != firstList) varying = true;
        if (list && more != facets) {
          facets.insert(facets.end(), more.begin(), more.end());
          facets = unionSorted(std::move(facets));
        }
      }
      const auto& ends = edgeEnds[static_cast<size_t>(edge)];
      current = ends[0] == current ? ends[1] : ends[0];
      if (list && options.listBoundaryEdgeVertices) polyline.vertices.push_back(curveVertices[current]);
      if (boundaryVertexOf[current] >= 0 || current == start) break;
      // A vertex of degree two: continue on its other curve edge.
      const int32_t e0 = vertexEdges[static_cast<size_t>(edgeOffsets[current])];
      const int32_t e1 = vertexEdges[static_cast<size_t>(edgeOffsets[current] + 1)];
      edge = e0 == edge ? e1 : e0;
    }
    if (boundaryVertexOf[start] < 0) ++topology.closedBoundaryEdgeCount;
    if (varying) ++topology.checks.boundaryEdgesWithVaryingFacets;
    if (!list) return;
    if (!options.listBoundaryEdgeVertices) polyline.vertices.push_back(curveVertices[current]);
    polyline.closed = boundaryVertexOf[start] < 0;
    if (!polyline.closed) {
      polyline.startVertex = boundaryVertexOf[start];
      polyline.endVertex = boundaryVertexOf[current];
      topology.boundaryVertices[static_cast<size_t>(polyline.startVertex)].edges.push_back(id);
      topology.boundaryVertices[static_cast<size_t>(polyline.endVertex)].edges.push_back(id);
    }
    std::vector<int32_t> regions;
    for (int32_t f : facets) {
      regions.push_back(topology.facets[static_cast<size_t>(f)].label0);
      regions.push_back(topology.facets[static_cast<size_t>(f)].label1);
    }
    polyline.labels = unionSorted(std::move(regions));
    polyline.facets = std::move(facets);
    topology.boundaryEdges.push_back(std::move(polyline));
  };
  for (size_t c = 0; c < curveVertices.size(); ++c) {
    if (boundaryVertexOf[c] < 0) continue;
    for (int64_t i = edgeOffsets[c]; i < edgeOffsets[c + 1]; ++i) {
      const int32_t edge = vertexEdges[static_cast<size_t>(i)];
      if (!visited[static_cast<size_t>(edge)]) walk(c, edge);
    }
  }
  for (size_t e = 0; e < curveEdges.size(); ++e) {
    if (!visited[e]) walk(edgeEnds[e][0], static_cast<int32_t>(e));
  }
  for (auto& vertex : topology.boundaryVertices) {
    std::vector<int32_t> regions;
    for (int32_t edge : vertex.edges) {
      const auto& edgeLabels = topology.boundaryEdges[static_cast<size_t>(edge)].labels;
      regions.insert(regions.end(), edgeLabels.begin(), edgeLabels.end());
    }
    vertex.labels = unionSorted(std::move(regions));
  }
  return topology;
}

}  // namespace grainmesh
