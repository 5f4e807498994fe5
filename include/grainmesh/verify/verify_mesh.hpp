#pragma once
// `grainmesh verify`: an exact check that a boundary mesh separates a label
// volume correctly (docs/formats.md), independent of how the mesh was made,
// plus a structural check of the mesh and a summary (issue 4, "Verifier").
//
// The mesh passes when
//  - every voxel centre (and a layer of void voxels around the volume) sees
//    its own label (separation.hpp); unknown (-2) voxels are skipped;
//  - no triangle has bad labels or is degenerate, no two triangles meet except
//    at shared vertices and edges, and every mesh edge is manifold or a
//    boundary edge with consistent winding (mesh_checks.hpp).
// Deviations from the paper's structure (boundary edges with other than three
// facets, boundary vertices with other than four edges) are reported but do
// not fail the check.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "grainmesh/util/progress.hpp"
#include "grainmesh/verify/hausdorff.hpp"
#include "grainmesh/verify/mesh_checks.hpp"
#include "grainmesh/verify/separation.hpp"

namespace grainmesh {

struct VerifyOptions {
  SeparationOptions separation;
  size_t maxListed = 20;  // listed violations / edges / pairs of each kind
  // Grid cells are this many voxels wide (scaled up for meshes with large
  // triangles).
  double gridCellVoxels = 1.0;
  // Compare with this mesh (sampled symmetric Hausdorff distance) when set.
  const SurfaceMesh* reference = nullptr;
  HausdorffOptions hausdorff;
};

struct VerifyTimings {
  double grid = 0, separation = 0, meshChecks = 0, topology = 0, hausdorff = 0, total = 0;  // wall seconds
  // Parts of meshChecks (wall seconds); vertexStars builds the adjacency
  // that the edge and intersection checks share.
  double triangleChecks = 0, vertexStars = 0, edgeChecks = 0, intersections = 0, quality = 0;
  // Process CPU seconds (all threads) of the two main phases: comparable on a
  // busy machine where wall time is not.
  double separationCpu = 0, meshChecksCpu = 0;
};

struct VerifyReport {
  std::string volumeSource;
  Dims dims;
  int64_t vertices = 0, triangles = 0;
  // Boundary topology (mesh/topology.hpp): facets, boundary edges (polylines,
  // of which some are closed loops) and boundary vertices.
  int64_t facets = 0, boundaryEdges = 0, closedBoundaryEdges = 0, boundaryVertices = 0;
  TopologyChecks topology;
  SeparationStats separation;
  MeshCheckStats mesh;
  std::optional<HausdorffResult> hausdorff;
  VerifyTimings timings;

  // Reasons for failure, empty when the mesh passes.
  std::vector<std::string> failures() const;
  bool passed() const { return failures().empty(); }
};

// An upper estimate of verifyMesh's working memory beside the mesh itself
// (grid offsets, grid lists, vertex stars, the separation slabs), for memory
// plans. On the 1.95 M-triangle 800x213x71 surface it gives 195 MB where the
// heap peak beside the mesh was 127 MB.
int64_t verifyWorkingBytes(const VolumeHeader& header, int64_t triangles, const VerifyOptions& options = {});

// Throws InputError for a mesh with out-of-range indices or non-finite
// coordinates; everything else is reported.
VerifyReport verifyMesh(VolumeReader& volume, const SurfaceMesh& mesh, const VerifyOptions& options,
                        ProgressSink& progress = nullProgress());

// The separation check of verifyMesh alone (its grid built and freed
// inside): what `grainmesh simplify` checks of its input, whose guarantee
// holds only for a surface that separates the volume to begin with.
SeparationStats verifySeparation(VolumeReader& volume, const SurfaceMesh& mesh, const VerifyOptions& options,
                                 ProgressSink& progress = nullProgress());
// "voxel (x, y, z): label L, sees M" (or "on the surface", "unresolved").
std::string describeViolation(const SeparationViolation& violation);
// The report as JSON (keys: passed, failures, volume, mesh, separation,
// triangles, edges, intersections, quality, paper_structure, hausdorff,
// timings_seconds) and as a short text
// for people.
std::string verifyReportToJson(const VerifyReport& report);
std::string formatVerifySummary(const VerifyReport& report);
// Writes verifyReportToJson atomically; ResourceError when it cannot.
void writeVerifyReportJson(const std::filesystem::path& path, const VerifyReport& report);

}  // namespace grainmesh
