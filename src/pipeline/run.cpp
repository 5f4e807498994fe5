#include "grainmesh/pipeline/run.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <ctime>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <numeric>
#include <optional>
#include <thread>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/facet_index.hpp"
#include "grainmesh/interpolate/interpolate.hpp"
#include "grainmesh/io/draco_mesh.hpp"
#include "grainmesh/io/dream3d_mesh.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/pipeline/block_stage.hpp"
#include "grainmesh/pipeline/cluster.hpp"
#include "grainmesh/pipeline/facet_stage.hpp"
#include "grainmesh/pipeline/input.hpp"
#include "grainmesh/pipeline/stage_options.hpp"
#include "grainmesh/pipeline/work_units.hpp"
#include "grainmesh/simplify/collision.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "grainmesh/util/folder_lock.hpp"
#include "grainmesh/util/hash.hpp"
#include "grainmesh/util/memory.hpp"
#include "grainmesh/verify/verify_mesh.hpp"

namespace grainmesh {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

namespace {

double since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

int64_t physicalMemoryBytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGESIZE);
  return pages > 0 && pageSize > 0 ? static_cast<int64_t>(pages) * pageSize : int64_t{8} << 30;
}

int64_t memoryLimitBytes(const Config& config) {
  const std::string text = config.getString("resources.memory_limit");
  if (text == "auto") return physicalMemoryBytes() / 5 * 4;
  try {
    return parseBytes(text);
  } catch (const ConfigError& error) {
    const std::string origin = config.origin("resources.memory_limit");
    throw ConfigError(fmt::format("{}key 'resources.memory_limit': {}", origin.empty() ? "" : origin + ": ",
                                  error.what()));
  }
}

void writeJsonAtomically(const fs::path& path, const json& document) {
  AtomicOutputPath output(path);
  {
    std::ofstream stream(output.temporaryPath());
    stream << document.dump(2) << '\n';
    stream.flush();
    if (!stream) throw ResourceError(fmt::format("{}: cannot write (disk full?)", path.string()));
  }
  output.commit();
}

json readJson(const fs::path& path) {
  std::ifstream stream(path);
  try {
    return json::parse(stream);
  } catch (const json::exception& error) {
    throw InputError(fmt::format("{}: not a valid manifest ({}); remove the work folder or run without --resume",
                                 path.string(), error.what()));
  }
}

// The work folder's record of finished units (written atomically after each).
class Manifest {
 public:
  Manifest(fs::path path, std::string fingerprint, std::string input) : path_(std::move(path)) {
    document_ = {{"format", "grainmesh-work"}, {"version", 1}, {"fingerprint", std::move(fingerprint)},
                 {"input", std::move(input)}, {"units", json::object()}};
  }
  void load() {
    document_ = readJson(path_);
    if (!document_.is_object() || !document_.contains("units") || !document_["units"].is_object() ||
        !document_.value("fingerprint", json()).is_string()) {
      throw InputError(fmt::format("{}: not a grainmesh work manifest (an object with \"fingerprint\" and \"units\" "
                                   "expected); remove the work folder or run without --resume",
                                   path_.string()));
    }
  }
  bool exists() const { return fs::exists(path_); }
  std::string fingerprint() const { return document_.value("fingerprint", ""); }
  // inputIdentity when the folder was made; empty in folders of versions
  // before it was recorded.
  std::string input() const {
    const json input = document_.value("input", json());
    return input.is_string() ? input.get<std::string>() : "";
  }
  bool done(const std::string& unit) const { return document_["units"].contains(unit); }
  void markDone(const std::string& unit, json details = json::object()) {
    document_["units"][unit] = std::move(details);
    writeJsonAtomically(path_, document_);
  }
  const json& units() const { return document_["units"]; }

 private:
  fs::path path_;
  json document_;
};

// Created first in a fresh work folder: marks it as grainmesh's even before
// its manifest is written (or when that is damaged).
constexpr const char* kWorkMarker = ".grainmesh-work";

// The files a run delivers in its output folder (docs/formats.md), as far as
// they exist: a fresh run removes an earlier run's before it starts. Not
// config.toml, which may be the very configuration being run (it is
// replaced at the end).
std::vector<fs::path> earlierRunOutputs(const fs::path& out) {
  std::vector<fs::path> found;
  std::error_code error;
  for (const char* name : {"surface.ply", "surface.drc", "surface.dream3d", "surface.xdmf", "glued.ply",
                           "interpolated.h5", "report.json", "verify.json"}) {
    if (fs::exists(out / name, error)) found.push_back(out / name);
  }
  for (const fs::path& part : existingDracoParts(out / "surface.drc")) found.push_back(part);
  return found;
}

// A run clears OUTPUT/work before it starts afresh: only when it is missing,
// empty, marked or holds a grainmesh manifest (folders of earlier versions),
// never a folder of the user's.
bool isGrainmeshWorkFolder(const fs::path& work) {
  std::error_code error;
  if (!fs::exists(work, error)) return true;
  if (fs::is_directory(work, error) && fs::is_empty(work, error)) return true;
  if (fs::exists(work / kWorkMarker, error)) return true;
  std::ifstream stream(work / "manifest.json");
  const json manifest = json::parse(stream, nullptr, /*allow_exceptions=*/false);
  return manifest.is_object() && manifest.value("format", json()) == "grainmesh-work";
}

// An input inside OUTPUT/work (a previous run's volume.h5) would be deleted
// when the run clears that folder, and OUTPUT/interpolated.h5 is replaced
// by the run: refuse both before anything is touched.
void refuseInputAmongOutputs(const std::vector<fs::path>& inputs, const fs::path& out) {
  std::error_code error;
  const fs::path work = fs::weakly_canonical(out / "work", error);
  const fs::path interpolated = fs::weakly_canonical(out / "interpolated.h5", error);
  for (const fs::path& file : inputs) {
    const fs::path canonical = fs::weakly_canonical(file, error);
    // Inside: the work folder's components are a prefix of the file's.
    const bool insideWork = std::mismatch(work.begin(), work.end(), canonical.begin(), canonical.end()).first == work.end();
    if (insideWork || canonical == interpolated) {
      throw ConfigError(fmt::format("input {} lies {} of output.folder {}, which the run {}; copy it elsewhere first "
                                    "or set another output.folder",
                                    file.string(), insideWork ? "in the work folder" : "among the outputs",
                                    out.string(), insideWork ? "clears" : "replaces"));
    }
  }
}

// Adds the triangle counts of facets taken in from unit files.
void addTriangleTotals(FacetStageStats& into, const FacetStageStats& from) {
  into.midpointTriangles += from.midpointTriangles;
  into.outputTriangles += from.outputTriangles;
  into.hookTriangles += from.hookTriangles;
  into.collapses += from.collapses;
}

int64_t directoryBytes(const fs::path& folder) {
  int64_t bytes = 0;
  std::error_code error;
  for (const auto& entry : fs::recursive_directory_iterator(folder, error)) {
    if (entry.is_regular_file(error)) bytes += static_cast<int64_t>(entry.file_size(error));
  }
  return bytes;
}

