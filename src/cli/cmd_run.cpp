// grainmesh run CONFIG: the whole pipeline from a run configuration
// (pipeline/run.hpp). SIGINT/SIGTERM stop it at the next unit boundary or
// inside a long simplification, --max-time at the next unit boundary, with
// exit code 5; --resume continues.
#include <fmt/format.h>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/spdlog.h>
#include <tbb/global_control.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <tuple>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"
#include "grainmesh/pipeline/cluster.hpp"
#include "grainmesh/pipeline/run.hpp"
#include "grainmesh/util/memory.hpp"

namespace grainmesh::cli {
namespace {

std::atomic<bool> stopRequested{false};
extern "C" void requestStop(int) { stopRequested.store(true); }

struct RunArguments {
  std::string config;
  ConfigOptions overrides;
  bool resume = false;
  double maxTime = 0;
  int64_t pauseAfterBatches = -1;
  std::string pauseStage;
  std::string pauseMarker;
  int pauseRank = -1;
  int64_t finalPassMaxTriangles = -1;
  int64_t dracoPartMaxTriangles = 0;
  bool stopInFirstSimplification = false;
  std::string stopAfter;
  std::string share;  // "I/N"
};

// "I/N" with 0 <= I < N.
std::pair<int, int> parseShare(const std::string& text) {
  int share = -1, shares = 0;
  char slash = 0, extra = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &share, &slash, &shares, &extra) != 3 || slash != '/' || shares < 1 ||
      share < 0 || share >= shares) {
    throw ConfigError(fmt::format("--share {}: expected I/N with 0 <= I < N (e.g. $SLURM_ARRAY_TASK_ID/"
                                  "$SLURM_ARRAY_TASK_COUNT)",
                                  text));
  }
  return {share, shares};
}

int environmentInt(const char* name) {
  const char* value = std::getenv(name);
  return value ? std::atoi(value) : 0;
}

void run(const RunArguments& arguments, GlobalOptions& global) {
  const Cluster& cluster = Cluster::world();
  // srun without an MPI plugin starts independent copies that would all
  // write the same folder.
  if (!cluster.distributed() && environmentInt("SLURM_STEP_NUM_TASKS") > 1) {
    throw ConfigError(fmt::format(
        "this Slurm step has {} tasks but they are not one MPI job{}: launch with `srun --mpi=pmix` (or mpirun) so the "
        "ranks share the work, or with one task",
        environmentInt("SLURM_STEP_NUM_TASKS"), clusterSupportBuilt() ? "" : " (this grainmesh has no MPI support)"));
  }
  ConfigOptions configOptions = arguments.overrides;
  configOptions.file = arguments.config;
  const Config config = resolveConfig(configOptions);
  applyLogLevel(global, config.getString("log.level"));
  if (arguments.maxTime < 0) throw ConfigError(fmt::format("--max-time is {}; expected >= 0 seconds", arguments.maxTime));
  const int64_t threads = config.getInt("resources.threads");
  std::optional<tbb::global_control> threadLimit;
  if (threads > 0) threadLimit.emplace(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(threads));

  const std::filesystem::path out = config.getString("output.folder");
  std::shared_ptr<spdlog::sinks::basic_file_sink_mt> fileSink;
  // One log file per run: rank 0 (or the single process) writes it.
  if (config.getBool("log.file") && !out.empty() && cluster.isCoordinator() && arguments.share.empty()) {
    std::error_code error;
    std::filesystem::create_directories(out, error);
    if (!error) {
      try {
        fileSink = std::make_shared<spdlog::sinks::basic_file_sink_mt>((out / "run.log").string(), !arguments.resume);
        spdlog::default_logger()->sinks().push_back(fileSink);
      } catch (const spdlog::spdlog_ex& failure) {
        spdlog::warn("cannot write {}: {}", (out / "run.log").string(), failure.what());
      }
    }
  }
  struct SinkRemover {
    std::shared_ptr<spdlog::sinks::basic_file_sink_mt> sink;
    ~SinkRemover() {
      if (!sink) return;
      auto& sinks = spdlog::default_logger()->sinks();
      sinks.erase(std::remove(sinks.begin(), sinks.end(), sink), sinks.end());
    }
  } remover{fileSink};

  stopRequested.store(false);
  std::signal(SIGTERM, requestStop);
  std::signal(SIGINT, requestStop);
  RunOptions options;
  options.resume = arguments.resume;
  options.maxSeconds = arguments.maxTime;
  options.stopRequested = &stopRequested;
  options.pauseAfterBatches = arguments.pauseAfterBatches;
  options.pauseStage = arguments.pauseStage;
  options.pauseMarker = arguments.pauseMarker;
  options.pauseRank = arguments.pauseRank;
  options.finalPassMaxTriangles = arguments.finalPassMaxTriangles;
  options.dracoPartMaxTriangles = arguments.dracoPartMaxTriangles;
  options.stopInFirstSimplification = arguments.stopInFirstSimplification;
  options.stopAfter = arguments.stopAfter;
  if (!arguments.share.empty()) {
    std::tie(options.share, options.shares) = parseShare(arguments.share);
    options.resume = true;  // a share never clears the work of the others
  }
  auto progress = makeProgressSink(global);
  const RunResult result = runPipeline(config, options, *progress);
  std::signal(SIGTERM, SIG_DFL);
  std::signal(SIGINT, SIG_DFL);
  if (!result.complete) {
    // unitsRun counts the distributed units (gaps, facet units) only.
    const std::string units =
        result.unitsRun > 0 ? fmt::format(" ({} distributed work unit(s) here)", result.unitsRun) : "";
    spdlog::info("stopped after {} in {:.2f} s{}; `grainmesh run CONFIG --resume` continues", result.stoppedAfter,
                 result.seconds, units);
    return;
  }
  spdlog::info("run finished in {:.2f} s: {} midpoint -> {} triangles{}; outputs in {}; peak memory {}", result.seconds,
               result.midpointTriangles, result.outputTriangles,
               result.verified ? (result.verifyPassed ? ", verify PASS" : ", verify FAIL") : "",
               result.outputFolder.string(), formatBytes(peakResidentBytes()));
  if (result.verified && !result.verifyPassed) global.exitCode = static_cast<int>(ExitCode::kVerifyFailed);
}

