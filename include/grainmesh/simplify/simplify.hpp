#pragma once
// Smooth-and-simplify (paper sections 5.1-5.2): reduce a separating surface
// by greedy edge collapse, smoothing the neighbourhood after every collapse,
// while the surface stays a correct separating surface of the label grid it
// came from. Every modification (collapse or smoothing move) must pass
//  - topology: the link condition (topology_test.hpp);
//  - inversion: no triangle's normal flips, none becomes degenerate;
//  - collision: no triangle meets an interior-type domain element, no
//    boundary-edge segment leaves the edge/vertex-type tetrahedra, and no
//    domain vertex lies in the region swept by the move (the tetrahedra
//    between every old triangle of the changed stars and the new vertex
//    position, the vanishing triangles included) (collision.hpp);
//  - no new triangle meets another surface triangle (except along the
//    vertices and edges they share), so facets never cross.
// The tests are exact or conservative, so the result separates the voxels as
// well as the input did (0 violations in, 0 out).
//
// The loop: a priority queue of edges, shortest first; pop, test, collapse
// (quadric placement, placement.hpp), smooth the merged vertex (and, as in
// the paper, optionally its neighbours) with the bilaplacian ("umbrella",
// Kobbelt et al.), each smoothing move passing the same tests, and re-queue
// the edges whose length changed. An edge refused stays out of the queue
// until an end moves; each accepted collapse re-queues a bounded number of
// edges, so the loop ends. Then up to finalSweeps times every remaining edge
// is queued again (neighbourhoods changed since the refusals), until a sweep
// removes nothing.
//
// Parallelism (deterministic for any thread count): the domain is cut into
// slabs of whole index cells along its longest axis; every other slab is
// simplified concurrently, then the others, then the same with the cuts
// shifted by half a slab, then the same once with slabs across the second
// longest axis, then one serial pass over what was left. A slab may
// only edit vertices it owns and triangles whose vertices it all owns.
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string_view>
#include <vector>

#include "grainmesh/mesh/position_grid.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/simplify/collision.hpp"
#include "grainmesh/util/progress.hpp"