// Planning constants, measured (docs/benchmarks.md): the 800x213x71 Voronoi's
// midpoint surface has 38.8 M triangles, 4.8 per (pair, cube) entry of its
// facet index; confined per-facet simplification leaves 59% of the demo's
// midpoint triangles (the hooks stay); the simplifier needs 210-270 bytes per
// triangle (sphere-boxes, a 4.4 M-triangle crop).
// Distributed facet stage: about this many units per rank (or share), so the
// dynamic hand-out can even out units of unequal cost.
constexpr int64_t kFacetUnitsPerProcess = 8;
constexpr int64_t kBaseBytes = int64_t{160} << 20;  // process, facet index, libraries
// The process and its libraries before any volume work, in the in-memory
// plan (a run of a one-voxel volume peaks at 53 MiB).
constexpr int64_t kProcessBytes = int64_t{64} << 20;
// work/volume.h5 is read many times (facet index, each facet tile, every
// block's labels): stored uncompressed, a slice is read at memory speed
// instead of being inflated each time (800x213x71: 96 s of 614 s of blocks
// went to inflating labels).
const VolumeWriteOptions kWorkVolumeOptions{VolumeFormat::kAuto, 0};
constexpr double kTrianglesPerPairCube = 4.8;
// Open facets: mesh arrays, per-facet id map, hook flags, the chunk being
// routed. Measured: the 800x213x71 facet stage peaked at 983 MiB RSS against
// 160 MiB base + 30 MiB window + 6.65 M planned open triangles (session 7).
constexpr int64_t kOpenTriangleBytes = 128;
constexpr int64_t kGluedTriangleBytes = 300;  // glued mesh plus the simplifier's working set
constexpr double kGluedFraction = 0.6;        // per-facet output / midpoint triangles

// What the memory plan depends on beyond the volume and its facet index.
struct MemoryPlanOptions {
  int64_t chunkLayers = 0;
  bool simplify = true;          // simplify.enabled
  // simplify.per_facet: facets are simplified alone before the glue (which
  // then holds about kGluedFraction of the midpoint triangles, else all).
  bool perFacetSimplify = true;
  // > 0: the per-facet stage sweeps xy tiles of that many cubes
  // (FacetStageOptions::tileCubes), so only one tile's facets are open.
  int64_t tileCubes = 0;
};

MemoryPlan planMemory(const VolumeHeader& header, const FacetIndex& index, const MemoryPlanOptions& options) {
  const int64_t chunkLayers = options.chunkLayers, tileCubes = options.tileCubes;
  const bool simplify = options.simplify;
  MemoryPlan plan;
  plan.tileCubes = tileCubes;
  plan.gluedFraction = options.perFacetSimplify ? kGluedFraction : 1.0;
  const Dims& d = header.dims;
  const int64_t sliceBytes = (d.nx + 2) * (d.ny + 2) * 4;
  int64_t tallest = 0;
  double total = 0, maxOpen = 0, largestRect = 0;
  std::vector<double> openDelta(static_cast<size_t>(d.nz + 3), 0.0);
  for (const FacetTile& tile : facetTiles(index, header, tileCubes)) {
    std::fill(openDelta.begin(), openDelta.end(), 0.0);
    for (int64_t f : tile.facets) {
      const FacetIndexEntry& entry = index.entries[static_cast<size_t>(f)];
      const double triangles = kTrianglesPerPairCube * static_cast<double>(entry.cubes);
      openDelta[static_cast<size_t>(entry.firstLayer())] += triangles;
      openDelta[static_cast<size_t>(entry.lastLayer() + 1)] -= triangles;
      tallest = std::max(tallest, entry.lastLayer() - entry.firstLayer() + 1);
      total += triangles;
    }
    double open = 0;
    for (double delta : openDelta) maxOpen = std::max(maxOpen, open += delta);
    if (tile.cubeRect) {
      const auto& rect = *tile.cubeRect;  // plus the facets' 2-4 voxel crop margins
      largestRect = std::max(largestRect, double(rect[2] - rect[0] + 6) * double(rect[3] - rect[1] + 6));
    }
  }
  // Facets are buffered until their chunk ends: up to one chunk more.
  plan.openFacetBytes = static_cast<int64_t>(maxOpen * kOpenTriangleBytes * (1.0 + double(chunkLayers) / 16.0));
  // The stage's slice cache (whole slices) and a batch's window (its
  // facets' rectangle: the tile's, or the whole slice).
  const int64_t windowSlices = tallest + chunkLayers + 10;
  const double windowArea = tileCubes > 0 ? std::min(largestRect, double(d.nx + 2) * double(d.ny + 2))
                                          : double(d.nx + 2) * double(d.ny + 2);
  plan.windowBytes = simplify ? windowSlices * (sliceBytes + static_cast<int64_t>(windowArea) * 4) : 0;
  plan.glueBytes = static_cast<int64_t>(total * plan.gluedFraction * kGluedTriangleBytes);
  plan.wholeDomainBytes = simplify ? sliceBytes * (d.nz + 2) : 0;
  return plan;
}

// The block path (block_stage.hpp), for glued surfaces over the budget.
constexpr double kFinalFraction = 0.1;          // final / midpoint triangles (measured 0.035-0.05)
// The outputs (step 6) hold the final mesh (about 31 bytes a triangle with
// its vertices) and, while assembling it from the blocks, its id map; the
// writers add little beyond it (Draco in parts, see kDracoTriangleBytes).
// Planned with a final fraction nearer the measured one than kFinalFraction.
constexpr double kOutputFinalFraction = 0.07;
constexpr int64_t kOutputTriangleBytes = 60;
// Writing one Draco file, per triangle of it, beside the mesh: the part's
// copy, the encoder, the writer's decoding check (heap peak 207 bytes for one
// file of 1.95 M triangles, 247 for parts of 975,118); files of fewer
// triangles bound it (draco_mesh.hpp).
constexpr int64_t kDracoTriangleBytes = 270;
constexpr int64_t kMinDracoPartTriangles = 100000;
constexpr int64_t kBufferedTriangleBytes = 110; // building the block store
// Block rounds (run.cpp step 5): another round only while the last one
// removed at least this fraction of its input, and at most this many.
constexpr double kMinRoundGain = 0.1;
constexpr int kMaxBlockRounds = 4;

struct BlockPathPlan {
  int64_t facetStageBytes = 0, smallestBlockBytes = 0, outputBytes = 0;
  int64_t totalBytes() const { return std::max({facetStageBytes, smallestBlockBytes, outputBytes}); }
};

// Before any mesh work: can the block path work at all? Uniform triangle
// density from the facet index; the smallest block of 16 voxels.
BlockPathPlan planBlockPath(const VolumeHeader& header, const FacetIndex& index, const MemoryPlan& plan,
                            int64_t marginVoxels) {
  BlockPathPlan path;
  double midpoint = 0;
  for (const FacetIndexEntry& entry : index.entries) midpoint += kTrianglesPerPairCube * static_cast<double>(entry.cubes);
  const Dims& d = header.dims;
  const double padded = double(d.nx + 2) * double(d.ny + 2) * double(d.nz + 2);
  const double density = midpoint * plan.gluedFraction / padded;
  const int64_t edge = 16 + 2 * (marginVoxels + 4 + 8);
  int64_t voxels = 1;
  for (int64_t n : {d.nx, d.ny, d.nz}) voxels *= std::min(n + 2, edge);
  path.facetStageBytes = kBaseBytes + plan.windowBytes + plan.openFacetBytes;
  path.smallestBlockBytes =
      kBaseBytes + blockMemoryBytes(static_cast<int64_t>(density * double(voxels)), voxels);
  path.outputBytes = kBaseBytes + static_cast<int64_t>(midpoint * kOutputFinalFraction) * kOutputTriangleBytes;
  return path;
}

