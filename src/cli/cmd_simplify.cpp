// grainmesh simplify VOLUME MESH.ply -o OUT.ply: smooth-and-simplify a
// separating surface against the label volume it came from (paper 5.1-5.2).
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"
#include "grainmesh/io/mesh_io.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/simplify/simplify.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "grainmesh/util/memory.hpp"
#include "grainmesh/verify/mesh_checks.hpp"
#include "grainmesh/verify/verify_mesh.hpp"

namespace grainmesh::cli {
namespace {

struct SimplifyArguments {
  std::string volume;
  std::string mesh;
  std::string output;
  std::string dataset = "/labels";
  std::string reportJson;
  bool noSmoothing = false;
  bool noFallbacks = false;
  bool serial = false;
  bool ascii = false;
  bool floatPrecision = false;
  int64_t target = 0;
  double indexCell = SimplifyOptions{}.indexCellVoxels;
  int slabCells = SimplifyOptions{}.slabCells;
  bool smoothNeighbours = false;
  bool halfStep = false;
  bool requeueRing = false;
  int finalSweeps = SimplifyOptions{}.finalSweeps;
  double minStep = SimplifyOptions{}.minSmoothingStep;
  double minQuality = SimplifyOptions{}.minTriangleQuality;
  bool noInputCheck = false;
};

double secondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void logStats(const SimplifyStats& stats) {
  spdlog::info("triangles {} -> {} ({:.1f}x), excluding facets against the outside void {} -> {} ({:.1f}x); "
               "vertices {} -> {}",
               stats.inputTriangles, stats.outputTriangles,
               stats.outputTriangles > 0 ? static_cast<double>(stats.inputTriangles) / stats.outputTriangles : 0.0,
               stats.inputInnerTriangles, stats.outputInnerTriangles,
               stats.outputInnerTriangles > 0
                   ? static_cast<double>(stats.inputInnerTriangles) / stats.outputInnerTriangles
                   : 0.0,
               stats.inputVertices, stats.outputVertices);
  spdlog::info("collapses: {} tried, {} accepted ({:.0f}/s; {} in the final serial pass), {} placements tested; "
               "smoothing moves {} tried, {} accepted; {} edges deferred across {} phases ({} final sweeps); {:.2f} s",
               stats.collapsesTried, stats.collapsesAccepted, stats.collapsesPerSecond(), stats.serialCollapses,
               stats.placementsTried, stats.movesTried, stats.movesAccepted, stats.deferred, stats.phases,
               stats.sweeps, stats.seconds);
  for (int i = 0; i < static_cast<int>(SimplifyTest::kCount); ++i) {
    const auto k = static_cast<size_t>(i);
    spdlog::info("  {:<22} collapses refused {:>10}  moves refused {:>10}  calls {:>11}  {:8.2f} s",
                 simplifyTestName(static_cast<SimplifyTest>(i)), stats.collapseRefusals[k], stats.moveRefusals[k],
                 stats.testCalls[k], stats.testSeconds[k]);
  }
  spdlog::info("collision work: {} cubes, {} tetrahedra, {} exact element tests, {} refused at the domain border",
               stats.collision.cubes, stats.collision.tetrahedra, stats.collision.exactTests,
               stats.collision.refusedOutside);
  const TriangleQuality& q = stats.quality;
  spdlog::info("triangle quality: smallest angle {:.2f} deg (mean of per-triangle smallest {:.1f} deg), {} below "
               "10 deg, max aspect ratio {:.1f}",
               q.minAngleDegrees, q.meanMinAngleDegrees, q.below10Degrees, q.maxAspectRatio);
}

nlohmann::json statsJson(const SimplifyStats& stats) {
  nlohmann::json tests = nlohmann::json::object();
  for (int i = 0; i < static_cast<int>(SimplifyTest::kCount); ++i) {
    const auto k = static_cast<size_t>(i);
    tests[std::string(simplifyTestName(static_cast<SimplifyTest>(i)))] = {
        {"collapses_refused", stats.collapseRefusals[k]},
        {"moves_refused", stats.moveRefusals[k]},
        {"calls", stats.testCalls[k]},
        {"seconds", stats.testSeconds[k]}};
  }
  const TriangleQuality& q = stats.quality;
  return {{"input_triangles", stats.inputTriangles},
          {"output_triangles", stats.outputTriangles},
          {"input_inner_triangles", stats.inputInnerTriangles},
          {"output_inner_triangles", stats.outputInnerTriangles},
          {"input_vertices", stats.inputVertices},
          {"output_vertices", stats.outputVertices},
          {"collapses_tried", stats.collapsesTried},
          {"collapses_accepted", stats.collapsesAccepted},
          {"collapses_per_second", stats.collapsesPerSecond()},
          {"placements_tried", stats.placementsTried},
          {"moves_tried", stats.movesTried},
          {"moves_accepted", stats.movesAccepted},
          {"phases", stats.phases},
          {"slab_cells", stats.slabCells},
          {"sweeps", stats.sweeps},
          {"serial_collapses", stats.serialCollapses},
          {"serial_seconds", stats.serialSeconds},
          {"sweep_collapses", stats.sweepCollapses},
          {"sweep_seconds", stats.sweepSeconds},
          {"seconds", stats.seconds},
          {"tests", tests},
          {"quality",
           {{"min_angle_degrees", q.minAngleDegrees},
            {"mean_min_angle_degrees", q.meanMinAngleDegrees},
            {"below_10_degrees", q.below10Degrees},
            {"max_aspect_ratio", q.maxAspectRatio}}}};
}

// The simplifier keeps every voxel on the side it was on: for a mesh that
// does not separate this volume (another volume's surface, a hand-edited one)
// its output would be as wrong as its input, so refuse such an input.
void checkInputSeparates(const SimplifyArguments& arguments, const VolumeReadOptions& readOptions,
                         const SurfaceMesh& mesh, ProgressSink& progress) {
  const auto start = std::chrono::steady_clock::now();
  auto reader = openVolumeReader(arguments.volume, readOptions);
  VerifyOptions options;
  options.maxListed = 1;
  const SeparationStats check = verifySeparation(*reader, mesh, options, progress);
  if (check.violations > 0) {
    throw InputError(fmt::format("{} does not separate the voxels of {}: {} of {} voxels see another label (first "
                                 "{}). simplify needs a surface of this very volume, e.g. from `grainmesh extract`; "
                                 "--no-input-check skips this check",
                                 arguments.mesh, arguments.volume, check.violations, check.checkedVoxels,
                                 describeViolation(check.listed.front())));
  }
  spdlog::info("input check: {} separates all {} voxels in {:.2f} s", arguments.mesh, check.checkedVoxels,
               secondsSince(start));
}

// The simplifier keeps a closed, consistently wound surface so; what it is
// given must be one (what `verify` checks of the mesh alone, but for the
// self-intersection search: degenerate and duplicate triangles, bad label
// pairs, open, non-manifold and misoriented edges). Indices are the file's.
void checkInputMesh(const SimplifyArguments& arguments, const SurfaceMesh& mesh) {
  const auto start = std::chrono::steady_clock::now();
  validateMeshIndices(mesh);
  const MeshCheckOptions options{.maxListed = 1};
  MeshCheckStats stats;
  checkTriangles(mesh, options, stats);
  const EdgeCheckStats edges = checkEdges(mesh, options);
  std::vector<std::string> problems;
  if (stats.badLabelTriangles > 0) {
    problems.push_back(fmt::format("{} triangles with a bad label pair (first: triangle {})", stats.badLabelTriangles,
                                   stats.listedBadLabels.front()));
  }
  if (stats.degenerateTriangles > 0) {
    problems.push_back(fmt::format("{} degenerate triangles (first: triangle {})", stats.degenerateTriangles,
                                   stats.listedDegenerate.front()));
  }
  std::vector<std::array<int32_t, 4>> sorted(mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    std::array<int32_t, 3> v = mesh.triangles[t];
    std::sort(v.begin(), v.end());
    sorted[t] = {v[0], v[1], v[2], static_cast<int32_t>(t)};
  }
  std::sort(sorted.begin(), sorted.end());
  int64_t duplicates = 0;
  std::array<int32_t, 2> firstDuplicate{};
  for (size_t i = 1; i < sorted.size(); ++i) {
    if (std::equal(sorted[i].begin(), sorted[i].begin() + 3, sorted[i - 1].begin())) {
      if (duplicates++ == 0) firstDuplicate = {sorted[i - 1][3], sorted[i][3]};
    }
  }
  if (duplicates > 0) {
    problems.push_back(fmt::format("{} duplicate triangles (first: triangles {} and {})", duplicates,
                                   firstDuplicate[0], firstDuplicate[1]));
  }
  auto edgeProblem = [&](int64_t count, const std::vector<EdgeRecord>& listed, const char* kind) {
    if (count == 0) return;
    problems.push_back(fmt::format("{} {} edges (first: vertices {} - {})", count, kind, listed.front().v0,
                                   listed.front().v1));
  };
  edgeProblem(edges.openEdges, edges.listedOpen, "open");
  edgeProblem(edges.nonManifoldEdges, edges.listedNonManifold, "non-manifold");
  edgeProblem(edges.windingErrors, edges.listedWinding, "misoriented");
  if (!problems.empty()) {
    throw InputError(fmt::format("{} is not a closed multi-region surface: {}. simplify needs one, e.g. from "
                                 "`grainmesh extract` (`grainmesh verify` lists every problem)",
                                 arguments.mesh, fmt::join(problems, "; ")));
  }
  spdlog::info("input check: {} is a closed surface ({} triangles, {} edges) in {:.2f} s", arguments.mesh,
               mesh.triangles.size(), edges.edges, secondsSince(start));
}

void run(const SimplifyArguments& arguments, const GlobalOptions& global) {
  const auto start = std::chrono::steady_clock::now();
  const std::vector<std::filesystem::path> inputs{arguments.volume, arguments.mesh};
  checkSurfaceMeshExtension(arguments.output, "-o");
  checkOutputPath("-o", arguments.output, inputs);
  if (!arguments.reportJson.empty()) checkOutputPath("--report-json", arguments.reportJson, inputs);
  const VolumeReadOptions readOptions = labelsOnlyReadOptions(arguments.volume, arguments.dataset);
  DomainLabels domain;
  {
    auto reader = openVolumeReader(arguments.volume, readOptions);
    domain = DomainLabels::fromVolume(*reader);
  }
  SurfaceMesh mesh = readSurfaceMesh(arguments.mesh);
  spdlog::info("read {} ({} x {} x {}) and {} ({} triangles) in {:.2f} s", arguments.volume, domain.dims().nx,
               domain.dims().ny, domain.dims().nz, arguments.mesh, mesh.triangleCount(), secondsSince(start));
  auto progress = makeProgressSink(global);
  // The simplifier works on float32 positions (SimplifyOptions): check the
  // input as it will start.
  for (Vec3& p : mesh.vertices) p = roundedToFloat32(p);
  if (!arguments.noInputCheck) {
    checkInputMesh(arguments, mesh);
    checkInputSeparates(arguments, readOptions, mesh, *progress);
  }
  SimplifyOptions options;
  options.smoothing = !arguments.noSmoothing;
  options.fallbackPlacements = !arguments.noFallbacks;
  options.targetTriangles = arguments.target;
  options.indexCellVoxels = arguments.indexCell;
  options.smoothNeighbours = arguments.smoothNeighbours;
  options.halfStepRetry = arguments.halfStep;
  options.requeueRing = arguments.requeueRing;
  options.finalSweeps = arguments.finalSweeps;
  options.minSmoothingStep = arguments.minStep;
  options.minTriangleQuality = arguments.minQuality;
  options.slabCells = arguments.serial ? 0 : arguments.slabCells;
  const SimplifyResult result = simplifySurface(mesh, domain, options, *progress);
  logStats(result.stats);
  // Double by default, as before positions were float32 values; --float
  // loses nothing now.
  writeSurfaceMesh(arguments.output, mesh, {.ascii = arguments.ascii, .floatPly = arguments.floatPrecision});
  if (!arguments.reportJson.empty()) {
    nlohmann::json report = statsJson(result.stats);
    report["volume"] = arguments.volume;
    report["input"] = arguments.mesh;
    report["output"] = arguments.output;
    report["total_seconds"] = secondsSince(start);
    report["peak_memory_bytes"] = peakResidentBytes();
    writeFileAtomically(arguments.reportJson, report.dump(2) + "\n");
  }
  spdlog::info("wrote {}; total {:.2f} s, peak memory {}", arguments.output, secondsSince(start),
               formatBytes(peakResidentBytes()));
}

void setup(CLI::App& app, GlobalOptions& global) {
  auto* command = app.add_subcommand(
      "simplify", "Smooth and simplify a separating surface without moving any voxel to the wrong side");
  auto arguments = std::make_shared<SimplifyArguments>();
  command->add_option("volume", arguments->volume, "Label volume the mesh was extracted from (.h5, .dream3d, .vdb)")
      ->required();
  command->add_option("mesh", arguments->mesh, "Input mesh (.ply, .drc, .dream3d), e.g. from `grainmesh extract`")->required();
  command->add_option("-o,--output", arguments->output, "Output mesh (.ply, .drc or .dream3d, by extension)")->required();
  command->add_option("--dataset", arguments->dataset, "HDF5 labels dataset (or DREAM.3D FeatureIds path)");
  command->add_option("--report-json", arguments->reportJson, "Write the statistics as JSON here");
  command->add_option("--target", arguments->target,
                      "Stop once at most this many triangles remain (default 0: remove all that can go)")
      ->check(nonNegativeNumber());
  command->add_option("--index-cell", arguments->indexCell, "Self-intersection index cell size in voxels (tuning)")
      ->check(positiveNumber());
  command->add_option("--slab-cells", arguments->slabCells, "Slab width in index cells for parallel phases (tuning)")
      ->check(positiveNumber());
  command->add_flag("--smooth-neighbours", arguments->smoothNeighbours,
                    "Also smooth the merged vertex's neighbours after each collapse (the paper; slower)");
  command->add_flag("--requeue-ring", arguments->requeueRing,
                    "After a collapse re-queue the edges around the merged vertex's neighbours too (slower)");
  command->add_option("--final-sweeps", arguments->finalSweeps,
                      "Re-queue all remaining edges this many times at the end while that still helps")
      ->capture_default_str()
      ->check(nonNegativeNumber());
  command->add_flag("--half-step", arguments->halfStep, "Retry a refused smoothing move at half the step");
  command->add_option("--min-step", arguments->minStep,
                      "Skip smoothing moves shorter than this fraction of the mean edge length")
      ->capture_default_str()
      ->check(nonNegativeNumber());
  command->add_option("--min-quality", arguments->minQuality,
                      "Refuse modifications that leave a triangle below this shape quality (1 equilateral, 0 off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  command->add_flag("--no-input-check", arguments->noInputCheck,
                    "Do not check first that the input mesh is a closed surface that separates the volume's voxels (as `verify` "
                    "does)");
  command->add_flag("--no-smoothing", arguments->noSmoothing, "Collapse only, no bilaplacian smoothing");
  command->add_flag("--no-fallbacks", arguments->noFallbacks,
                    "Only the paper's placement (no midpoint/endpoint retries)");
  command->add_flag("--serial", arguments->serial, "One priority queue over the whole mesh (no slabs)");
  command->add_flag("--ascii", arguments->ascii, "Write ascii PLY instead of binary_little_endian");
  command->add_flag("--float", arguments->floatPrecision,
                    "Write float coordinates (half the size and lossless: every position is a float32 value)");
  command->callback([arguments, &global] { run(*arguments, global); });
}

GRAINMESH_REGISTER_COMMAND(55, setup);

}  // namespace
}  // namespace grainmesh::cli
