#pragma once
// The per-facet stage and the glue pass of the out-of-core pipeline (paper
// section 5). Walking up the volume a few cube layers at a time, the midpoint
// surface is extracted, each triangle is routed to its facet (label pair),
// and a facet whose last layer has gone by is complete: it is simplified on
// its own with its hooks (triangles with a vertex on a triple line or quad
// point) locked, against a window of the label slices it spans, and stored.
// Only the open facets and one window of slices are ever in memory.
// The glue pass joins the stored facets through their shared vertex ids (the
// hooks of the facets meeting at a triple line share its vertices exactly).
#include <array>
#include <cstdint>
#include <span>
#include <functional>
#include <optional>
#include <utility>
#include <vector>

#include "grainmesh/extract/facet_index.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/pipeline/facet_store.hpp"
#include "grainmesh/simplify/simplify.hpp"
#include "grainmesh/util/progress.hpp"

namespace grainmesh {

struct FacetStageOptions {
  int64_t chunkLayers = 8;     // cube layers extracted at a time
  bool simplify = true;        // off: facets are stored as extracted
  SimplifyOptions simplifyOptions;  // per facet; hooks are added as locked triangles
  // Sweep the volume tile by tile: facets go to the xy tile (this many cubes
  // on a side) of their lowest cube corner and each tile is swept bottom to
  // top over its facets' rectangle alone, so only one tile's facets are open
  // at a time (wide slices), at the cost of reading the volume once per
  // tile. 0: one sweep over whole slices. A record depends on its facet
  // alone, so the store is the same for any tiling.
  int64_t tileCubes = 0;
  // Called between batches (unit boundaries); may throw InterruptedError.
  std::function<void()> checkpoint;
};

struct FacetStageStats {
  int64_t facets = 0;           // facets in the index
  int64_t facetsFromStore = 0;  // already stored (resumed run): skipped
  int64_t batches = 0;
  // Triangle totals over every facet, those from the store included.
  int64_t midpointTriangles = 0;
  int64_t hookTriangles = 0;
  int64_t outputTriangles = 0;
  int64_t collapses = 0;  // in this run only
  int64_t maxOpenTriangles = 0;   // largest number of buffered triangles
  int64_t maxWindowSlices = 0;    // tallest window of label slices
  int64_t tiles = 0;              // tiles swept (1 without tiling)
  int64_t sliceReads = 0;         // label slices decoded (the slice cache's misses)
  double extractSeconds = 0, simplifySeconds = 0, storeSeconds = 0, seconds = 0;
};

// True for a midpoint-surface vertex id on a triple line or at a quad point
// (the centroid of a three-label face or of a four-label tetrahedron).
bool isTripleLineVertex(const VolumeHeader& header, uint64_t vertexId);

// The sweep's tiles (FacetStageOptions::tileCubes): every facet in the xy
// tile of its lowest cube corner, tiles in row order, each with its facets
// (ascending) and the rectangle of their cubes; tileCubes <= 0: one tile over
// whole slices. The memory planner uses the same tiles.
struct FacetTile {
  std::vector<int64_t> facets;
  std::optional<std::array<int64_t, 4>> cubeRect;  // x0, y0, x1, y1 (ExtractOptions); none: whole slices
};
std::vector<FacetTile> facetTiles(const FacetIndex& index, const VolumeHeader& header, int64_t tileCubes);

FacetStageStats runFacetStage(VolumeReader& volume, const FacetIndex& index, FacetStore& store,
                              const FacetStageOptions& options, ProgressSink& progress = nullProgress());

// The stage's units of work for distributed runs (issue 8): any set of
// facets. A facet's record depends on the facet alone (its triangles come in
// the whole extraction's order; it is simplified against a crop of the labels
// around its own cubes), so computeFacetUnit gives the sweep's records byte
// for byte for any grouping.
struct FacetUnit {
  std::vector<int64_t> facets;            // ascending ids
  int64_t firstLayer = 0, lastLayer = 0;  // cube layers the facets span
  std::array<int64_t, 4> cubeRect{};      // x0, y0, x1, y1 of their cubes' min corners
  double cost = 0;                        // estimate: triangles plus voxels to extract
  uint64_t key() const;                   // hash of the ids (names the unit's file)
};

struct FacetUnitOptions {
  int64_t targetUnits = 0;  // about this many units of equal cost (0: one facet each)
  int64_t slabLayers = 8;   // a unit's facets end in one slab of this many cube layers
};

// Groups `facets` into compact units (facets ending in the same slab, close
// in x). Deterministic: every rank or share computes the same units.
std::vector<FacetUnit> facetUnits(const FacetIndex& index, const VolumeHeader& header, std::span<const int64_t> facets,
                                  const FacetUnitOptions& options);

struct FacetUnitResult {
  std::vector<std::pair<int64_t, FacetRecord>> records;  // ascending facet id
  int64_t collapses = 0;
  double extractSeconds = 0, simplifySeconds = 0, seconds = 0;
};

// Extracts the unit's cubes (its layers within its rect) and simplifies its
// facets; options.checkpoint is not called.
FacetUnitResult computeFacetUnit(VolumeReader& volume, const FacetIndex& index, const FacetUnit& unit,
                                 const FacetStageOptions& options);

struct GlueStats {
  int64_t facets = 0, triangles = 0, vertices = 0, sharedVertices = 0;
  double seconds = 0;
};

// Joins every stored facet (ascending id) into one mesh, merging vertices by
// id. Throws InputError when facets disagree on a shared vertex's position.
SurfaceMesh glueFacets(const FacetStore& store, GlueStats* stats = nullptr);

}  // namespace grainmesh