int64_t surfaceMeshBytes(const SurfaceMesh& mesh) {
  return static_cast<int64_t>(mesh.vertices.capacity() * sizeof(Vec3) + mesh.vertexIds.capacity() * sizeof(uint64_t) +
                              mesh.triangles.capacity() * sizeof(mesh.triangles[0]) +
                              mesh.triangleLabels.capacity() * sizeof(mesh.triangleLabels[0]));
}

}  // namespace

int64_t MemoryPlan::totalBytes() const {
  // The per-facet stage and the glue pass do not overlap.
  return kProcessBytes + std::max(windowBytes + openFacetBytes, glueBytes + wholeDomainBytes);
}

SurfaceMesh glueRunFacets(const fs::path& folder, GlueStats* stats) {
  const fs::path work = fs::exists(folder / "manifest.json") ? folder : folder / "work";
  const fs::path manifestPath = work / "manifest.json";
  if (!fs::exists(manifestPath)) {
    throw InputError(fmt::format("{}: no work manifest (work/manifest.json); give the output folder of a "
                                 "`grainmesh run` (e.g. one stopped with --stop-after facets)",
                                 folder.string()));
  }
  Manifest manifest(manifestPath, "", "");
  manifest.load();
  if (!manifest.done("facets")) {
    throw InputError(fmt::format("{}: the facet stage is not finished, so the store may lack facets; finish it "
                                 "with `grainmesh run CONFIG --stop-after facets --resume`",
                                 work.string()));
  }
  if (!fs::exists(work / "facets.lmdb")) {
    throw InputError(fmt::format("{}: the manifest records the facet stage but facets.lmdb is missing",
                                 work.string()));
  }
  const FacetStore store(work / "facets.lmdb");
  return glueFacets(store, stats);
}

std::string configFingerprint(const Config& config) {
  std::istringstream toml(config.toToml());
  std::string line, section, kept;
  while (std::getline(toml, line)) {
    if (!line.empty() && line.front() == '[') section = line;
    if (section == "[resources]" || section == "[log]" || section == "[output]" || section == "[verify]") continue;
    kept += line + '\n';
  }
  return fmt::format("{:016x}", hashBytes(kept));
}

namespace {

// Who holds the output folder, for a second run that finds it taken.
std::string lockHolder() {
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) != 0) host[0] = '\0';
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  ::gmtime_r(&now, &utc);
  char when[32] = {};
  std::strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S UTC", &utc);
  return fmt::format("pid {} on {}, started {}", ::getpid(), host[0] ? host : "an unknown host", when);
}

}  // namespace

