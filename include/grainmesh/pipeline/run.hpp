#pragma once
// `grainmesh run CONFIG`: the whole pipeline from a run configuration
// (docs/architecture.md): input -> interpolation (when slices are missing)
// -> facet index -> per-facet extraction and simplification with hooks locked
// (facet_stage.hpp) -> glue -> whole-surface simplification -> outputs
// (PLY, Draco, DREAM.3D + XDMF, report.json) and, when asked, verification.
// Every unit of work is committed atomically into the work folder and
// recorded, so a run stopped by a crash, kill -9, a signal or --max-time
// continues with `resume` and gives byte-identical mesh outputs.
// Under MPI (cluster.hpp), interpolation gaps and facet batches are handed
// out over the ranks as units of work (work_units.hpp); rank 0 gathers them
// and runs everything else; the outputs are byte-identical to a single
// process's.
#include <atomic>
#include <functional>
#include <cstdint>
#include <filesystem>
#include <string>

#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/pipeline/config.hpp"
#include "grainmesh/pipeline/facet_stage.hpp"
#include "grainmesh/util/progress.hpp"

namespace grainmesh {

struct RunOptions {
  // Continue the work recorded in the work folder (safe on a first run). Off:
  // the work folder is cleared first.
  bool resume = false;
  // Stop at the next unit boundary after this many seconds (0: no limit).
  double maxSeconds = 0;
  // Set (e.g. by a signal handler) to stop at the next unit boundary, or
  // inside the whole-surface and block simplifications, which are long.
  const std::atomic<bool>* stopRequested = nullptr;
  // Called once the output folder is this run's (locked, its work folder
  // checked and cleared or resumed), before anything is computed: where the
  // CLI starts run.log, so a run refused earlier leaves the last one's log.
  std::function<void()> onFolderReady;
  // Tests of that stop: act as if the signal came during the first of those
  // simplifications.
  bool stopInFirstSimplification = false;
  // Tests of crash safety: after this many unit boundaries (gap units, facet
  // batches, the glue, blocks; see pauseStage), create `pauseMarker` and wait
  // forever (for a kill -9). Negative: never.
  int64_t pauseAfterBatches = -1;
  std::filesystem::path pauseMarker;
  int pauseRank = -1;  // distributed runs: only this rank pauses (-1: any)
  // Only the unit boundaries of this stage count toward pauseAfterBatches
  // ("volume", "facets", "glue" or "blocks"; empty: every stage's).
  std::string pauseStage;
  // Tests of the block rounds: a surface of more triangles than this counts
  // as too large for the final whole-surface pass (negative: the budget decides).
  int64_t finalPassMaxTriangles = -1;
  // Tests of the Draco parts: files of at most this many triangles (0: as
  // the budget allows).
  int64_t dracoPartMaxTriangles = 0;

  // Stop after this stage with its work recorded ("volume", "facets" or,
  // on the block path, "blocks"; empty: run to the end). A later run with resume continues.
  std::string stopAfter;
  // Job arrays (issue 8): run only share `share` of `shares` of the facet
  // units (the volume stage must be done), write them into the work folder
  // and stop; shares == 0: not a share.
  int share = 0, shares = 0;
};

struct RunResult {
  std::filesystem::path outputFolder;
  int64_t midpointTriangles = 0;  // after per-facet extraction (whole midpoint surface)
  int64_t outputTriangles = 0;
  bool verified = false;
  bool verifyPassed = false;
  double seconds = 0;
  // False when this process stopped before the outputs: a worker rank, a
  // share of a job array, or stopAfter.
  bool complete = true;
  std::string stoppedAfter;  // the last stage this process finished when !complete
  int64_t unitsRun = 0;      // distributed work units run by this process
};

// Memory the run is expected to need at most, from the facet index (bytes);
// used to fail early when resources.memory_limit cannot work.
struct MemoryPlan {
  int64_t windowBytes = 0;      // label slices of the tallest facet window
  int64_t openFacetBytes = 0;   // buffered triangles of open facets
  int64_t glueBytes = 0;        // the glued surface and its simplification
  int64_t wholeDomainBytes = 0; // labels of the whole volume (whole-surface pass)
  double gluedFraction = 1.0;   // expected glued / midpoint triangles
  int64_t tileCubes = 0;        // per-facet stage tiles (0: whole slices)
  // The larger of the per-facet stage and the in-memory glue pass, plus the
  // process itself.
  int64_t totalBytes() const;
};

// Throws ConfigError / InputError / ResourceError (memory budget, disk) /
// InterruptedError (stopped; resume continues).
RunResult runPipeline(const Config& config, const RunOptions& options, ProgressSink& progress = nullProgress());

// Fingerprint of the settings that determine the outputs (every section but
// [resources], [log], [output] and [verify]): a resumed run must match it.
std::string configFingerprint(const Config& config);

// `grainmesh glue`: the glue stage alone on a run's stored facets. `folder`
// is a run's output folder (its work/ is used) or the work folder itself.
// Joins every facet of work/facets.lmdb through the hooks' shared vertices
// (glueFacets), in memory. Throws InputError when the folder holds no work
// manifest, or its facet stage is not finished (a store missing facets
// would glue into a surface with holes).
SurfaceMesh glueRunFacets(const std::filesystem::path& folder, GlueStats* stats = nullptr);

}  // namespace grainmesh