void setup(CLI::App& app, GlobalOptions& global) {
  auto* command = app.add_subcommand("run", "Run the whole pipeline from a configuration file");
  auto arguments = std::make_shared<RunArguments>();
  command->add_option("config", arguments->config, "Run configuration (TOML)")->required();
  command->add_option("--set", arguments->overrides.assignments, "Override a key: section.key=value (repeatable)");
  command->add_flag("--resume", arguments->resume,
                    "Continue the work recorded in the output folder's work/ (safe on a first run)");
  command->add_option("--max-time", arguments->maxTime,
                      "Stop at the next unit boundary after this many seconds (exit code 5; --resume continues)");
  command->add_option("--debug-pause-after-batches", arguments->pauseAfterBatches,
                      "Testing: after N unit boundaries (see --debug-pause-stage), create --debug-pause-marker "
                      "and wait (for kill -9)")
      ->group("");
  command->add_option("--debug-pause-marker", arguments->pauseMarker, "Testing: marker file")->group("");
  command->add_option("--debug-pause-stage", arguments->pauseStage,
                      "Testing: count only this stage's unit boundaries toward the pause")
      ->check(CLI::IsMember({"volume", "facets", "glue", "blocks"}))
      ->group("");
  command->add_option("--debug-pause-rank", arguments->pauseRank, "Testing: only this MPI rank pauses")->group("");
  command->add_option("--debug-final-pass-max-triangles", arguments->finalPassMaxTriangles,
                      "Testing: block path surfaces above this many triangles skip the final whole-surface pass")
      ->group("");
  command->add_option("--debug-draco-part-triangles", arguments->dracoPartMaxTriangles,
                      "Testing: Draco files of at most this many triangles")
      ->group("");
  command->add_flag("--debug-stop-in-simplification", arguments->stopInFirstSimplification,
                    "Testing: stop as a signal would during the first whole-surface or block simplification")
      ->group("");
  command->add_option("--stop-after", arguments->stopAfter,
                      "Stop after this stage, its work recorded: volume, facets or blocks (--resume continues)")
      ->check(CLI::IsMember({"volume", "facets", "blocks"}));
  command->add_option("--share", arguments->share,
                      "Job arrays: run share I of N of the facet units (I/N) after a --stop-after volume run, then "
                      "stop; a final --resume run glues them");
  command->callback([arguments, &global] { run(*arguments, global); });
}

GRAINMESH_REGISTER_COMMAND(5, setup);

}  // namespace
}  // namespace grainmesh::cli
