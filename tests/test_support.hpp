#pragma once
// Shared helpers for the test suite: scratch folders, running the CLI, data paths.
#include <array>
#include <cstdint>
#include <set>
#include <filesystem>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/volume/synth.hpp"

namespace grainmesh::testing {

// A fresh empty folder under the system temp dir, removed when destroyed.
class ScratchDir {
 public:
  ScratchDir();
  ~ScratchDir();
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

struct CommandResult {
  int exitCode = -1;
  std::string output;  // stdout and stderr together
};
// Runs the grainmesh CLI with `args` (shell-quoted by the caller) through
// /bin/sh; `shellPrefix` runs first in the same shell (e.g. "ulimit -f 64;").
CommandResult runCli(const std::string& args, const std::string& shellPrefix = "");

// Starts `grainmesh run CONFIG EXTRA` in the background, paused after
// `pauseAfterUnits` unit boundaries (--debug-pause-after-batches), calls
// `whilePaused` (if set) and kills the run there with kill -9. Returns "" on
// success, else what went wrong.
std::string runThenKillNine(const std::filesystem::path& config, int64_t pauseAfterUnits,
                            const std::filesystem::path& marker, const std::string& extraArgs = "",
                            const std::function<void()>& whilePaused = {});

// The ground truth of a synthetic shape (labels only) in memory; grains and
// seed matter for voronoi (0 grains: the generator's default).
MemoryVolume synthVolume(SynthShape shape, Dims dims, int64_t grains = 0, uint64_t seed = 1);

// Writes a fully segmented HDF5 volume of `dims` whose every voxel holds
// `label` (kVoidLabel: all void), and returns `path`.
std::filesystem::path writeUniformVolume(const std::filesystem::path& path, Dims dims, int32_t label);

// ../shared/data/NAME, or empty if the shared folder is absent.
std::filesystem::path sharedDataFile(const std::string& name);

// A whole file's bytes (for byte-identical output checks) and a JSON file.
std::string readBytes(const std::filesystem::path& path);
nlohmann::json readJson(const std::filesystem::path& path);

// A mesh's triangles as vertex-id triples (rotated so the smallest id comes
// first, keeping the winding) with their labels: a numbering-free key.
std::multiset<std::array<uint64_t, 5>> triangleKeys(const SurfaceMesh& mesh);

}  // namespace grainmesh::testing