RunResult runPipeline(const Config& config, const RunOptions& options, ProgressSink& progress) {
  const auto start = Clock::now();
  RunResult result;
  const fs::path out = config.getString("output.folder");
  if (out.empty()) throw ConfigError("output.folder is empty; expected a folder for the run's outputs");
  if (config.getString("input.path").empty()) throw ConfigError("input.path is empty; expected the label volume");
  const fs::path work = out / "work";
  result.outputFolder = out;
  const Cluster& cluster = Cluster::world();
  const bool coordinator = cluster.isCoordinator();
  const bool shareRun = options.shares > 0;
  if (shareRun && cluster.distributed()) {
    throw ConfigError("--share is for the tasks of a job array, each one process; under MPI the ranks share the "
                      "work by themselves");
  }
  if (!options.stopAfter.empty() && options.stopAfter != "volume" && options.stopAfter != "facets" &&
      options.stopAfter != "blocks") {
    throw ConfigError(fmt::format("--stop-after {}: expected volume, facets or blocks", options.stopAfter));
  }
  std::error_code error;
  const std::string fingerprint = configFingerprint(config);
  const std::vector<fs::path> inputs = inputFiles(config);
  const std::string input = inputIdentity(inputs);
  refuseInputAmongOutputs(inputs, out);
  // All that can be checked without the folder, before anything in it
  // changes: a typo in the input path or a bad value must not cost the
  // previous run's results.
  // The input opened here is the one stage 1 reads (opened once: an HDF5
  // input's unlisted slices are all read on opening).
  std::unique_ptr<VolumeReader> inputVolume = openInput(config);
  const PositionGrid positions = positionGridFromConfig(config, inputVolume->header());  // of every vertex
  (void)memoryLimitBytes(config);
  (void)interpolateOptionsFromConfig(config);
  (void)simplifyOptionsFromConfig(config);
  Manifest manifest(work / "manifest.json", fingerprint, input);
  // Rank 0 alone prepares the work folder; the others wait for it.
  std::unique_ptr<FolderLock> outputLock;
  if (coordinator) {
    fs::create_directories(out, error);
    if (error) throw ResourceError(fmt::format("cannot create output folder {}: {}", out.string(), error.message()));
    // Before anything in the folder changes: a second run on it would clear
    // the first one's work folder and mix the outputs of both.
    outputLock = std::make_unique<FolderLock>(out, FolderLockOptions{.shared = shareRun, .holder = lockHolder()});
    if (!outputLock->result().locked) {
      spdlog::warn("cannot lock {} ({}): nothing stops a second run on this folder", out.string(),
                   outputLock->result().unsupportedReason);
    }
    if (shareRun && !manifest.exists()) {
      throw ConfigError(fmt::format("--share: {} has no manifest; run `grainmesh run CONFIG --stop-after volume` first",
                                    work.string()));
    }
    if ((options.resume || shareRun) && manifest.exists()) {
      manifest.load();
      if (manifest.fingerprint() != fingerprint) {
        throw ConfigError(fmt::format("{}: the work folder was made with another configuration (fingerprint {} vs {}); "
                                      "run without --resume to start over",
                                      work.string(), manifest.fingerprint(), fingerprint));
      }
      if (!manifest.input().empty() && manifest.input() != input) {
        throw InputError(fmt::format("{}: the input changed since the work folder was made (a file of input.path {} "
                                     "has another size or modification time); run without --resume to start over",
                                     work.string(), config.getString("input.path")));
      }
      spdlog::info("resuming: {} unit(s) done in {}", manifest.units().size(), work.string());
    } else {
      if (!isGrainmeshWorkFolder(work)) {
        throw ResourceError(fmt::format("{} is not a grainmesh work folder (no grainmesh manifest.json in it), and a "
                                        "run clears OUTPUT/work before it starts; move it away or set another "
                                        "output.folder",
                                        work.string()));
      }
      fs::remove_all(work, error);
      if (error) throw ResourceError(fmt::format("cannot clear {}: {}", work.string(), error.message()));
      // An earlier run's deliveries go too: a new run that writes fewer
      // files, stops or fails must not leave them beside its own as if they
      // were its results.
      for (const fs::path& earlier : earlierRunOutputs(out)) {
        fs::remove(earlier, error);
        if (error) throw ResourceError(fmt::format("cannot remove {}: {}", earlier.string(), error.message()));
      }
      fs::create_directories(work, error);
      if (error) throw ResourceError(fmt::format("cannot create {}: {}", work.string(), error.message()));
      writeFileAtomically(work / kWorkMarker, "a grainmesh work folder: `grainmesh run` clears it to start afresh\n");
    }
  }
  if (coordinator && options.onFolderReady) options.onFolderReady();
  cluster.barrier();
  // The manifest's state as rank 0 saw it, for every rank.
  auto doneEverywhere = [&](const std::string& unit) {
    return cluster.broadcast(coordinator && manifest.done(unit) ? "1" : "0") == "1";
  };
  const int64_t memoryLimit = memoryLimitBytes(config);

  auto stopIfSignalled = [&](const char* where) {
    if (options.stopRequested && options.stopRequested->load()) {
      throw InterruptedError(fmt::format("stopped by a signal {}; run again with --resume to continue", where));
    }
  };
  auto checkpoint = [&, batches = int64_t{0}](const char* stage) mutable {
    if (options.pauseStage.empty() || options.pauseStage == stage) ++batches;
    const bool pauseHere = options.pauseRank < 0 || options.pauseRank == cluster.rank();
    if (options.pauseAfterBatches >= 0 && batches == options.pauseAfterBatches && pauseHere) {
      std::ofstream(options.pauseMarker) << getpid() << '\n';
      for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));
    }
    stopIfSignalled("at a unit boundary");
    if (options.maxSeconds > 0 && since(start) > options.maxSeconds) {
      throw InterruptedError(fmt::format("--max-time {} s reached at a unit boundary; run again with --resume to "
                                         "continue",
                                         options.maxSeconds));
    }
  };
  json report = {{"config_fingerprint", fingerprint}, {"stages", json::object()}};
  // Stores the stage's report entry (with its seconds and peak) and returns
  // it: the manifest keeps the same entry, so a resumed run's report has it.
  auto stageReport = [&](const std::string& name, double seconds, json details) -> const json& {
    details["seconds"] = seconds;
    details["peak_memory_bytes"] = peakResidentBytes();
    return report["stages"][name] = std::move(details);
  };

  // 1. The full label volume: interpolated when slices are missing.
  const fs::path volumePath = work / "volume.h5";
  bool interpolated = false;
  const bool volumeDone = doneEverywhere("volume");
  if (shareRun && !volumeDone) {
    throw ConfigError(fmt::format("--share: the volume stage is not done in {}; run `grainmesh run CONFIG "
                                  "--stop-after volume` first",
                                  work.string()));
  }
  {
    auto stageStart = Clock::now();
    const std::unique_ptr<VolumeReader> input = std::move(inputVolume);
    const VolumeHeader& header = input->header();
    if (positions.kind == PositionGrid::Kind::kDraco) {
      spdlog::info("positions: a {}-bit Draco grid of step {:g} (1/{:g} of the smallest voxel spacing)",
                   positions.bits, positions.step,
                   *std::min_element(header.spacing.begin(), header.spacing.end()) / positions.step);
    }
    interpolated = !header.fullySegmented();
    if (!volumeDone) {
      json details = {{"input", input->source()},
                      {"dims", {header.dims.nx, header.dims.ny, header.dims.nz}},
                      {"known_slices", header.knownSlices.size()}};
      const std::vector<GapUnit> gaps = interpolated ? interpolationGaps(header) : std::vector<GapUnit>{};
      if (interpolated && cluster.distributed()) {
        // The gaps over the ranks, each into its unit file; rank 0 then
        // writes the volume from them below.
        InterpolateOptions unitOptions = interpolateOptionsFromConfig(config);
        const auto unitsStart = Clock::now();
        const UnitRunStats units = runGapUnits(cluster, *input, work, gaps, unitOptions, [&] { checkpoint("volume"); });
        result.unitsRun += units.here.unitsHere;
        details["gap_units"] = {{"units", units.units},
                                {"rank0_units", units.here.unitsHere},
                                {"seconds", since(unitsStart)}};
      }
      if (coordinator && interpolated) {
        InterpolateOptions interpolateOptions = interpolateOptionsFromConfig(config);
        // Gaps solved by the ranks of a distributed run (this one or an
        // earlier, interrupted one) are read, the rest solved here.
        interpolateOptions.solvedElsewhere = [&](Gap& gap, PottsGapResult& potts) {
          const fs::path unitFile = gapUnitPath(work, GapUnit{gap.lowerSlice, gap.upperSlice, 0});
          if (!fs::exists(unitFile)) return false;
          readGapUnit(unitFile, gap, potts);
          return true;
        };
        auto writer = openVolumeWriter(volumePath, interpolatedHeader(header), kWorkVolumeOptions);
        const InterpolateResult interpolation = interpolate(*input, *writer, interpolateOptions, progress);
        writer->commit();
        details["method"] = config.getString("interpolate.method");
        details["unknown_voxels"] = interpolation.unknownVoxels;
        details["voxel_updates"] = interpolation.voxelUpdates;
        details["updates_per_second"] = interpolation.updatesPerSecond;
        std::vector<double> gapSeconds;  // solve time per gap (the unit costs of a distributed run)
        for (const GapStats& gap : interpolation.gaps) gapSeconds.push_back(gap.seconds);
        details["gap_seconds"] = gapSeconds;
        spdlog::info("interpolated {} unknown voxels of {} in {:.2f} s", interpolation.unknownVoxels, input->source(),
                     since(stageStart));
      } else if (coordinator) {
        auto writer = openVolumeWriter(volumePath, header, kWorkVolumeOptions);
        copyVolume(*input, *writer);
        writer->commit();
      }
      if (coordinator) {
        manifest.markDone("volume", stageReport(interpolated ? "interpolate" : "ingest", since(stageStart), details));
        for (const GapUnit& gap : gaps) fs::remove(gapUnitPath(work, gap), error);
      }
      checkpoint("volume");
    } else if (coordinator) {
      report["stages"][interpolated ? "interpolate" : "ingest"] = manifest.units()["volume"];
    }
  }
  cluster.barrier();  // the volume is written
  if (options.stopAfter == "volume") {
    result.complete = false;
    result.stoppedAfter = "volume";
    result.seconds = since(start);
    return result;
  }
  auto volume = openVolumeReader(volumePath);
  const VolumeHeader& header = volume->header();

  // 2. Facet index and memory plan.
  auto indexStart = Clock::now();
  const FacetIndex index = buildFacetIndex(*volume, {}, progress);
  if (index.entries.empty()) {
    // Every region touches the void padding, so no facet means no region:
    // stop here with the cause rather than write empty outputs.
    throw InputError(fmt::format("{}: every voxel is void (label -1){}; there is no boundary surface to build",
                                 config.getString("input.path"), interpolated ? " after interpolation" : ""));
  }
  const bool simplify = config.getBool("simplify.enabled");
  const int64_t chunkLayers = config.getInt("simplify.chunk_layers");
  const bool perFacetSimplify = simplify && config.getBool("simplify.per_facet");
  // The per-facet stage sweeps whole slices when its open facets fit the
  // budget, else xy tiles as large as the budget allows.
  const int64_t configuredTile = config.getInt("simplify.facet_tile_voxels");
  MemoryPlanOptions planOptions{.chunkLayers = chunkLayers,
                                .simplify = simplify,
                                .perFacetSimplify = perFacetSimplify,
                                .tileCubes = configuredTile};
  MemoryPlan plan = planMemory(header, index, planOptions);
  if (configuredTile == 0) {
    for (int64_t tile : {1024, 512, 256, 128, 64, 32}) {
      if (kBaseBytes + plan.windowBytes + plan.openFacetBytes <= memoryLimit) break;
      if (tile > std::max(header.dims.nx, header.dims.ny)) continue;
      planOptions.tileCubes = tile;
      plan = planMemory(header, index, planOptions);
    }
  }
  stageReport("facet_index", since(indexStart),
              {{"facets", index.entries.size()},
               {"facet_tile_voxels", plan.tileCubes},
               {"mixed_cubes", index.mixedCubes},
               {"memory_plan_bytes", plan.totalBytes()},
               {"memory_limit_bytes", memoryLimit}});
  spdlog::info("facet index: {} facets, {} mixed cubes in {:.2f} s; planned peak {} of {} budget{}",
               index.entries.size(), index.mixedCubes, index.seconds, formatBytes(plan.totalBytes()),
               formatBytes(memoryLimit),
               plan.tileCubes > 0 ? fmt::format("; facets swept in tiles of {} voxels", plan.tileCubes) : "");
  // The glued surface and its simplification in memory when that fits (or
  // simplification is off); by spatial blocks otherwise (block_stage.hpp).
  const int64_t blockVoxels = config.getInt("simplify.block_voxels");
  const int64_t blockMargin = config.getInt("simplify.block_margin");
  const bool byBlocks = simplify && (blockVoxels > 0 || plan.totalBytes() > memoryLimit);
  if (byBlocks) {
    const BlockPathPlan path = planBlockPath(header, index, plan, blockMargin);
    report["stages"]["facet_index"]["memory_plan_bytes"] = path.totalBytes();
    report["stages"]["facet_index"]["glue"] = "blocks";
    spdlog::info("the glued surface (about {}) is simplified by spatial blocks; planned peak {}",
                 formatBytes(plan.glueBytes + plan.wholeDomainBytes), formatBytes(path.totalBytes()));
    if (path.totalBytes() > memoryLimit) {
      // Where blocks cost more than the glued surface in memory (few, large
      // facets), the smallest budget that works is the in-memory one.
      const bool inMemoryIsSmaller = blockVoxels == 0 && plan.totalBytes() < path.totalBytes();
      throw ResourceError(fmt::format(
          "resources.memory_limit = {} cannot work for this volume even by spatial blocks: the run needs about {} "
          "({}by spatial blocks {}: per-facet stage {}, smallest block {}, final surface and outputs {}); raise the "
          "limit",
          formatBytes(memoryLimit), formatBytes(inMemoryIsSmaller ? plan.totalBytes() : path.totalBytes()),
          inMemoryIsSmaller ? fmt::format("{} with the glued surface in memory; ", formatBytes(plan.totalBytes()))
                            : std::string(),
          formatBytes(path.totalBytes()), formatBytes(path.facetStageBytes), formatBytes(path.smallestBlockBytes),
          formatBytes(path.outputBytes)));
    }
  } else if (options.stopAfter == "blocks") {
    throw ConfigError("--stop-after blocks: this run has no block passes (its glued surface fits the memory budget and "
                      "is simplified whole, or simplification is off); stop after volume or facets instead");
  } else if (plan.totalBytes() > memoryLimit) {
    throw ResourceError(fmt::format(
        "resources.memory_limit = {} cannot work for this volume: the run needs about {} (facet window {}, open "
        "facets {}, glued surface {}, whole-volume labels {}); raise the limit",
        formatBytes(memoryLimit), formatBytes(plan.totalBytes()), formatBytes(plan.windowBytes),
        formatBytes(plan.openFacetBytes), formatBytes(plan.glueBytes), formatBytes(plan.wholeDomainBytes)));
  }

  // 3. Per-facet extraction and simplification into the store.
  SimplifyOptions simplifyOptions = simplifyOptionsFromConfig(config);
  simplifyOptions.positions = positions;
  FacetStageOptions facetOptions;
  facetOptions.chunkLayers = chunkLayers;
  facetOptions.tileCubes = plan.tileCubes;
  facetOptions.simplify = simplify && config.getBool("simplify.per_facet");
  facetOptions.simplifyOptions = simplifyOptions;
  // A signal also stops the long passes between units (the whole-surface and
  // the block simplifications; from any of their threads): a pass of minutes
  // would otherwise ignore Ctrl-C or the scheduler's SIGTERM. The pass's work
  // is lost, the units before it are kept. --max-time keeps to unit
  // boundaries, so that a pass longer than the time left still finishes.
  simplifyOptions.checkpoint = [&] {
    if ((options.stopRequested && options.stopRequested->load()) || options.stopInFirstSimplification) {
      throw InterruptedError("stopped by a signal during the surface simplification; run again with --resume to "
                             "continue from the last finished unit");
    }
  };
  // One count of unit boundaries (the store drops the pages it wrote itself).
  facetOptions.checkpoint = [&] { checkpoint("facets"); };
  auto facetDetails = [&](const FacetStageStats& facetStats) {
    return json{{"facets", facetStats.facets},
                {"facets_from_store", facetStats.facetsFromStore},
                {"batches", facetStats.batches},
                {"midpoint_triangles", facetStats.midpointTriangles},
                {"hook_triangles", facetStats.hookTriangles},
                {"output_triangles", facetStats.outputTriangles},
                {"collapses", facetStats.collapses},
                {"max_open_triangles", facetStats.maxOpenTriangles},
                {"max_window_slices", facetStats.maxWindowSlices},
                {"tiles", facetStats.tiles},
                {"slice_reads", facetStats.sliceReads},
                {"extract_seconds", facetStats.extractSeconds},
                {"simplify_seconds", facetStats.simplifySeconds},
                {"store_seconds", facetStats.storeSeconds},
                {"store_bytes", directoryBytes(work / "facets.lmdb")}};
  };
  const bool facetsDone = doneEverywhere("facets");
  if (shareRun && facetsDone) {
    throw ConfigError(fmt::format("--share: the facet stage of {} is done already; run without --share to finish",
                                  work.string()));
  }
  {
    // Rank 0 alone writes the store (LMDB wants one writer, on a local disk).
    std::optional<FacetStore> openedStore;
    if (coordinator && !shareRun) openedStore.emplace(work / "facets.lmdb");
    if (!facetsDone && (shareRun || cluster.distributed())) {
      const auto unitsStart = Clock::now();
      const int64_t facetCount = static_cast<int64_t>(index.entries.size());
      FacetUnitOptions unitOptions;
      unitOptions.slabLayers = chunkLayers;
      unitOptions.targetUnits = kFacetUnitsPerProcess * (shareRun ? options.shares : cluster.size());
      std::vector<FacetUnit> units;
      std::vector<int64_t> pending;
      FacetImportStats earlier;
      if (shareRun) {
        std::vector<int64_t> all(static_cast<size_t>(facetCount));
        std::iota(all.begin(), all.end(), int64_t{0});
        units = facetUnits(index, header, all, unitOptions);
        std::vector<double> costs;
        for (const FacetUnit& unit : units) costs.push_back(unit.cost);
        for (int64_t u : shareOfUnits(costs, options.share, options.shares)) {
          if (!fs::exists(facetUnitPath(work, units[static_cast<size_t>(u)]))) pending.push_back(u);
        }
      } else {
        // Rank 0 first takes in what earlier runs left (any grouping); the
        // facets still missing are grouped for this job, on every rank alike.
        std::string missing;
        if (coordinator) {
          earlier = importFacetUnits(work, facetCount, *openedStore);
          std::vector<uint8_t> stored(static_cast<size_t>(facetCount), 0);
          for (int64_t id : openedStore->ids()) {
            if (id >= 0 && id < facetCount) stored[static_cast<size_t>(id)] = 1;
          }
          for (int64_t f = 0; f < facetCount; ++f) {
            if (!stored[static_cast<size_t>(f)]) missing.append(reinterpret_cast<const char*>(&f), sizeof f);
          }
        }
        missing = cluster.broadcast(missing);
        std::vector<int64_t> left(missing.size() / sizeof(int64_t));
        if (!left.empty()) std::memcpy(left.data(), missing.data(), left.size() * sizeof(int64_t));  // none: data() may be null
        units = facetUnits(index, header, left, unitOptions);
        pending.resize(units.size());
        std::iota(pending.begin(), pending.end(), int64_t{0});
      }
      const UnitRunStats ran = runFacetUnits(cluster, *volume, index, units, pending, work, facetOptions,
                                             [&] { checkpoint("facets"); });
      result.unitsRun += ran.here.unitsHere;
      if (!coordinator || shareRun) {
        spdlog::info("rank {}: {} facet unit(s) in {:.2f} s (busy {:.2f} s)", cluster.rank(), ran.here.unitsHere,
                     since(unitsStart), ran.here.busySeconds);
        result.complete = false;
        result.stoppedAfter = shareRun ? "facets (share)" : "facets (worker rank)";
        result.seconds = since(start);
        return result;
      }
      const double unitSeconds = since(unitsStart);
      const auto importStart = Clock::now();
      const FacetImportStats imported = importFacetUnits(work, facetCount, *openedStore);
      openedStore->releaseMappedPages();
      FacetStageStats facetStats = imported.facets;
      addTriangleTotals(facetStats, earlier.facets);
      facetStats.facets = static_cast<int64_t>(index.entries.size());
      facetStats.seconds = since(unitsStart);
      json details = facetDetails(facetStats);
      details["ranks"] = cluster.size();
      details["units"] = units.size();
      details["units_run"] = ran.units;
      details["units_from_earlier_runs"] = earlier.units;
      details["unit_seconds"] = imported.unitSeconds;
      details["unit_ranks"] = imported.unitRanks;
      details["units_seconds"] = unitSeconds;  // wall time of the hand-out, all ranks
      details["import_seconds"] = since(importStart);
      spdlog::info("facets: {} units over {} ranks, {} midpoint -> {} triangles in {:.2f} s", ran.units,
                   cluster.size(), facetStats.midpointTriangles, facetStats.outputTriangles, facetStats.seconds);
      manifest.markDone("facets", stageReport("facets", facetStats.seconds, details));
    }
    if (!coordinator) {  // the facet stage was done before: the rest is rank 0's
      result.complete = false;
      result.stoppedAfter = "facets (worker rank)";
      result.seconds = since(start);
      return result;
    }
    FacetStore& store = *openedStore;
    if (!manifest.done("facets")) {
      // Units left by a distributed run or a job array's shares first.
      FacetImportStats imported;
      if (fs::exists(work / "units")) imported = importFacetUnits(work, static_cast<int64_t>(index.entries.size()), store);
      FacetStageStats facetStats = runFacetStage(*volume, index, store, facetOptions, progress);
      addTriangleTotals(facetStats, imported.facets);
      json details = facetDetails(facetStats);
      details["units_imported"] = imported.units;
      spdlog::info("facets: {} midpoint -> {} triangles ({} hooks) in {} batches, {:.2f} s", facetStats.midpointTriangles,
                   facetStats.outputTriangles, facetStats.hookTriangles, facetStats.batches, facetStats.seconds);
      manifest.markDone("facets", stageReport("facets", facetStats.seconds, details));
    } else {
      report["stages"]["facets"] = manifest.units()["facets"];
    }
    if (options.stopAfter == "facets") {
      result.complete = false;
      result.stoppedAfter = "facets";
      result.seconds = since(start);
      return result;
    }

    result.midpointTriangles = report["stages"]["facets"].value("midpoint_triangles", int64_t{0});
    auto simplifyWhole = [&](SurfaceMesh& surface, json details) {
      releaseFreeHeap();
      auto simplifyStart = Clock::now();
      DomainLabels domain = DomainLabels::fromVolume(*volume);
      const SimplifyResult simplified = simplifySurface(surface, domain, simplifyOptions, progress);
      const SimplifyStats& s = simplified.stats;
      details.update({{"input_triangles", s.inputTriangles},
                      {"output_triangles", s.outputTriangles},
                      {"input_inner_triangles", s.inputInnerTriangles},
                      {"output_inner_triangles", s.outputInnerTriangles},
                      {"collapses", s.collapsesAccepted},
                      {"collapses_per_second", s.collapsesPerSecond()},
                      {"min_angle_degrees", s.quality.minAngleDegrees}});
      stageReport("simplify", since(simplifyStart), details);
      spdlog::info("whole surface: {} -> {} triangles in {:.2f} s", s.inputTriangles, s.outputTriangles,
                   since(simplifyStart));
    };
    SurfaceMesh surface;
    if (!byBlocks) {
      // 4. Glue.
      GlueStats glueStats;
      surface = glueFacets(store, &glueStats);
      stageReport("glue", glueStats.seconds,
                  {{"facets", glueStats.facets},
                   {"triangles", glueStats.triangles},
                   {"vertices", glueStats.vertices},
                   {"shared_vertices", glueStats.sharedVertices}});
      if (config.getBool("output.glued_ply")) {
        PlyWriteOptions plyOptions;
        plyOptions.precision = PlyVertexPrecision::kDouble;
        writePlyMesh(out / "glued.ply", surface, plyOptions);
      }
      // 5. Whole-surface simplification (triple lines included).
      if (simplify) simplifyWhole(surface, json::object());
    } else {
      // 4. Glue into the block store, facet by facet.
      const fs::path blockFolder = work / "blocks.lmdb";
      if (!manifest.done("block_store")) {
        fs::remove_all(blockFolder, error);
        if (error) throw ResourceError(fmt::format("cannot clear {}: {}", blockFolder.string(), error.message()));
      }
      BlockStore blocks(blockFolder);
      if (!manifest.done("block_store")) {
        BlockBuildOptions buildOptions;
        buildOptions.layout = blockStoreLayout(header);
        buildOptions.bufferTriangles =
            std::clamp<int64_t>((memoryLimit - kBaseBytes) / 3 / kBufferedTriangleBytes, 1 << 14, 1 << 22);
        const BlockBuildStats built = buildBlockStore(store, header, blocks, buildOptions);
        json details = {{"facets", built.facets},
                        {"triangles", built.triangles},
                        {"cell_voxels", buildOptions.layout.cellVoxels},
                        {"cells", buildOptions.layout.cellCount()},
                        {"chunks", built.chunks},
                        {"transactions", built.flushes},
                        {"store_bytes", directoryBytes(blockFolder)}};
        spdlog::info("glue: {} facets, {} triangles into the block store ({} cells of {} voxels) in {:.2f} s",
                     built.facets, built.triangles, buildOptions.layout.cellCount(), buildOptions.layout.cellVoxels,
                     built.seconds);
        manifest.markDone("block_store", stageReport("glue", built.seconds, details));
        checkpoint("glue");
      } else {
        report["stages"]["glue"] = manifest.units()["block_store"];
      }

      // 5. Simplification by blocks in rounds of two passes (the second
      // grid shifted by half a block). Each round plans its blocks from the
      // store as it is then (a sparser surface: larger blocks, borders
      // elsewhere); rounds go on while the surface is still too large for
      // the final whole-surface pass and the last round removed enough.
      // Round state lives in the block store's metadata, written with the
      // blocks, so a resumed run makes the same decisions.
      auto finalPassBytes = [&](int64_t triangles) {
        return kBaseBytes + triangles * kGluedTriangleBytes + plan.wholeDomainBytes;
      };
      auto overDebugLimit = [&](int64_t triangles) {
        return options.finalPassMaxTriangles >= 0 && triangles > options.finalPassMaxTriangles;
      };
      auto finalPassFits = [&](int64_t triangles) {
        return !overDebugLimit(triangles) && finalPassBytes(triangles) <= memoryLimit;
      };
      // Round 0 keeps the original key (work folders of earlier versions).
      auto voxelsKeyOf = [](int r) { return r == 0 ? std::string("block_voxels") : fmt::format("block_voxels.{}", r); };
      auto inputKeyOf = [](int r) { return fmt::format("round_input_triangles.{}", r); };
      auto metaInt = [&](const std::string& key) -> std::optional<int64_t> {
        const auto text = blocks.getMeta(key);
        if (!text) return std::nullopt;
        try {
          return std::stoll(*text);
        } catch (const std::exception&) {
          throw InputError(fmt::format("{}: corrupt block store metadata {} = \"{}\"", blockFolder.string(), key, *text));
        }
      };
      const int64_t glueTriangles = report["stages"]["glue"].value("triangles", int64_t{0});
      int round = static_cast<int>(metaInt("round").value_or(0));
      json rounds = json::array();
      // Rounds finished by an earlier run of a resumed one, from the metadata.
      for (int done = 0; done < round; ++done) {
        rounds.push_back({{"round", done},
                          {"block_voxels", metaInt(voxelsKeyOf(done)).value_or(0)},
                          {"from_store", true},
                          {"input_triangles", metaInt(inputKeyOf(done)).value_or(0)},
                          {"output_triangles", metaInt(inputKeyOf(done + 1)).value_or(0)}});
      }
      releaseFreeHeap();  // the facet stage's and the glue's garbage
      BlockPassStats totals;
      totals.outputTriangles = blocks.triangleCount();
      double blockSeconds = 0;
      while (true) {
        const std::string voxelsKey = voxelsKeyOf(round), startKey = inputKeyOf(round);
        BlockPlanOptions planOptions;
        planOptions.memoryBytes = memoryLimit - kBaseBytes;
        planOptions.marginVoxels = blockMargin;
        planOptions.blockVoxels = round == 0 ? blockVoxels : 0;
        // A resumed run keeps the grid it started with (memory_limit is not
        // part of the fingerprint).
        if (const auto planned = metaInt(voxelsKey)) planOptions.blockVoxels = *planned;
        BlockPlan blockPlan;
        try {
          blockPlan = planBlocks(blocks, header, planOptions);
        } catch (const ResourceError& error) {
          // Cells can gain triangles that moved in: a later round that no
          // longer fits the budget is left out (the same on a resumed run).
          if (round == 0) throw;
          spdlog::warn("block round {} not run: {}", round, error.what());
          break;
        }
        const int64_t plannedVoxels = blockPlan.blockCells * blocks.layout().cellVoxels;
        if (!metaInt(voxelsKey)) {
          const std::vector<std::pair<std::string, std::string>> meta{
              {voxelsKey, std::to_string(plannedVoxels)}, {startKey, std::to_string(blocks.triangleCount())}};
          blocks.update({}, {}, meta);
        }
        const int64_t roundInput = metaInt(startKey).value_or(round == 0 ? glueTriangles : blocks.triangleCount());
        spdlog::info("block round {}: blocks of {} voxels (margin {}), {} blocks in two passes, worst block about {} "
                     "triangles, {}",
                     round, plannedVoxels, blockMargin, blockPlan.blockCount(), blockPlan.maxLoadedTriangles,
                     formatBytes(blockPlan.maxBlockBytes));
        BlockStageOptions stageOptions;
        stageOptions.plan = blockPlan;
        stageOptions.simplifyOptions = simplifyOptions;
        stageOptions.checkpoint = [&] { checkpoint("blocks"); };
        const BlockPassStats passes =
            runBlockPasses(*volume, blocks, stageOptions, progress, [&](const BlockResult& block) {
              const std::string name = round == 0 ? fmt::format("block {}.{}", block.pass, block.block)
                                                  : fmt::format("block {}.{}.{}", round, block.pass, block.block);
              manifest.markDone(name, {{"loaded_triangles", block.loadedTriangles},
                                       {"free_vertices", block.freeVertices},
                                       {"output_triangles", block.outputTriangles},
                                       {"collapses", block.collapses},
                                       {"domain_voxels", block.domainVoxels},
                                       {"attempts", block.attempts},
                                       {"changed", block.changed},
                                       {"seconds", block.seconds}});
            });
        blockSeconds += passes.seconds;
        totals.blocks += passes.blocks;
        totals.blocksFromStore += passes.blocksFromStore;
        totals.collapses += passes.collapses;
        totals.retries += passes.retries;
        totals.times += passes.times;
        totals.unchangedBlocks += passes.unchangedBlocks;
        totals.maxLoadedTriangles = std::max(totals.maxLoadedTriangles, passes.maxLoadedTriangles);
        totals.maxDomainVoxels = std::max(totals.maxDomainVoxels, passes.maxDomainVoxels);
        totals.outputTriangles = passes.outputTriangles;
        rounds.push_back({{"round", round},
                          {"block_voxels", plannedVoxels},
                          {"blocks", passes.blocks},
                          {"blocks_from_store", passes.blocksFromStore},
                          {"planned_max_block_bytes", blockPlan.maxBlockBytes},
                          {"planned_max_loaded_triangles", blockPlan.maxLoadedTriangles},
                          {"input_triangles", roundInput},
                          {"output_triangles", passes.outputTriangles},
                          {"seconds", passes.seconds}});
        spdlog::info("block round {}: {} -> {} triangles in {} blocks ({} retried, {} unchanged), {:.2f} s", round,
                     roundInput, passes.outputTriangles, passes.blocks, passes.retries, passes.unchangedBlocks,
                     passes.seconds);
        const bool fits = finalPassFits(passes.outputTriangles);
        const bool gained = static_cast<double>(passes.outputTriangles) <= (1.0 - kMinRoundGain) * double(roundInput);
        if (fits || !gained || round + 1 >= kMaxBlockRounds) break;
        ++round;
        const std::vector<std::pair<std::string, std::string>> next{
            {"round", std::to_string(round)},
            {"progress", "0 0"},
            {inputKeyOf(round), std::to_string(passes.outputTriangles)}};
        blocks.update({}, {}, next);
      }
      const json firstRound = rounds.empty() ? json::object() : rounds.front();
      json blockDetails = {{"block_voxels", firstRound.value("block_voxels", int64_t{0})},
                           {"margin_voxels", blockMargin},
                           {"rounds", rounds},
                           {"blocks", totals.blocks},
                           {"blocks_from_store", totals.blocksFromStore},
                           {"planned_max_block_bytes", firstRound.value("planned_max_block_bytes", int64_t{0})},
                           {"planned_max_loaded_triangles", firstRound.value("planned_max_loaded_triangles", int64_t{0})},
                           {"max_loaded_triangles", totals.maxLoadedTriangles},
                           {"max_domain_voxels", totals.maxDomainVoxels},
                           {"input_triangles", glueTriangles},
                           {"output_triangles", totals.outputTriangles},
                           {"collapses", totals.collapses},
                           {"retries", totals.retries},
                           {"load_seconds", totals.times.loadSeconds},
                           {"domain_seconds", totals.times.domainSeconds},
                           {"simplify_seconds", totals.times.simplifySeconds},
                           {"store_seconds", totals.times.storeSeconds},
                           {"simplify_serial_seconds", totals.times.serialSeconds},
                           {"simplify_sweep_seconds", totals.times.sweepSeconds},
                           {"sweep_collapses", totals.times.sweepCollapses},
                           {"unchanged_blocks", totals.unchangedBlocks}};
      stageReport("blocks", blockSeconds, blockDetails);
      spdlog::info("blocks: {} -> {} triangles in {} round(s), {} blocks ({} retried, {} unchanged), {:.2f} s",
                   glueTriangles, totals.outputTriangles, rounds.size(), totals.blocks, totals.retries,
                   totals.unchangedBlocks, blockSeconds);
      if (options.stopAfter == "blocks") {
        result.complete = false;
        result.stoppedAfter = "blocks";
        result.seconds = since(start);
        return result;
      }
      surface = assembleBlockSurface(blocks);
      releaseFreeHeap();  // the block passes' garbage and the assembly's id map
      if (config.getBool("output.glued_ply")) {
        spdlog::warn("output.glued_ply: not written, the glued surface is never whole in memory on the block path");
      }
      const auto finalTriangles = static_cast<int64_t>(surface.triangles.size());
      const int64_t finalBytes = finalPassBytes(finalTriangles);
      if (finalPassFits(finalTriangles)) {
        simplifyWhole(surface, {{"after", "blocks"}});
      } else {
        const std::string reason =
            overDebugLimit(finalTriangles)
                ? fmt::format("skipped: more than --debug-final-pass-max-triangles = {} triangles",
                              options.finalPassMaxTriangles)
                : fmt::format("skipped: the whole surface's simplification needs about {} of the {} budget",
                              formatBytes(finalBytes), formatBytes(memoryLimit));
        spdlog::warn("final whole-surface pass {}; the output is the block passes' result", reason);
        report["stages"]["simplify"] = {{"after", "blocks"}, {"skipped", reason}};
      }
    }
    std::vector<uint64_t>().swap(surface.vertexIds);
    result.outputTriangles = static_cast<int64_t>(surface.triangles.size());

    // 6. Outputs, each written atomically. A signal that came during the last
    // pass stops the run here (exit 5; --resume redoes that pass), as it would
    // at a unit boundary; --max-time lets the few remaining steps finish.
    stopIfSignalled("before the outputs");
    auto outputStart = Clock::now();
    json outputs = json::object();
    auto recordOutput = [&](const fs::path& path) {
      outputs[path.filename().string()] = static_cast<int64_t>(fs::file_size(path));
    };
    if (config.getBool("output.ply")) {
      PlyWriteOptions plyOptions;
      plyOptions.precision = PlyVertexPrecision::kDouble;
      writePlyMesh(out / "surface.ply", surface, plyOptions);
      recordOutput(out / "surface.ply");
    }
    if (config.getBool("output.draco")) {
      // One file when the encoder fits the budget beside the mesh, else
      // parts of as many triangles as fit (docs/formats.md).
      DracoWriteOptions dracoOptions;
      // On the grid the vertices were snapped to, or float32: exact either way.
      dracoOptions.positionQuantizationBits = 0;
      if (positions.kind == PositionGrid::Kind::kDraco) dracoOptions.grid = positions;
      const auto triangles = static_cast<int64_t>(surface.triangles.size());
      const int64_t room = memoryLimit - kBaseBytes - surfaceMeshBytes(surface);
      if (options.dracoPartMaxTriangles > 0) {
        dracoOptions.maxTrianglesPerFile = options.dracoPartMaxTriangles;
      } else if (triangles * kDracoTriangleBytes > room) {
        dracoOptions.maxTrianglesPerFile = std::max(kMinDracoPartTriangles, room / kDracoTriangleBytes);
      }
      for (const fs::path& path : writeDracoMesh(out / "surface.drc", surface, dracoOptions)) recordOutput(path);
    }
    if (config.getBool("output.dream3d")) {
      writeDream3dSurfaceMesh(out / "surface.dream3d", surface, Dream3dMeshWriteOptions{});
      recordOutput(out / "surface.dream3d");
      recordOutput(out / "surface.xdmf");
    }
    if (interpolated && config.getBool("output.interpolated")) {
      // Compressed again for the user (the work copy is not).
      auto writer = openVolumeWriter(out / "interpolated.h5", volume->header());
      copyVolume(*volume, *writer);
      writer->commit();
      recordOutput(out / "interpolated.h5");
    }
    config.write(out / "config.toml");
    stageReport("outputs", since(outputStart), {{"files", outputs}});

    // 7. Verification.
    const int64_t verifyBytes = kBaseBytes + surfaceMeshBytes(surface) +
                                verifyWorkingBytes(header, static_cast<int64_t>(surface.triangles.size()));
    const bool verifyFits = verifyBytes <= memoryLimit;
    if (config.getBool("verify.enabled") && !verifyFits) {
      const std::string reason = fmt::format(
          "skipped for the memory budget: verification needs about {} of {}; run `grainmesh verify` separately",
          formatBytes(verifyBytes), formatBytes(memoryLimit));
      spdlog::warn("verify: {}", reason);
      report["stages"]["verify"] = {{"skipped", reason}};
    }
    if (config.getBool("verify.enabled") && verifyFits) {
      stopIfSignalled("after the outputs, before verification");
      auto verifyStart = Clock::now();
      VerifyReport verifyReport = verifyMesh(*volume, surface, VerifyOptions{}, progress);
      // Name the delivered copy of these labels where there is one: work/ is
      // safe to delete after the run.
      if (fs::exists(out / "interpolated.h5")) verifyReport.volumeSource = (out / "interpolated.h5").string();
      writeVerifyReportJson(out / "verify.json", verifyReport);
      result.verified = true;
      result.verifyPassed = verifyReport.passed();
      stageReport("verify", since(verifyStart),
                  {{"passed", result.verifyPassed},
                   {"violations", verifyReport.separation.violations},
                   {"intersecting_pairs", verifyReport.mesh.intersections.intersectingPairs},
                   {"failures", verifyReport.failures()}});
      spdlog::info("verify: {} ({} violations, {} intersecting pairs) in {:.2f} s",
                   result.verifyPassed ? "PASS" : "FAIL", verifyReport.separation.violations,
                   verifyReport.mesh.intersections.intersectingPairs, since(verifyStart));
    }
  }
  result.seconds = since(start);
  report["seconds"] = result.seconds;
  report["peak_memory_bytes"] = peakResidentBytes();
  report["memory_limit_bytes"] = memoryLimit;
  report["voxels"] = header.dims.voxels();
  report["midpoint_triangles"] = result.midpointTriangles;
  report["output_triangles"] = result.outputTriangles;
  report["positions"] = positions.kind == PositionGrid::Kind::kDraco
                            ? json{{"grid", "draco"},
                                   {"bits", positions.bits},
                                   {"step", positions.step},
                                   {"origin", positions.origin}}
                            : json{{"grid", "float32"}};
  writeJsonAtomically(out / "report.json", report);
  return result;
}

}  // namespace grainmesh
