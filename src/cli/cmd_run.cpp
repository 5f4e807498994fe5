// grainmesh run CONFIG: the whole pipeline from a run configuration
// (pipeline/run.hpp). SIGINT/SIGTERM stop it at the next unit boundary or
// inside a long simplification, --max-time at the next unit boundary, with
// exit code 5; --resume continues.
#include <fmt/format.h>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <atomic>
#include <fstream>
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

// run.log in the output folder: what the run logs at the configuration's
// level (-q quiets the terminal only). Lines are held in memory until the
// folder is this run's (RunOptions::onFolderReady), so a run refused at its
// start (the folder in use, a missing input) leaves the last run's log as it
// was; the error that ends a run is its last line.
class RunLog {
 public:
  RunLog(std::filesystem::path path, spdlog::level::level_enum level) : path_(std::move(path)), level_(level) {
    buffer_ = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(kBufferedLines);
    buffer_->set_pattern(kPattern);
    buffer_->set_level(level_);
    spdlog::default_logger()->sinks().push_back(buffer_);
  }
  RunLog(const RunLog&) = delete;
  RunLog& operator=(const RunLog&) = delete;
  ~RunLog() {
    remove(buffer_);
    remove(file_);
  }

  void start(bool append) {
    try {
      {
        std::ofstream file(path_, append ? std::ios::app : std::ios::trunc);
        for (const std::string& line : buffer_->last_formatted()) file << line;
        if (!file) throw spdlog::spdlog_ex("cannot open it for writing");
      }
      file_ = std::make_shared<spdlog::sinks::basic_file_sink_mt>(path_.string(), false);
      file_->set_pattern(kPattern);
      file_->set_level(level_);
      spdlog::default_logger()->sinks().push_back(file_);
    } catch (const spdlog::spdlog_ex& failure) {
      spdlog::warn("cannot write {}: {}", path_.string(), failure.what());
    }
    remove(buffer_);
  }

  void recordFatal(const std::string& what) {
    if (!file_) return;
    file_->log(spdlog::details::log_msg(spdlog::source_loc{}, "grainmesh", spdlog::level::err, what));
    file_->flush();
  }

 private:
  static constexpr size_t kBufferedLines = 10000;
  static constexpr const char* kPattern = "[%Y-%m-%d %H:%M:%S.%e] [%l] %v";

  template <class Sink>
  static void remove(std::shared_ptr<Sink>& sink) {
    if (!sink) return;
    auto& sinks = spdlog::default_logger()->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), sink), sinks.end());
    sink.reset();
  }

  std::filesystem::path path_;
  spdlog::level::level_enum level_;
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> buffer_;
  std::shared_ptr<spdlog::sinks::basic_file_sink_mt> file_;
};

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
  // One log file per run: rank 0 (or the single process) writes it, at the
  // configuration's level shifted by -v only; the terminal keeps -q.
  std::optional<RunLog> runLog;
  if (config.getBool("log.file") && !out.empty() && cluster.isCoordinator() && arguments.share.empty()) {
    const auto consoleLevel = spdlog::get_level();
    const auto fileLevel = static_cast<spdlog::level::level_enum>(
        std::clamp(static_cast<int>(spdlog::level::from_str(config.getString("log.level"))) -
                       std::max(global.verbosity, 0),
                   static_cast<int>(spdlog::level::trace), static_cast<int>(spdlog::level::err)));
    spdlog::default_logger()->sinks().front()->set_level(consoleLevel);
    spdlog::set_level(std::min(consoleLevel, fileLevel));
    runLog.emplace(out / "run.log", fileLevel);
  }

  RunOptions options;
  options.resume = arguments.resume;
  options.maxSeconds = arguments.maxTime;
  options.stopRequested = &interruptFlag();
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
  if (runLog) options.onFolderReady = [&] { runLog->start(arguments.resume); };
  auto progress = makeProgressSink(global, OnInterrupt::kContinue);
  RunResult result;
  try {
    result = runPipeline(config, options, *progress);
  } catch (const std::exception& error) {
    if (runLog) runLog->recordFatal(error.what());
    throw;
  }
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
                      "Stop at the next unit boundary after this many seconds (exit code 5; --resume continues; "
                      "0: no limit)")
      ->check(nonNegativeNumber());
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
