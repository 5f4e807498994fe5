// grainmesh extract VOLUME -o MESH.ply [--facets FACETS.csv]: the midpoint
// surface by marching tetrahedra, its boundary topology and facet table.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <ctime>

#include <nlohmann/json.hpp>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"
#include "grainmesh/extract/facet_table.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/mesh_io.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "grainmesh/util/memory.hpp"

namespace grainmesh::cli {
namespace {

struct ExtractArguments {
  std::string volume;
  std::string output;
  std::string facets;
  std::string dataset = "/labels";
  std::string reportJson;
  bool ascii = false;
  bool doublePrecision = false;
};

double secondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// CPU time of all threads so far: with other jobs on the machine, wall time
// alone says little about the work done.
double cpuSeconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

int64_t pageFaults() {
  rusage usage{};
  ::getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt + usage.ru_majflt;
}

// True when float coordinates resolve the surface-vertex lattice (1/12 voxel)
// to better than 1/64 of its step everywhere in the padded volume.
bool floatKeepsLattice(const VolumeHeader& header) {
  const std::array<int64_t, 3> counts{header.dims.nx, header.dims.ny, header.dims.nz};
  for (int axis = 0; axis < 3; ++axis) {
    const double spacing = std::fabs(header.spacing[axis]);
    const double farthest = std::max(std::fabs(header.origin[axis] - spacing),
                                     std::fabs(header.origin[axis] + spacing * static_cast<double>(counts[axis])));
    const double floatStep = farthest * std::numeric_limits<float>::epsilon();
    if (floatStep > spacing / 12.0 / 64.0) return false;
  }
  return true;
}

void run(const ExtractArguments& arguments, const GlobalOptions& global) {
  const auto start = std::chrono::steady_clock::now();
  const std::vector<std::filesystem::path> inputs{arguments.volume};
  checkSurfaceMeshExtension(arguments.output, "-o");
  checkOutputPath("-o", arguments.output, inputs);
  const std::filesystem::path facetPath =
      arguments.facets.empty() ? defaultFacetTablePath(arguments.output) : std::filesystem::path(arguments.facets);
  checkOutputPath("--facets", facetPath, inputs);
  if (!arguments.reportJson.empty()) checkOutputPath("--report-json", arguments.reportJson, inputs);
  const VolumeReadOptions readOptions = labelsOnlyReadOptions(arguments.volume, arguments.dataset);
  auto reader = openVolumeReader(arguments.volume, readOptions);
  const VolumeHeader header = reader->header();
  const Dims dims = header.dims;
  auto progress = makeProgressSink(global);
  double cpu = cpuSeconds();
  int64_t faults = pageFaults();
  auto cpuStep = [&cpu, &faults] {
    const double now = cpuSeconds(), step = now - cpu;
    const int64_t nowFaults = pageFaults();
    const std::string text = fmt::format("{:.2f} s CPU, {} page faults", step, nowFaults - faults);
    cpu = now;
    faults = nowFaults;
    return text;
  };
  ExtractResult extracted = extractMidpointSurface(*reader, {}, *progress);
  reader.reset();
  if (extracted.mesh.triangles.empty()) {
    // As `run`: no region means no surface, not an empty file that verifies.
    throw InputError(fmt::format("{}: every voxel is void (label -1); there is no boundary surface to extract",
                                 arguments.volume));
  }
  const ExtractStats& stats = extracted.stats;
  spdlog::info("midpoint surface of {} x {} x {}: {} vertices, {} triangles in {:.2f} s ({:.2f} M triangles/s)",
               dims.nx, dims.ny, dims.nz, extracted.mesh.vertexCount(), extracted.mesh.triangleCount(), stats.seconds,
               stats.seconds > 0 ? static_cast<double>(stats.triangles) / stats.seconds / 1e6 : 0.0);
  spdlog::debug("extraction: {}, peak memory {}", cpuStep(), formatBytes(peakResidentBytes()));
  spdlog::debug("cubes {} ({} mixed); tetrahedra interior {}, facet {}, edge {}, vertex {}; vertices on edges {}, "
                "faces {}, tetrahedra {}",
                stats.cubes, stats.mixedCubes, stats.tetrahedra[1], stats.tetrahedra[2], stats.tetrahedra[3],
                stats.tetrahedra[4], stats.edgeVertices, stats.faceVertices, stats.tetVertices);

  const auto topologyStart = std::chrono::steady_clock::now();
  const MeshTopology topology = analyzeTopology(extracted.mesh, {.listBoundaryElements = false});
  const TopologyChecks& checks = topology.checks;
  spdlog::debug("topology: {}, peak memory {}", cpuStep(), formatBytes(peakResidentBytes()));
  spdlog::info("{} facets, {} boundary edges ({} closed loops), {} boundary vertices ({:.2f} s)",
               topology.facets.size(), topology.boundaryEdgeCount, topology.closedBoundaryEdgeCount,
               topology.boundaryVertexCount,
               secondsSince(topologyStart));
  if (checks.propertyHolds()) {
    spdlog::info("three facets at every boundary edge, four boundary edges at every boundary vertex");
  } else {
    spdlog::warn("topology check failed: {} open, {} fold, {} misoriented mesh edges; {} curve edges without three "
                 "facets, {} boundary edges with varying facets, {} boundary vertices without four edges",
                 checks.openEdges, checks.foldEdges, checks.misorientedEdges, checks.curveEdgesNotThreeFacets,
                 checks.boundaryEdgesWithVaryingFacets, checks.boundaryVerticesNotFourEdges);
  }

  const auto writeStart = std::chrono::steady_clock::now();
  // Surface vertices sit on a 1/12-voxel lattice; float keeps them apart by
  // a wide margin for ordinary volumes, but not far from the origin.
  bool doublePrecision = arguments.doublePrecision;
  if (!doublePrecision && !floatKeepsLattice(header)) {
    spdlog::info("writing double coordinates: float cannot resolve 1/12 voxel this far from the origin");
    doublePrecision = true;
  }
  writeSurfaceMesh(arguments.output, extracted.mesh, {.ascii = arguments.ascii, .floatPly = !doublePrecision});
  writeFacetTable(facetPath, topology);
  spdlog::debug("writing: {}", cpuStep());
  if (!arguments.reportJson.empty()) {
    const nlohmann::json report = {
        {"volume", arguments.volume},
        {"output", arguments.output},
        {"dims", {dims.nx, dims.ny, dims.nz}},
        {"triangles", extracted.mesh.triangleCount()},
        {"vertices", extracted.mesh.vertexCount()},
        {"extract_seconds", stats.seconds},
        {"triangles_per_second", stats.seconds > 0 ? static_cast<double>(stats.triangles) / stats.seconds : 0.0},
        {"facets", topology.facets.size()},
        {"boundary_edges", topology.boundaryEdgeCount},
        {"boundary_vertices", topology.boundaryVertexCount},
        {"topology_property_holds", checks.propertyHolds()},
        {"total_seconds", secondsSince(start)},
        {"peak_memory_bytes", peakResidentBytes()}};
    writeFileAtomically(arguments.reportJson, report.dump(2) + "\n");
  }
  spdlog::info("wrote {} and {} ({:.2f} s); total {:.2f} s, peak memory {}", arguments.output, facetPath.string(),
               secondsSince(writeStart), secondsSince(start), formatBytes(peakResidentBytes()));
}

void setup(CLI::App& app, GlobalOptions& global) {
  auto* command = app.add_subcommand("extract", "Extract the midpoint surface (marching tetrahedra) of a label volume");
  auto arguments = std::make_shared<ExtractArguments>();
  command->add_option("volume", arguments->volume, "Label volume (.h5, .dream3d, .vdb), fully segmented")->required();
  command->add_option("-o,--output", arguments->output, "Output mesh (.ply, .drc or .dream3d, by extension)")->required();
  command->add_option("--facets", arguments->facets, "Facet table CSV (default: MESH.facets.csv beside the mesh)");
  command->add_option("--dataset", arguments->dataset, "HDF5 labels dataset (or DREAM.3D FeatureIds path)");
  command->add_option("--report-json", arguments->reportJson, "Write counts and timings as JSON here");
  command->add_flag("--ascii", arguments->ascii, "Write ascii PLY instead of binary_little_endian");
  command->add_flag("--double", arguments->doublePrecision, "Write vertex coordinates as double instead of float");
  command->callback([arguments, &global] { run(*arguments, global); });
}

GRAINMESH_REGISTER_COMMAND(50, setup);

}  // namespace
}  // namespace grainmesh::cli
