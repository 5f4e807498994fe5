#pragma once
// Checks of a multi-region surface mesh on its own, without the volume:
// labels, degenerate triangles, edge structure (closedness, winding,
// non-manifold edges), exact self-intersection, and triangle quality.
//
// Edge classification. For each mesh edge (unordered vertex pair) take its
// incident triangles and the multigraph on region labels with one link
// label0-label1 per triangle. Then the edge is
//  - open:          a single triangle (a hole: the facet's border is on no
//                   other facet);
//  - manifold:      two triangles with the same label pair (inside a facet);
//  - boundary:      three or more triangles whose label links form one simple
//                   cycle through distinct labels, each label in exactly two
//                   of the triangles: the regions around the edge close up
//                   (three facets meet; more is allowed and counted);
//  - non-manifold:  anything else with two or more triangles (two triangles of
//                   different label pairs, a pinch of two facets, a region
//                   appearing on more than two triangles, ...).
// Winding: for manifold and boundary edges, each region around the edge is
// bounded by two of the triangles; oriented with normals pointing out of that
// region (a triangle keeps its orientation where the region is label0 and is
// reversed where it is label1) the two must run the edge in opposite
// directions. A manifold edge run the same way by both triangles, or a
// boundary edge failing this for some region, is a winding error.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/verify/triangle_grid.hpp"

namespace grainmesh {

struct EdgeRecord {
  int32_t v0 = 0, v1 = 0;  // v0 < v1
  int32_t triangles = 0;   // incident triangle count
};

struct EdgeCheckStats {
  int64_t edges = 0;
  int64_t manifoldEdges = 0;
  int64_t boundaryEdges = 0;  // mesh edges (segments) on boundary curves
  int64_t boundaryEdgesWithMoreThanThreeFacets = 0;
  int64_t openEdges = 0;
  int64_t nonManifoldEdges = 0;
  int64_t windingErrors = 0;
  int64_t boundaryVertices = 0;  // vertices on a number of boundary-edge segments other than 0 or 2
  // The first few of each kind, ascending by (v0, v1).
  std::vector<EdgeRecord> listedOpen, listedNonManifold, listedWinding;
};

struct TrianglePair {
  int32_t first = 0, second = 0;  // first < second
};

struct IntersectionStats {
  int64_t candidatePairs = 0;  // pairs with overlapping bounding boxes
  int64_t intersectingPairs = 0;
  int64_t duplicateTriangles = 0;  // pairs over the same three vertices (part of intersectingPairs)
  std::vector<TrianglePair> listed;  // ascending
};

struct QualityStats {
  // Minimum angle of each non-degenerate triangle in degrees, 5-degree bins
  // [0, 5), [5, 10), ..., [55, 60].
  std::array<int64_t, 12> minAngleHistogram{};
  double smallestAngle = 0;   // degrees
  double meanMinAngle = 0;    // degrees
};

struct MeshCheckOptions {
  size_t maxListed = 100;
};

struct MeshCheckStats {
  int64_t badLabelTriangles = 0;   // label0 >= label1 or a label below -1
  int64_t degenerateTriangles = 0; // repeated vertex or zero area (exact)
  std::vector<int32_t> listedBadLabels, listedDegenerate;
  EdgeCheckStats edges;
  IntersectionStats intersections;
  QualityStats quality;
};

// Throws InputError when a triangle refers to a vertex that does not exist or
// the label array's size differs from the triangle count.
void validateMeshIndices(const SurfaceMesh& mesh);

// Label pairs and degeneracy: fills the triangle counts and lists of `stats`.
void checkTriangles(const SurfaceMesh& mesh, const MeshCheckOptions& options, MeshCheckStats& stats);

// The triangles around each vertex, ascending: the adjacency that the edge
// classification and the self-intersection search share. Triangles with a
// repeated vertex are left out (reported as degenerate; their edges are
// meaningless). Parallel, deterministic.
class VertexStars {
 public:
  static VertexStars build(const SurfaceMesh& mesh);
  std::span<const int32_t> around(int32_t vertex) const {
    return {triangles_.data() + offsets_[vertex], triangles_.data() + offsets_[vertex + 1]};
  }
  int32_t vertexCount() const { return static_cast<int32_t>(offsets_.size()) - 1; }

 private:
  std::vector<int64_t> offsets_;
  std::vector<int32_t> triangles_;
};

EdgeCheckStats checkEdges(const SurfaceMesh& mesh, const MeshCheckOptions& options);
// The same with the stars built once for several checks.
EdgeCheckStats checkEdges(const SurfaceMesh& mesh, const VertexStars& stars, const MeshCheckOptions& options);

// No two triangles may share a point except a shared vertex or shared edge
// (by vertex index). Exact tests on every pair that shares a vertex (found
// through the stars) and on every other pair that `grid` lists in a common
// cell with overlapping bounding boxes (tested in the first such cell);
// degenerate triangles are skipped. Deterministic for any thread count.
IntersectionStats checkSelfIntersections(const SurfaceMesh& mesh, const TriangleGrid& grid,
                                         const MeshCheckOptions& options);
IntersectionStats checkSelfIntersections(const SurfaceMesh& mesh, const TriangleGrid& grid, const VertexStars& stars,
                                         const MeshCheckOptions& options);

QualityStats measureQuality(const SurfaceMesh& mesh);

// All of the above.
MeshCheckStats checkMesh(const SurfaceMesh& mesh, const TriangleGrid& grid, const MeshCheckOptions& options);

}  // namespace grainmesh
