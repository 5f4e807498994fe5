#pragma once
// Boundary topology of a multi-region surface (paper section 3): facets,
// boundary edges and boundary vertices, and the check of the property that
// marching tetrahedra guarantees: three facets meet at every boundary edge and
// four boundary edges at every boundary vertex.
//
// Terms: a *mesh edge* is an edge of the triangle mesh. A *facet* is a
// connected component of triangles with the same label pair, connected
// through manifold mesh edges (exactly two incident triangles, same pair), so
// two regions touching in two places give two facets. Mesh edges with three or
// more incident triangles are *curve edges*; they form the *boundary edges*:
// polylines between *boundary vertices* (vertices with a number of curve edges
// other than two) or closed loops.
#include <array>
#include <cstdint>
#include <vector>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

struct Facet {
  int32_t label0 = 0, label1 = 0;
  int64_t triangleCount = 0;
  int32_t firstTriangle = 0;  // facets are numbered in order of their first triangle
  Vec3 boundsMin{}, boundsMax{};
};

struct BoundaryEdge {
  // Mesh vertex indices along the polyline; a closed loop ends where it starts
  // (first vertex repeated).
  std::vector<int32_t> vertices;
  bool closed = false;
  int32_t startVertex = -1, endVertex = -1;  // boundary vertex ids, -1 for a loop
  std::vector<int32_t> facets;               // incident facets, ascending
  std::vector<int32_t> labels;               // regions around it, ascending
};

struct BoundaryVertex {
  int32_t vertex = 0;          // mesh vertex index
  std::vector<int32_t> edges;  // boundary edge ids, one per incident end (a loop through it counts twice)
  std::vector<int32_t> labels; // regions around it, ascending
};

// Counts of mesh edges by kind, and violations of the paper's property.
struct TopologyChecks {
  int64_t manifoldEdges = 0;     // two triangles, same label pair
  int64_t curveEdges = 0;        // three or more triangles
  int64_t openEdges = 0;         // one triangle: a hole in the surface
  int64_t foldEdges = 0;         // two triangles with different label pairs
  int64_t misorientedEdges = 0;  // manifold, but both triangles run the edge the same way
  int64_t curveEdgesNotThreeFacets = 0;       // not exactly three triangles in three distinct facets
  int64_t boundaryEdgesWithVaryingFacets = 0; // the facet triple changes along the polyline
  int64_t boundaryVerticesNotFourEdges = 0;

  // The surface is closed, consistently wound, and has the structure the paper
  // states: three facets at every boundary edge, four edges at every vertex.
  bool propertyHolds() const {
    return openEdges == 0 && foldEdges == 0 && misorientedEdges == 0 && curveEdgesNotThreeFacets == 0 &&
           boundaryEdgesWithVaryingFacets == 0 && boundaryVerticesNotFourEdges == 0;
  }
};

struct TopologyOptions {
  // Also list the polylines' vertices (the counts and facet sets are always
  // computed); off saves memory on huge meshes.
  bool listBoundaryEdgeVertices = true;
  // Build the boundaryEdges and boundaryVertices lists; off: their counts
  // (and every check) only, which saves most of the memory on surfaces with
  // millions of boundary edges (the verifier, `extract`).
  bool listBoundaryElements = true;
};

struct MeshTopology {
  std::vector<int32_t> triangleFacet;  // facet id of each triangle
  std::vector<Facet> facets;
  std::vector<BoundaryEdge> boundaryEdges;
  std::vector<BoundaryVertex> boundaryVertices;
  // Always set, listed or not.
  int64_t boundaryEdgeCount = 0, closedBoundaryEdgeCount = 0, boundaryVertexCount = 0;
  TopologyChecks checks;
};

// Deterministic (identical for any thread count): facets in order of first
// triangle, boundary vertices by mesh vertex index, boundary edges in the
// order they are walked from the boundary vertices, then loops by smallest
// vertex index.
MeshTopology analyzeTopology(const SurfaceMesh& mesh, const TopologyOptions& options = {});

// Curve edges (three or more triangles) at each vertex, -1 for a vertex no
// triangle uses: the vertex kinds alone (0 inside a facet, 2 on a boundary
// edge, any other number a boundary vertex), from the vertex -> triangle
// table only (12 bytes a triangle), without facets or polylines.
std::vector<int32_t> curveEdgeCounts(const SurfaceMesh& mesh);

}  // namespace grainmesh
