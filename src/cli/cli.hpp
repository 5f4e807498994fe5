#pragma once
// The grainmesh command line: one binary, one file per subcommand. Each
// subcommand file registers itself with GRAINMESH_REGISTER_COMMAND, so adding
// a command touches no shared file.
#include <CLI/CLI.hpp>

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "grainmesh/util/progress.hpp"

namespace grainmesh::cli {

struct GlobalOptions {
  int verbosity = 0;  // -v raises, -q lowers
  bool noProgress = false;
  int exitCode = 0;  // set by a command that finishes without error but must fail (verify)
};

// Sets the log level: `base` (a run configuration's log.level; "info"
// without one) shifted by -v / -q.
void applyLogLevel(const GlobalOptions& options, const std::string& base = "info");

// What a progress sink does once a signal has set interruptFlag(): throw
// InterruptedError from its next call (a command without units of its own),
// or nothing (`run`, which stops at unit boundaries itself).
enum class OnInterrupt { kThrow, kContinue };

// Terminal bar with rate and ETA when stderr is a terminal, else a plain
// line every few seconds (batch jobs).
std::unique_ptr<ProgressSink> makeProgressSink(const GlobalOptions& options,
                                               OnInterrupt onInterrupt = OnInterrupt::kThrow);

using CommandSetup = std::function<void(CLI::App& app, GlobalOptions& options)>;
struct CommandEntry {
  int order;  // position in --help
  CommandSetup setup;
};
std::vector<CommandEntry>& commandRegistry();

struct CommandRegistrar {
  CommandRegistrar(int order, CommandSetup setup) { commandRegistry().push_back({order, std::move(setup)}); }
};

}  // namespace grainmesh::cli

#define GRAINMESH_CLI_CONCAT2(a, b) a##b
#define GRAINMESH_CLI_CONCAT(a, b) GRAINMESH_CLI_CONCAT2(a, b)
#define GRAINMESH_REGISTER_COMMAND(order, fn) \
  static ::grainmesh::cli::CommandRegistrar GRAINMESH_CLI_CONCAT(registrar_, __LINE__)(order, fn)

#include "grainmesh/pipeline/config.hpp"

namespace grainmesh::cli {

// Options every config-driven command shares: --config FILE and --set k=v.
struct ConfigOptions {
  std::string file;
  std::vector<std::string> assignments;
};
void addConfigOptions(CLI::App& command, ConfigOptions& options);
// Defaults, then the file (if any), then each --set in order.
Config resolveConfig(const ConfigOptions& options);
// `text` as a TOML basic string (for Config::set of a path from the command line).
std::string tomlBasicString(const std::string& text);

}  // namespace grainmesh::cli

#include "grainmesh/io/volume_io.hpp"

namespace grainmesh::cli {

// Read options for the labels of a surface command's volume: no grey guide;
// `--dataset` names the HDF5 labels dataset, or for a .dream3d file the
// FeatureIds path (the HDF5 default "/labels" keeps DREAM.3D's default).
VolumeReadOptions labelsOnlyReadOptions(const std::string& volumePath, const std::string& dataset);

}  // namespace grainmesh::cli

#include <filesystem>

namespace grainmesh::cli {

// Before any work, so a typo costs nothing: `path` (the value of `what`, e.g.
// "-o") must be a file that can be created (its folder exists and is
// writable; it is not a folder) and none of `inputs` (the same file, also
// through links: writing it would destroy the input). Throws ConfigError
// (exit 2) for a clash or a folder, ResourceError (exit 4) for a folder that
// is missing or not writable.
void checkOutputPath(const std::string& what, const std::filesystem::path& path,
                     const std::vector<std::filesystem::path>& inputs = {});

// Set by SIGINT / SIGTERM (handlers installed in main): `run` stops at its
// next unit boundary, the other commands at their next progress update
// (InterruptedError, exit 5), leaving no output behind.
std::atomic<bool>& interruptFlag();

// Option checks with short messages (CLI11's own print DBL_MAX in full) that
// also refuse nan: a number >= 0, or > 0.
CLI::Validator nonNegativeNumber();
CLI::Validator positiveNumber();

}  // namespace grainmesh::cli
