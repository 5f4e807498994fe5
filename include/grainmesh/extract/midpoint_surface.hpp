#pragma once
// The midpoint surface of a label volume by multi-label marching tetrahedra
// (paper sections 3 and 5): one non-manifold mesh with shared vertices that
// separates every pair of touching regions, the void (-1) outside included.
//
// Work is organised in cube layers: layer L (0..nz) holds the cubes between
// voxel slices L-1 and L (slices -1 and nz are the void padding), so it needs
// just those two slices. Layers are meshed in parallel and stitched in layer
// order, so the output is identical for any thread count. Vertices are sorted
// by id (tet_domain.hpp), i.e. by z; triangles come layer by layer, cube by
// cube. Meshing the layer ranges [a, b) and [b, c) separately and merging the
// pieces by vertex id (appendMeshMergingIds) gives exactly the mesh of [a, c).
//
// Structure of the result (what analyzeTopology finds): a boundary edge runs
// through the centroids of three-label domain faces; inside each edge-type
// tetrahedron its segment joins the tetrahedron's two such centroids and
// carries exactly three triangles, one per label pair. Segments end at the
// centroids of vertex-type tetrahedra, where four of them meet: the boundary
// vertices. Every other mesh edge has exactly two triangles of one pair.
#include <array>
#include <cstdint>
#include <optional>

#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/mesh/position_grid.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/util/progress.hpp"

namespace grainmesh {

struct ExtractOptions {
  // Cube layers to mesh: [layerBegin, layerEnd); layerEnd < 0 means nz + 1
  // (all). A range reads only voxel slices layerBegin-1 .. layerEnd-1.
  int64_t layerBegin = 0;
  int64_t layerEnd = -1;
  // Only the cubes whose min corner (x, y) lies in [x0, x1) x [y0, y1)
  // ({x0, y0, x1, y1}, within -1..n; empty: all). Triangles come in the same
  // order as in the whole layer's mesh, so a facet meshed through a rect
  // holding its cubes gets its triangles in the same order.
  std::optional<std::array<int64_t, 4>> cubeRect{};
  // Layers in flight at once (each holds two slices and its triangles);
  // 0 = twice the TBB concurrency.
  int inFlightLayers = 0;
  // The positions vertices are snapped to (the run's Draco grid, or float32).
  PositionGrid positions{};
};

struct ExtractStats {
  int64_t layers = 0;
  int64_t cubes = 0;       // including the void padding
  int64_t mixedCubes = 0;  // cubes with more than one label (the rest are skipped)
  // Domain tetrahedra by their number of distinct labels (paper section 3):
  // [1] interior, [2] facet, [3] edge, [4] vertex type ([0] unused).
  std::array<int64_t, 5> tetrahedra{};
  // Surface vertices by generating element: two-label domain edges,
  // three-label domain faces, four-label tetrahedra.
  int64_t edgeVertices = 0;
  int64_t faceVertices = 0;
  int64_t tetVertices = 0;
  int64_t triangles = 0;
  double seconds = 0.0;
};

struct ExtractResult {
  SurfaceMesh mesh;  // with vertexIds
  ExtractStats stats;
};

// Meshes the requested layers of `volume`. Throws InputError for labels below
// -1 (an unknown slice must be interpolated first), ConfigError for a bad layer
// range.
ExtractResult extractMidpointSurface(VolumeReader& volume, const ExtractOptions& options = {},
                                     ProgressSink& progress = nullProgress());

}  // namespace grainmesh
