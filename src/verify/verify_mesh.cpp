#include "grainmesh/verify/verify_mesh.hpp"

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <ctime>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "grainmesh/errors.hpp"
#include "grainmesh/util/atomic_file.hpp"

namespace grainmesh {
namespace {

using Clock = std::chrono::steady_clock;
double cpuSeconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

constexpr int64_t kVerifyMaxGridCells = int64_t{1} << 25;

// Cells of `cellVoxels` voxels, widened to the mean triangle extent so a
// coarse (simplified) mesh does not list each triangle in many cells.
TriangleGridOptions gridOptions(const VolumeHeader& header, const SurfaceMesh& mesh, const VerifyOptions& options) {
  TriangleGridOptions grid = separationGridOptions(header, options.separation.paddingVoxels);
  // One-voxel cells up to about 320^3 voxels (8 bytes of offsets per cell).
  grid.maxCells = kVerifyMaxGridCells;
  // Sums of the triangles' extents over fixed chunks, added in order: the
  // same cell size for any thread count.
  const auto triangleCount = static_cast<int64_t>(mesh.triangles.size());
  constexpr int64_t kChunk = 65536;
  std::vector<std::array<double, 3>> partial(static_cast<size_t>((triangleCount + kChunk - 1) / kChunk));
  tbb::parallel_for(tbb::blocked_range<size_t>(0, partial.size(), 1), [&](const auto& range) {
    for (size_t chunk = range.begin(); chunk < range.end(); ++chunk) {
      std::array<double, 3> sum{};
      const int64_t last = std::min(triangleCount, static_cast<int64_t>(chunk + 1) * kChunk);
      for (int64_t t = static_cast<int64_t>(chunk) * kChunk; t < last; ++t) {
        const auto& v = mesh.triangles[t];
        for (int k = 0; k < 3; ++k) {
          const double low = std::min({mesh.vertices[v[0]][k], mesh.vertices[v[1]][k], mesh.vertices[v[2]][k]});
          const double high = std::max({mesh.vertices[v[0]][k], mesh.vertices[v[1]][k], mesh.vertices[v[2]][k]});
          sum[k] += high - low;
        }
      }
      partial[chunk] = sum;
    }
  });
  std::array<double, 3> extent{};
  for (const auto& sum : partial) {
    for (int k = 0; k < 3; ++k) extent[k] += sum[k];
  }
  const double count = std::max<double>(1.0, static_cast<double>(mesh.triangles.size()));
  for (int k = 0; k < 3; ++k) {
    const double voxel = std::fabs(header.spacing[k]) > 0 ? std::fabs(header.spacing[k]) : 1.0;
    grid.cellSize[k] = std::max(options.gridCellVoxels * voxel, extent[k] / count);
  }
  return grid;
}

nlohmann::json edgeList(const std::vector<EdgeRecord>& edges) {
  nlohmann::json list = nlohmann::json::array();
  for (const EdgeRecord& edge : edges) list.push_back({{"vertices", {edge.v0, edge.v1}}, {"triangles", edge.triangles}});
  return list;
}

nlohmann::json directedJson(const DirectedDistance& distance) {
  return {{"max", distance.max}, {"mean", distance.mean}, {"samples", distance.samples}};
}

}  // namespace

std::vector<std::string> VerifyReport::failures() const {
  std::vector<std::string> reasons;
  auto add = [&](int64_t count, const char* what) {
    if (count > 0) reasons.push_back(fmt::format("{} {}", count, what));
  };
  add(separation.violations, "voxel separation violations");
  add(mesh.intersections.intersectingPairs, "intersecting triangle pairs");
  add(mesh.degenerateTriangles, "degenerate triangles");
  add(mesh.badLabelTriangles, "triangles with bad label pairs");
  add(mesh.edges.openEdges, "open edges");
  add(mesh.edges.nonManifoldEdges, "non-manifold edges that are not boundary edges");
  add(mesh.edges.windingErrors, "edges with inconsistent winding");
  return reasons;
}

int64_t verifyWorkingBytes(const VolumeHeader& header, int64_t triangles, const VerifyOptions& options) {
  const Dims& d = header.dims;
  const int64_t pad = 2 * (options.separation.paddingVoxels + 1);
  const int64_t sliceVoxels = (d.nx + pad) * (d.ny + pad);
  const int64_t cells = std::min(sliceVoxels * (d.nz + pad), kVerifyMaxGridCells);
  constexpr int64_t kOffsetBytes = 8, kTriangleBytes = 32, kSlabVoxelBytes = 16;
  return cells * kOffsetBytes + triangles * kTriangleBytes +
         (options.separation.slabSlices + 2) * sliceVoxels * kSlabVoxelBytes;
}

std::string describeViolation(const SeparationViolation& v) {
  const std::string seen = v.seenLabel == kSeenOnSurface    ? "on the surface"
                           : v.seenLabel == kSeenUnresolved ? "unresolved"
                                                            : fmt::format("sees {}", v.seenLabel);
  return fmt::format("voxel ({}, {}, {}): label {}, {}", v.voxel[0], v.voxel[1], v.voxel[2], v.expectedLabel, seen);
}

SeparationStats verifySeparation(VolumeReader& volume, const SurfaceMesh& mesh, const VerifyOptions& options,
                                 ProgressSink& progress) {
  validateMeshIndices(mesh);
  const TriangleGrid grid = TriangleGrid::build(mesh, gridOptions(volume.header(), mesh, options));
  SeparationOptions separationOptions = options.separation;
  separationOptions.maxListedViolations = options.maxListed;
  return checkSeparation(volume, mesh, grid, separationOptions, progress);
}

VerifyReport verifyMesh(VolumeReader& volume, const SurfaceMesh& mesh, const VerifyOptions& options,
                        ProgressSink& progress) {
  const auto start = Clock::now();
  validateMeshIndices(mesh);
  VerifyReport report;
  report.volumeSource = volume.source();
  report.dims = volume.header().dims;
  report.vertices = static_cast<int64_t>(mesh.vertices.size());
  report.triangles = static_cast<int64_t>(mesh.triangles.size());

  // The grid and the vertex stars are freed before the topology analysis,
  // so the peak is the larger of the two phases, not their sum (beside the
  // mesh: 110 -> 74 bytes a triangle on a 1.95 M-triangle surface).
  auto phase = Clock::now();
  double cpu = 0;
  {
    const TriangleGrid grid = TriangleGrid::build(mesh, gridOptions(volume.header(), mesh, options));
    report.timings.grid = secondsSince(phase);

    SeparationOptions separationOptions = options.separation;
    separationOptions.maxListedViolations = options.maxListed;
    cpu = cpuSeconds();
    report.separation = checkSeparation(volume, mesh, grid, separationOptions, progress);
    report.timings.separation = report.separation.seconds;
    report.timings.separationCpu = cpuSeconds() - cpu;

    phase = Clock::now();
    cpu = cpuSeconds();
    {
      // checkMesh, part by part with timings.
      const MeshCheckOptions meshOptions{.maxListed = options.maxListed};
      auto part = Clock::now();
      checkTriangles(mesh, meshOptions, report.mesh);
      report.timings.triangleChecks = secondsSince(part);
      part = Clock::now();
      const VertexStars stars = VertexStars::build(mesh);
      report.timings.vertexStars = secondsSince(part);
      part = Clock::now();
      report.mesh.edges = checkEdges(mesh, stars, meshOptions);
      report.timings.edgeChecks = secondsSince(part);
      part = Clock::now();
      report.mesh.intersections = checkSelfIntersections(mesh, grid, stars, meshOptions);
      report.timings.intersections = secondsSince(part);
      part = Clock::now();
      report.mesh.quality = measureQuality(mesh);
      report.timings.quality = secondsSince(part);
    }
    report.timings.meshChecks = secondsSince(phase);
    report.timings.meshChecksCpu = cpuSeconds() - cpu;

  }

  phase = Clock::now();
  const MeshTopology topology = analyzeTopology(mesh, {.listBoundaryElements = false});
  report.facets = static_cast<int64_t>(topology.facets.size());
  report.boundaryEdges = topology.boundaryEdgeCount;
  report.closedBoundaryEdges = topology.closedBoundaryEdgeCount;
  report.boundaryVertices = topology.boundaryVertexCount;
  report.topology = topology.checks;
  report.timings.topology = secondsSince(phase);

  if (options.reference != nullptr) {
    phase = Clock::now();
    report.hausdorff = hausdorffDistance(mesh, *options.reference, options.hausdorff);
    report.timings.hausdorff = secondsSince(phase);
  }
  report.timings.total = secondsSince(start);
  return report;
}

std::string verifyReportToJson(const VerifyReport& report) {
  using nlohmann::json;
  const SeparationStats& s = report.separation;
  json violations = json::array();
  for (const SeparationViolation& v : s.listed) {
    violations.push_back({{"voxel", {v.voxel[0], v.voxel[1], v.voxel[2]}},
                          {"expected_label", v.expectedLabel},
                          {"seen_label", v.seenLabel},
                          {"triangle", v.triangle}});
  }
  const MeshCheckStats& m = report.mesh;
  json pairs = json::array();
  for (const TrianglePair& pair : m.intersections.listed) pairs.push_back({pair.first, pair.second});
  const TopologyChecks& t = report.topology;
  json root = {
      {"passed", report.passed()},
      {"failures", report.failures()},
      {"volume", {{"source", report.volumeSource}, {"dims", {report.dims.nx, report.dims.ny, report.dims.nz}}}},
      {"mesh",
       {{"vertices", report.vertices},
        {"triangles", report.triangles},
        {"facets", report.facets},
        {"boundary_edges", report.boundaryEdges},
        {"closed_boundary_edges", report.closedBoundaryEdges},
        {"boundary_vertices", report.boundaryVertices}}},
      {"separation",
       {{"checked_voxels", s.checkedVoxels},
        {"unknown_voxels", s.unknownVoxels},
        {"violations", s.violations},
        {"on_surface", s.onSurfaceVoxels},
        {"unresolved", s.unresolvedVoxels},
        {"rays_cast", s.raysCast},
        {"ray_retries", s.rayRetries},
        {"escaped_rays", s.escapedRays},
        {"triangle_tests", s.triangleTests},
        {"listed", violations}}},
      {"triangles",
       {{"degenerate", m.degenerateTriangles},
        {"bad_labels", m.badLabelTriangles},
        {"listed_degenerate", m.listedDegenerate},
        {"listed_bad_labels", m.listedBadLabels}}},
      {"edges",
       {{"edges", m.edges.edges},
        {"manifold", m.edges.manifoldEdges},
        {"boundary_segments", m.edges.boundaryEdges},
        {"boundary_segments_more_than_three_facets", m.edges.boundaryEdgesWithMoreThanThreeFacets},
        {"open", m.edges.openEdges},
        {"non_manifold", m.edges.nonManifoldEdges},
        {"winding_errors", m.edges.windingErrors},
        {"listed_open", edgeList(m.edges.listedOpen)},
        {"listed_non_manifold", edgeList(m.edges.listedNonManifold)},
        {"listed_winding", edgeList(m.edges.listedWinding)}}},
      {"intersections",
       {{"candidate_pairs", m.intersections.candidatePairs},
        {"intersecting_pairs", m.intersections.intersectingPairs},
        {"duplicate_triangles", m.intersections.duplicateTriangles},
        {"listed", pairs}}},
      {"quality",
       {{"min_angle_histogram", m.quality.minAngleHistogram},
        {"bin_degrees", 5},
        {"smallest_angle", m.quality.smallestAngle},
        {"mean_min_angle", m.quality.meanMinAngle}}},
      {"paper_structure",
       {{"holds", t.propertyHolds()},
        {"curve_edges_not_three_facets", t.curveEdgesNotThreeFacets},
        {"boundary_edges_with_varying_facets", t.boundaryEdgesWithVaryingFacets},
        {"boundary_vertices_not_four_edges", t.boundaryVerticesNotFourEdges}}},
      {"timings_seconds",
       {{"grid", report.timings.grid},
        {"separation", report.timings.separation},
        {"separation_cpu", report.timings.separationCpu},
        {"mesh_checks", report.timings.meshChecks},
        {"mesh_checks_cpu", report.timings.meshChecksCpu},
        {"triangle_checks", report.timings.triangleChecks},
        {"vertex_stars", report.timings.vertexStars},
        {"edge_checks", report.timings.edgeChecks},
        {"intersections", report.timings.intersections},
        {"quality", report.timings.quality},
        {"topology", report.timings.topology},
        {"hausdorff", report.timings.hausdorff},
        {"total", report.timings.total}}},
  };
  if (report.hausdorff) {
    const HausdorffResult& h = *report.hausdorff;
    root["hausdorff"] = {{"max", h.hausdorff},
                         {"mesh_to_reference", directedJson(h.meshToReference)},
                         {"reference_to_mesh", directedJson(h.referenceToMesh)},
                         {"sample_spacing", h.sampleSpacing}};
  } else {
    root["hausdorff"] = nullptr;
  }
  return root.dump(2) + "\n";
}

std::string formatVerifySummary(const VerifyReport& report) {
  const SeparationStats& s = report.separation;
  const MeshCheckStats& m = report.mesh;
  std::string text;
  text += fmt::format("volume:         {} ({} x {} x {})\n", report.volumeSource, report.dims.nx, report.dims.ny,
                      report.dims.nz);
  text += fmt::format("mesh:           {} vertices, {} triangles, {} facets, {} boundary edges ({} closed), {} "
                      "boundary vertices\n",
                      report.vertices, report.triangles, report.facets, report.boundaryEdges,
                      report.closedBoundaryEdges, report.boundaryVertices);
  text += fmt::format("separation:     {} violations in {} voxels ({} unknown skipped; {} on the surface, {} "
                      "unresolved; {} rays cast, {} retried)\n",
                      s.violations, s.checkedVoxels, s.unknownVoxels, s.onSurfaceVoxels, s.unresolvedVoxels,
                      s.raysCast, s.rayRetries);
  for (const SeparationViolation& v : s.listed) text += "  " + describeViolation(v) + "\n";
  text += fmt::format("intersections:  {} intersecting triangle pairs{} ({} candidates)\n",
                      m.intersections.intersectingPairs,
                      m.intersections.duplicateTriangles > 0
                          ? fmt::format(", {} of them duplicate triangles", m.intersections.duplicateTriangles)
                          : std::string(),
                      m.intersections.candidatePairs);
  for (const TrianglePair& pair : m.intersections.listed) {
    text += fmt::format("  triangles {} and {}\n", pair.first, pair.second);
  }
  text += fmt::format("triangles:      {} degenerate, {} with bad labels\n", m.degenerateTriangles,
                      m.badLabelTriangles);
  text += fmt::format("edges:          {} manifold, {} on boundary edges ({} with more than three facets), {} open, "
                      "{} non-manifold, {} winding errors\n",
                      m.edges.manifoldEdges, m.edges.boundaryEdges, m.edges.boundaryEdgesWithMoreThanThreeFacets,
                      m.edges.openEdges, m.edges.nonManifoldEdges, m.edges.windingErrors);
  text += fmt::format("min angle:      smallest {:.2f}, mean {:.2f} degrees; histogram (5-degree bins):",
                      m.quality.smallestAngle, m.quality.meanMinAngle);
  for (int64_t count : m.quality.minAngleHistogram) text += fmt::format(" {}", count);
  text += "\n";
  if (!report.topology.propertyHolds()) {
    text += fmt::format("paper structure: {} curve edges without three facets, {} boundary vertices without four "
                        "edges (informational)\n",
                        report.topology.curveEdgesNotThreeFacets, report.topology.boundaryVerticesNotFourEdges);
  }
  if (report.hausdorff) {
    const HausdorffResult& h = *report.hausdorff;
    text += fmt::format("hausdorff:      {:.6g} (mesh to reference max {:.6g} mean {:.6g}; reference to mesh max "
                        "{:.6g} mean {:.6g})\n",
                        h.hausdorff, h.meshToReference.max, h.meshToReference.mean, h.referenceToMesh.max,
                        h.referenceToMesh.mean);
  }
  text += fmt::format("time:           {:.2f} s (separation {:.2f} s, {:.2f} s CPU; mesh checks {:.2f} s, {:.2f} s CPU)\n",
                      report.timings.total, report.timings.separation, report.timings.separationCpu,
                      report.timings.meshChecks, report.timings.meshChecksCpu);
  const auto failures = report.failures();
  if (failures.empty()) {
    text += "result:         PASS\n";
  } else {
    text += "result:         FAIL:";
    for (size_t i = 0; i < failures.size(); ++i) text += (i == 0 ? " " : "; ") + failures[i];
    text += "\n";
  }
  return text;
}

void writeVerifyReportJson(const std::filesystem::path& path, const VerifyReport& report) {
  AtomicOutputPath output(path);
  {
    std::ofstream stream(output.temporaryPath(), std::ios::binary);
    stream << verifyReportToJson(report);
    stream.flush();
    if (!stream) throw ResourceError("cannot write verify report " + path.string());
  }
  output.commit();
}

}  // namespace grainmesh