namespace grainmesh {

struct SimplifyOptions {
  // The positions the mesh may hold (float32 values unless told otherwise):
  // the input's snapped on entry, every placement and smoothing target
  // snapped before it is tested. The tests then hold for what the delivered
  // files store; unrounded, a vertex the tests let pass 1e-7 voxel from a
  // voxel centre could cross it in a float32 copy (the ferrite surface's
  // DREAM.3D file left 16 voxels on the wrong side).
  PositionGrid positions{};
  // Bilaplacian smoothing of every merged vertex (and of its neighbours with
  // smoothNeighbours).
  bool smoothing = true;
  // Smooth the merged vertex's neighbours too (the paper), not just it. Off by
  // default: about four times fewer smoothing moves (each costs as much as a
  // collapse test) for a few percent more triangles on grain meshes, and
  // fewer triangles on the sphere figure (216 inner vs 244).
  bool smoothNeighbours = false;
  // A smoothing move that fails is retried once at half the step (off: it
  // costs tests and gains nothing measurable).
  bool halfStepRetry = false;
  // Moves shorter than this fraction of the vertex's mean edge length are
  // not worth their tests and are skipped.
  double minSmoothingStep = 0.3;
  // After a collapse, re-queue the edges around the merged vertex's
  // neighbours too, not only its own (always on with smoothNeighbours).
  bool requeueRing = false;
  // When the queue runs dry, re-queue every remaining edge and run again, up
  // to this many times while that still removes triangles.
  int finalSweeps = 1;
  // When the paper's placement fails the tests, also try the edge midpoint
  // and both ends (manifold edges with both ends free, curve edges likewise).
  bool fallbackPlacements = true;
  // Shape floor: a modification may not leave a changed triangle with
  // triangleShapeQuality below this unless that triangle was already below
  // it and does not get worse (0 disables). 1 is equilateral; a needle
  // with a 1 degree apex scores about 0.03.
  double minTriangleQuality = 0.2;
  // Eigenvalues of the quadric below this fraction of the largest are
  // treated as zero (placement.hpp).
  double quadricThreshold = 1e-3;
  // Hooks of the out-of-core pipeline: locked vertices never move (an edge
  // to a free vertex may still collapse onto them); locked triangles never
  // change or disappear (their vertices are locked too).
  std::vector<int32_t> lockedVertices;
  std::vector<int32_t> lockedTriangles;
  // Per-facet mode of the out-of-core pipeline: every changed triangle must
  // stay in domain tetrahedra labelled only with these two labels
  // (confine.hpp), so facets simplified separately cannot cross. Refusals
  // count under the interior-element test.
  std::optional<std::array<int32_t, 2>> confineToLabels;
  // Optional early stop: no more collapses once the live triangle count is
  // at most this (0: none; simplification stops when nothing more can go).
  // A target makes the run serial, so the stop is exact.
  int64_t targetTriangles = 0;
  // Slab parallelism: slabs of this many index cells (12 voxels) along the
  // longest axis, narrowed (to 3 cells at least) where that axis has fewer
  // than 12 such slabs; meshes under parallelMinTriangles run serially. 0
  // disables slabs.
  int slabCells = 6;
  int64_t parallelMinTriangles = 200000;
  // After the two rounds of slabs along the longest axis, one round of slabs
  // across the second longest takes the edges deferred at their borders, so
  // less is left for the serial pass.
  bool crossSlabRound = true;
  // Edge of the self-intersection index cells, in voxels. 2 rather than 1:
  // an eighth of the cells (24 bytes each, empty or not) and fewer repeated
  // entries per query, about 8% faster (docs/benchmark_log.md, session 6).
  double indexCellVoxels = 2.0;
  // Time every test (a few percent of overhead).
  bool timeTests = true;
  // Called before each phase and by every worker after each 4096 accepted
  // collapses, from several threads at once (it must be thread-safe). It may
  // throw (the run's InterruptedError on a signal) to abandon the
  // simplification: simplifySurface then rethrows and leaves the mesh partly
  // simplified, for the caller to discard.
  std::function<void()> checkpoint;
};

// What was tested, in the order tests are run; kCount entries.
enum class SimplifyTest : int {
  kRule,            // the placement rule forbids the collapse
  kTopology,        // link condition
  kDomainBox,       // new position outside the loaded domain
  kInversion,       // normal flip or degenerate triangle
  kQuality,         // a triangle below minTriangleQuality (and worse than before)
  kEdgeSegment,     // boundary-edge segment leaves edge/vertex-type tetrahedra
  kSweptVertex,     // a domain vertex in the swept region
  kInterior,        // triangle meets an interior-type domain element
  kSelfIntersection,
  kCount
};
std::string_view simplifyTestName(SimplifyTest test);

struct TriangleQuality {
  double minAngleDegrees = 0;   // smallest angle of any triangle
  double meanMinAngleDegrees = 0;
  int64_t below10Degrees = 0;   // triangles whose smallest angle is below 10 degrees
  double maxAspectRatio = 0;    // longest edge / (2 sqrt(3) inradius), 1 for equilateral
};

struct SimplifyStats {
  int64_t inputTriangles = 0, outputTriangles = 0;
  int64_t inputVertices = 0, outputVertices = 0;
  // Triangles not on facets against the void outside (label0 != -1): the
  // counts the paper's figures give.
  int64_t inputInnerTriangles = 0, outputInnerTriangles = 0;
  int64_t collapsesTried = 0;  // edges popped and tested
  int64_t collapsesAccepted = 0;
  int64_t placementsTried = 0;  // candidate positions tested
  int64_t movesTried = 0, movesAccepted = 0;  // smoothing
  int64_t deferred = 0;  // edges handed to a later phase (slab borders)
  std::array<int64_t, static_cast<int>(SimplifyTest::kCount)> collapseRefusals{};
  std::array<int64_t, static_cast<int>(SimplifyTest::kCount)> moveRefusals{};
  std::array<int64_t, static_cast<int>(SimplifyTest::kCount)> testCalls{};
  std::array<double, static_cast<int>(SimplifyTest::kCount)> testSeconds{};
  CollisionCounters collision;
  int phases = 0;
  int slabCells = 0;  // slab width (index cells) along the longest axis; 0: serial
  int sweeps = 0;  // final sweeps run
  int64_t serialCollapses = 0;  // accepted in the final serial pass
  double serialSeconds = 0;     // in serial phases (one core busy)
  double sweepSeconds = 0;      // in the final sweeps (their phases included above)
  int64_t sweepCollapses = 0;   // accepted in the final sweeps
  TriangleQuality quality;
  double seconds = 0;
  double collapsesPerSecond() const { return seconds > 0 ? static_cast<double>(collapsesAccepted) / seconds : 0; }
};

struct SimplifyResult {
  SimplifyStats stats;
  // Input vertex index -> output index, -1 for vertices merged away.
  std::vector<int32_t> vertexMap;
};

// Simplifies `mesh` in place (output compacted; vertexIds kept for surviving
// vertices). `domain` is the label grid the mesh separates (it must separate
// it correctly to begin with: the tests keep what holds, they do not repair).
// Throws InputError for an inconsistent mesh or a vertex outside the domain,
// ConfigError for bad options.
SimplifyResult simplifySurface(SurfaceMesh& mesh, const DomainLabels& domain, const SimplifyOptions& options = {},
                               ProgressSink& progress = nullProgress());

// 4 sqrt(3) area / (sum of squared edge lengths): 1 for an equilateral
// triangle, 0 for a degenerate one; about sqrt(3) sin(angle) for a needle.
double triangleShapeQuality(const Vec3& a, const Vec3& b, const Vec3& c);

// Triangle quality of a mesh (degenerate triangles count with angle 0).
TriangleQuality measureTriangleQuality(const SurfaceMesh& mesh);

}  // namespace grainmesh
