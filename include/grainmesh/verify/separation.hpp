#pragma once
// The separation check (docs/formats.md, "separates the volume correctly"):
// every voxel centre must lie in the region of its own label as seen from the
// mesh. A path from the centre first leaves through some triangle; the label
// on the triangle's side facing the path (label0 behind the right-hand normal,
// label1 in front) is the label seen. A path that meets nothing sees the void.
//
// Paths. A voxel whose lattice segment to its -x neighbour's centre (else
// -y, else -z: the first such neighbour that saw a label) meets no triangle
// takes that segment and goes on as the neighbour's path, so it sees what the
// neighbour sees. A voxel with no such neighbour (every segment back is
// blocked by the surface, or leads out of the lattice or to an unknown
// voxel) casts a straight ray. For a mesh that bounds every region
// consistently this is the label that any ray sees; only the few voxels
// walled in on their -x, -y and -z sides cost a ray.
//
// Exactness: whether a segment or ray meets a triangle is decided with exact
// orientation predicates; the order of two crossings along a ray with
// rigorous error intervals. A ray through an edge or vertex, in a triangle's
// plane, or with two crossings too close to order, is cast again in another
// direction, so a result of 0 violations is a proof.
#include <array>
#include <cstdint>
#include <vector>

#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/util/progress.hpp"
#include "grainmesh/verify/triangle_grid.hpp"

namespace grainmesh {

// Special values of SeparationViolation::seenLabel.
inline constexpr int32_t kSeenOnSurface = -3;   // the centre lies on a triangle
inline constexpr int32_t kSeenUnresolved = -4;  // every ray direction was degenerate

struct SeparationViolation {
  std::array<int64_t, 3> voxel{};  // x, y, z (may be outside the volume, see padding)
  int32_t expectedLabel = 0;
  int32_t seenLabel = 0;
  int32_t triangle = -1;  // first triangle the ray left through, -1 if none
};

struct SeparationOptions {
  // Layers of void voxels checked around the volume (they must see the void).
  int paddingVoxels = 1;
  // Voxel slices read and processed together (parallel over their rows and
  // the triangles near them).
  int slabSlices = 8;
  // Ray directions tried per voxel before it is reported as unresolved.
  int maxRayDirections = 16;
  size_t maxListedViolations = 100;
};

struct SeparationStats {
  int64_t checkedVoxels = 0;  // including padding voxels
  int64_t unknownVoxels = 0;  // label -2, skipped
  int64_t violations = 0;
  int64_t onSurfaceVoxels = 0;   // part of violations
  int64_t unresolvedVoxels = 0;  // part of violations
  int64_t raysCast = 0;          // voxels that cast a ray of their own (the others reuse a neighbour's)
  int64_t rayRetries = 0;        // voxels that needed another ray direction
  int64_t escapedRays = 0;       // rays that met nothing (saw the void)
  int64_t triangleTests = 0;     // ray-triangle tests
  std::vector<SeparationViolation> listed;  // the first ones in (z, y, x) order
  double seconds = 0;
};

// The default grid for a mesh over a volume: cells of one voxel, covering
// the padded voxel grid and the mesh.
TriangleGridOptions separationGridOptions(const VolumeHeader& header, int paddingVoxels);

// Reads every slice of `volume` once. Degenerate triangles are ignored (they
// cannot be crossed); the mesh checks report them. Deterministic for any
// thread count.
SeparationStats checkSeparation(VolumeReader& volume, const SurfaceMesh& mesh, const TriangleGrid& grid,
                                const SeparationOptions& options, ProgressSink& progress = nullProgress());

// The label seen from point p by a ray in `direction` (unnormalised), or
// kSeenOnSurface / kSeenUnresolved. `retries` is set to the number of extra
// directions needed. Exposed for tests.
int32_t labelSeenFrom(const Vec3& p, const SurfaceMesh& mesh, const TriangleGrid& grid, int maxRayDirections,
                      int& retries);

}  // namespace grainmesh
