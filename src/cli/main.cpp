// grainmesh: segmented serial sections in, simplified multi-region boundary
// surfaces out. Maps library exceptions to the exit codes documented in
// docs/configuration.md.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <csignal>
#include <iostream>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"
#include "grainmesh/pipeline/cluster.hpp"

namespace grainmesh::cli {

std::atomic<bool>& interruptFlag() {
  static std::atomic<bool> flag{false};
  return flag;
}

namespace {
// The first signal asks the command to stop cleanly; a second one, for a
// phase that does not look (reading a large file), ends the process at once.
extern "C" void requestInterrupt(int signal) {
  if (interruptFlag().exchange(true)) {
    std::signal(signal, SIG_DFL);
    std::raise(signal);
  }
}
}  // namespace

std::vector<CommandEntry>& commandRegistry() {
  static std::vector<CommandEntry> registry;
  return registry;
}

void applyLogLevel(const GlobalOptions& options, const std::string& base) {
  // spdlog's levels run trace (0) .. err (4); the schema allows only those names.
  const int level = std::clamp(static_cast<int>(spdlog::level::from_str(base)) - options.verbosity,
                               static_cast<int>(spdlog::level::trace), static_cast<int>(spdlog::level::err));
  spdlog::set_level(static_cast<spdlog::level::level_enum>(level));
}

}  // namespace grainmesh::cli

int main(int argc, char** argv) {
  using namespace grainmesh;
  auto logger = spdlog::stderr_color_mt("grainmesh");
  logger->set_pattern("%^[%L]%$ %v");
  spdlog::set_default_logger(logger);

  CLI::App app{"grainmesh: simplified, voxel-accurate boundary surfaces from segmented serial sections"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("grainmesh 0.1.0"));
  cli::GlobalOptions options;
  app.add_flag("-v,--verbose", [&](int64_t count) { options.verbosity += static_cast<int>(count); },
               "More log output (repeatable)");
  app.add_flag("-q,--quiet", [&](int64_t count) { options.verbosity -= static_cast<int>(count); },
               "Less log output (repeatable)");
  app.add_flag("--no-progress", options.noProgress, "Do not show progress");
  app.parse_complete_callback([&] { cli::applyLogLevel(options); });
  // -v, -q and --no-progress also after the subcommand's name.
  app.fallthrough();
  std::signal(SIGTERM, cli::requestInterrupt);
  std::signal(SIGINT, cli::requestInterrupt);

  auto& registry = cli::commandRegistry();
  std::sort(registry.begin(), registry.end(), [](const auto& a, const auto& b) { return a.order < b.order; });
  for (auto& entry : registry) entry.setup(app, options);

  // One rank of an MPI job ends the whole job on an error: the others would
  // wait for it forever. abortCluster returns for a single process.
  auto fail = [](int code) {
    abortCluster(code);
    return code;
  };
  try {
    const Cluster& cluster = initialiseCluster(argc, argv);
    if (cluster.distributed()) {
      logger->set_pattern(fmt::format("%^[%L]%$ rank {}: %v", cluster.rank()));
    }
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    const int code = app.exit(error);
    return code == 0 ? 0 : fail(static_cast<int>(ExitCode::kUsage));
  } catch (const Error& error) {
    spdlog::error("{}", error.what());
    return fail(static_cast<int>(error.exitCode()));
  } catch (const std::bad_alloc&) {
    spdlog::error("out of memory (raise resources.memory_limit or free memory)");
    return fail(static_cast<int>(ExitCode::kResources));
  } catch (const std::exception& error) {
    spdlog::error("internal error: {}", error.what());
    return fail(static_cast<int>(ExitCode::kInternal));
  }
  finaliseCluster();
  return options.exitCode;
}
