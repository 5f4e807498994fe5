// Vertex/edge classification and the link condition (paper sections 3, 5.2).
#include "grainmesh/simplify/topology_test.hpp"

#include <algorithm>
#include <functional>

namespace grainmesh {
namespace {

bool contains(const std::array<int32_t, 3>& tri, int32_t v) { return tri[0] == v || tri[1] == v || tri[2] == v; }

// True when the triangle runs from a to b (b follows a in its cyclic order).
bool runsFromTo(const std::array<int32_t, 3>& tri, int32_t a, int32_t b) {
  for (int k = 0; k < 3; ++k) {
    if (tri[k] == a) return tri[(k + 1) % 3] == b;
  }
  return false;
}

// (std::array's == compiles to a memcmp call here.)
bool sameLabels(const std::array<int32_t, 2>& x, const std::array<int32_t, 2>& y) {
  return x[0] == y[0] && x[1] == y[1];
}

EdgeKind kindOfEdgeTriangles(const EditableMesh& mesh, int32_t a, int32_t b, const int32_t* triangles, int count) {
  if (count == 2) {
    const int32_t t0 = triangles[0], t1 = triangles[1];
    if (!sameLabels(mesh.labels(t0), mesh.labels(t1))) return EdgeKind::kOther;
    if (runsFromTo(mesh.triangle(t0), a, b) == runsFromTo(mesh.triangle(t1), a, b)) return EdgeKind::kOther;
    return EdgeKind::kManifold;
  }
  if (count == 3) {
    const auto &l0 = mesh.labels(triangles[0]), &l1 = mesh.labels(triangles[1]), &l2 = mesh.labels(triangles[2]);
    if (sameLabels(l0, l1) || sameLabels(l1, l2) || sameLabels(l0, l2)) return EdgeKind::kOther;
    return EdgeKind::kCurve;
  }
  return EdgeKind::kOther;
}

// Stable insertion sort by `less`: the lists sorted here (a star's
// neighbours or incidences) have a few dozen entries at most.
template <class T, class Less>
void sortSmall(std::vector<T>& items, Less less) {
  for (size_t i = 1; i < items.size(); ++i) {
    const T item = items[i];
    size_t j = i;
    for (; j > 0 && less(item, items[j - 1]); --j) items[j] = items[j - 1];
    items[j] = item;
  }
}

int32_t findRoot(std::vector<int32_t>& parent, int32_t i) {
  while (parent[static_cast<size_t>(i)] != i) {
    parent[static_cast<size_t>(i)] = parent[static_cast<size_t>(parent[static_cast<size_t>(i)])];
    i = parent[static_cast<size_t>(i)];
  }
  return i;
}

// Sorted pairs, each edge opposite `v` in a triangle of v not holding `other`.
void linkEdges(const EditableMesh& mesh, int32_t v, int32_t other, const std::vector<int32_t>& star,
               std::vector<std::array<int32_t, 2>>& out) {
  out.clear();
  for (int32_t t : star) {
    const auto& tri = mesh.triangle(t);
    if (contains(tri, other)) continue;
    std::array<int32_t, 2> edge{};
    int n = 0;
    for (int32_t w : tri) {
      if (w != v) edge[static_cast<size_t>(n++)] = w;
    }
    if (edge[0] > edge[1]) std::swap(edge[0], edge[1]);
    out.push_back(edge);
  }
  std::sort(out.begin(), out.end());
}

}  // namespace

void collectNeighbours(const EditableMesh& mesh, int32_t v, std::vector<Neighbour>& out) {
  out.clear();
  mesh.forEachTriangle(v, [&](int32_t t) {
    for (int32_t w : mesh.triangle(t)) {
      if (w != v) out.push_back({w, 1});
    }
  });
  sortSmall(out, [](const Neighbour& x, const Neighbour& y) { return x.vertex < y.vertex; });
  size_t n = 0;
  for (size_t i = 0; i < out.size(); ++i) {
    if (n > 0 && out[n - 1].vertex == out[i].vertex) {
      ++out[n - 1].triangles;
    } else {
      out[n++] = out[i];
    }
  }
  out.resize(n);
}

EdgeKind classifyEdge(const EditableMesh& mesh, int32_t a, int32_t b, std::vector<int32_t>& triangles) {
  triangles.clear();
  mesh.forEachTriangle(a, [&](int32_t t) {
    if (contains(mesh.triangle(t), b)) triangles.push_back(t);
  });
  if (triangles.size() > 3) return EdgeKind::kOther;
  return kindOfEdgeTriangles(mesh, a, b, triangles.data(), static_cast<int>(triangles.size()));
}

VertexKind classifyVertex(const EditableMesh& mesh, int32_t v, TopologyScratch& scratch) {
  std::vector<int32_t>& star = scratch.star;
  star.clear();
  mesh.appendStar(v, star);
  if (star.empty()) return VertexKind::kFixed;
  // One pass over the star: each neighbour with the star positions of the
  // triangles on its edge, grouped by neighbour.
  auto& incidences = scratch.incidences;
  incidences.clear();
  for (size_t i = 0; i < star.size(); ++i) {
    for (int32_t w : mesh.triangle(star[i])) {
      if (w != v) incidences.push_back({w, static_cast<int32_t>(i)});
    }
  }
  sortSmall(incidences, std::less<>());
  std::vector<int32_t>& parent = scratch.fanParent;
  parent.resize(star.size());
  for (size_t i = 0; i < star.size(); ++i) parent[i] = static_cast<int32_t>(i);
  int curveEdges = 0;
  int components = static_cast<int>(star.size());
  for (size_t first = 0; first < incidences.size();) {
    const int32_t neighbour = incidences[first][0];
    size_t end = first;
    while (end < incidences.size() && incidences[end][0] == neighbour) ++end;
    const int count = static_cast<int>(end - first);
    if (count > 3) return VertexKind::kFixed;
    int32_t around[3] = {-1, -1, -1};
    int32_t position[3] = {0, 0, 0};
    for (int k = 0; k < count; ++k) {
      position[k] = incidences[first + static_cast<size_t>(k)][1];
      around[k] = star[static_cast<size_t>(position[k])];
    }
    first = end;
    const EdgeKind kind = kindOfEdgeTriangles(mesh, v, neighbour, around, count);
    if (kind == EdgeKind::kOther) return VertexKind::kFixed;
    if (kind == EdgeKind::kCurve) {
      ++curveEdges;
      continue;
    }
    const int32_t r0 = findRoot(parent, position[0]), r1 = findRoot(parent, position[1]);
    if (r0 != r1) {
      parent[static_cast<size_t>(r0)] = r1;
      --components;
    }
  }
  if (curveEdges == 0 && components == 1) return VertexKind::kManifold;
  if (curveEdges == 2 && components == 3) return VertexKind::kCurve;
  return VertexKind::kFixed;
}

void curveNeighbours(const EditableMesh& mesh, int32_t v, std::vector<Neighbour>& scratch, std::vector<int32_t>& out) {
  out.clear();
  collectNeighbours(mesh, v, scratch);
  for (const Neighbour& n : scratch) {
    if (n.triangles != 3) continue;
    int32_t triangles[3];
    int count = 0;
    mesh.forEachTriangle(v, [&](int32_t t) {
      if (count < 3 && contains(mesh.triangle(t), n.vertex)) triangles[count++] = t;
    });
    if (kindOfEdgeTriangles(mesh, v, n.vertex, triangles, count) == EdgeKind::kCurve) out.push_back(n.vertex);
  }
}

bool collapsePreservesTopology(const EditableMesh& mesh, int32_t a, int32_t b, TopologyScratch& scratch) {
  std::vector<int32_t>& starA = scratch.star;
  std::vector<int32_t>& starB = scratch.starB;
  starA.clear();
  starB.clear();
  mesh.appendStar(a, starA);
  mesh.appendStar(b, starB);
  collectNeighbours(mesh, a, scratch.neighbours);
  collectNeighbours(mesh, b, scratch.neighboursB);
  // Lk ab: the third vertices of the triangles holding both ends.
  int32_t edgeLink[8];
  int edgeLinkCount = 0;
  for (int32_t t : starA) {
    const auto& tri = mesh.triangle(t);
    if (!contains(tri, b)) continue;
    if (edgeLinkCount == 8) return false;
    for (int32_t w : tri) {
      if (w != a && w != b) edgeLink[edgeLinkCount++] = w;
    }
  }
  if (edgeLinkCount == 0) return false;  // not an edge
  for (int i = 1; i < edgeLinkCount; ++i) {  // insertion sort of at most 8
    for (int j = i; j > 0 && edgeLink[j - 1] > edgeLink[j]; --j) std::swap(edgeLink[j - 1], edgeLink[j]);
  }
  if (std::adjacent_find(edgeLink, edgeLink + edgeLinkCount) != edgeLink + edgeLinkCount) return false;
  // Vertex part: the common neighbours are exactly Lk ab, and every merged
  // edge keeps the triangle count of the stronger of its two originals.
  const auto& na = scratch.neighbours;
  const auto& nb = scratch.neighboursB;
  int common = 0;
  size_t i = 0, j = 0;
  while (i < na.size() && j < nb.size()) {
    if (na[i].vertex < nb[j].vertex) {
      ++i;
    } else if (nb[j].vertex < na[i].vertex) {
      ++j;
    } else {
      const int32_t x = na[i].vertex;
      if (x != a && x != b) {
        if (!std::binary_search(edgeLink, edgeLink + edgeLinkCount, x)) return false;
        ++common;
        const int32_t merged = na[i].triangles + nb[j].triangles - 2;  // each x holds one triangle abx
        if (merged != std::max(na[i].triangles, nb[j].triangles)) return false;
      }
      ++i;
      ++j;
    }
  }
  if (common != edgeLinkCount) return false;
  // Edge part: no edge xy opposite both a and b.
  linkEdges(mesh, a, b, starA, scratch.linkEdges);
  linkEdges(mesh, b, a, starB, scratch.linkEdgesB);
  const auto& ea = scratch.linkEdges;
  const auto& eb = scratch.linkEdgesB;
  i = 0;
  j = 0;
  while (i < ea.size() && j < eb.size()) {
    if (ea[i] < eb[j]) {
      ++i;
    } else if (eb[j] < ea[i]) {
      ++j;
    } else {
      return false;
    }
  }
  return true;
}

}  // namespace grainmesh
