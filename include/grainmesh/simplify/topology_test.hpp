#pragma once
// The topology test of smooth-and-simplify (paper section 5.2) and the
// vertex/edge classification it and the placement rules rely on.
//
// Edge kinds (paper section 3): a *manifold* edge has two triangles of the
// same label pair wound oppositely; a *curve* edge (a piece of a
// non-manifold boundary edge) has three triangles of three different label
// pairs, as marching tetrahedra makes them. Anything else (an open edge of a
// facet meshed alone, a fold) is *other*.
// Vertex kinds: *manifold* (no curve edge, its triangles one closed fan),
// *curve* (exactly two curve edges, three fans between them: a vertex on a
// boundary edge) and *fixed* (everything else: boundary vertices where four
// boundary edges meet, vertices at other edges, singular stars). Fixed
// vertices never move.
//
// The topology test is the link condition of Dey et al.: contracting ab is
// allowed when Lk a ∩ Lk b = Lk ab in the whole 2-complex, and, for a curve
// edge, also in the 1-complex of curve edges (a and b share no curve
// neighbour), and no edge at the merged vertex would end up with a triangle
// count its kind does not allow (so boundary edges keep three facets).
#include <array>
#include <cstdint>
#include <vector>

#include "grainmesh/simplify/collapse.hpp"

namespace grainmesh {

enum class VertexKind : uint8_t { kManifold, kCurve, kFixed };
enum class EdgeKind : uint8_t { kManifold, kCurve, kOther };

// A neighbour of a vertex and the number of triangles on the edge to it.
struct Neighbour {
  int32_t vertex = 0;
  int32_t triangles = 0;
};

// Reusable buffers, one per thread.
struct TopologyScratch {
  std::vector<int32_t> star, starB;
  std::vector<Neighbour> neighbours, neighboursB;
  std::vector<std::array<int32_t, 2>> linkEdges, linkEdgesB;
  std::vector<int32_t> fanParent;
  std::vector<std::array<int32_t, 2>> incidences;  // (neighbour, position in star)
};

// Neighbours of v, ascending, with edge multiplicities.
void collectNeighbours(const EditableMesh& mesh, int32_t v, std::vector<Neighbour>& out);

// Kind of the edge (a, b); `triangles` receives the triangles holding both.
EdgeKind classifyEdge(const EditableMesh& mesh, int32_t a, int32_t b, std::vector<int32_t>& triangles);

VertexKind classifyVertex(const EditableMesh& mesh, int32_t v, TopologyScratch& scratch);

// The curve neighbours of v (ends of its curve edges), ascending.
void curveNeighbours(const EditableMesh& mesh, int32_t v, std::vector<Neighbour>& scratch, std::vector<int32_t>& out);

// The topology test for contracting the edge (a, b) (either direction).
// Afterwards scratch.star and scratch.starB hold the triangles of a and of b.
bool collapsePreservesTopology(const EditableMesh& mesh, int32_t a, int32_t b, TopologyScratch& scratch);

}  // namespace grainmesh
