#include "test_support.hpp"

#include <algorithm>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <fstream>
#include <sstream>
#include <atomic>
#include <cstdio>
#include <cstdlib>

#include "grainmesh/io/volume_io.hpp"

namespace grainmesh::testing {

ScratchDir::ScratchDir() {
  static std::atomic<int> counter{0};
  path_ = std::filesystem::temp_directory_path() /
          ("grainmesh-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  std::filesystem::remove_all(path_);
  std::filesystem::create_directories(path_);
}

ScratchDir::~ScratchDir() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

CommandResult runCli(const std::string& args, const std::string& shellPrefix) {
  const std::string command = shellPrefix + " " + std::string(GRAINMESH_CLI) + " " + args + " 2>&1";
  CommandResult result;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) return result;
  std::array<char, 4096> buffer{};
  size_t n = 0;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) result.output.append(buffer.data(), n);
  const int status = ::pclose(pipe);
  result.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

std::string runThenKillNine(const std::filesystem::path& config, int64_t pauseAfterUnits,
                            const std::filesystem::path& marker, const std::string& extraArgs,
                            const std::function<void()>& whilePaused) {
  std::error_code ignored;
  std::filesystem::remove(marker, ignored);
  const std::string background = std::string(GRAINMESH_CLI) + " -q --no-progress run " + config.string() + " " +
                                 extraArgs + " --debug-pause-after-batches " + std::to_string(pauseAfterUnits) +
                                 " --debug-pause-marker " + marker.string() + " >/dev/null 2>&1 &";
  if (std::system(background.c_str()) != 0) return "could not start: " + background;
  for (int i = 0; i < 900 && !std::filesystem::exists(marker); ++i) ::usleep(100000);
  if (!std::filesystem::exists(marker)) return "the run never paused (no " + marker.string() + ")";
  ::usleep(100000);
  if (whilePaused) whilePaused();
  if (std::system(("kill -9 $(cat " + marker.string() + ")").c_str()) != 0) return "kill -9 failed";
  ::usleep(300000);
  return "";
}

MemoryVolume synthVolume(SynthShape shape, Dims dims, int64_t grains, uint64_t seed) {
  SynthOptions options;
  options.shape = shape;
  options.dims = dims;
  options.optical = false;
  options.seed = seed;
  if (grains > 0) options.grains = grains;
  MemoryVolume volume(synthHeader(options));
  synthesize(options, volume, nullptr);
  return volume;
}

std::filesystem::path sharedDataFile(const std::string& name) {
  const std::filesystem::path path = std::filesystem::path(GRAINMESH_SHARED_DATA) / name;
  return std::filesystem::exists(path) ? path : std::filesystem::path{};
}

std::filesystem::path writeUniformVolume(const std::filesystem::path& path, Dims dims, int32_t label) {
  VolumeHeader header;
  header.dims = dims;
  for (int32_t z = 0; z < dims.nz; ++z) header.knownSlices.push_back(z);
  MemoryVolume volume(header);
  for (int64_t z = 0; z < dims.nz; ++z)
    for (int64_t y = 0; y < dims.ny; ++y)
      for (int64_t x = 0; x < dims.nx; ++x) volume.label(x, y, z) = label;
  auto writer = openVolumeWriter(path, header);
  copyVolume(volume, *writer);
  writer->commit();
  return path;
}

std::string readBytes(const std::filesystem::path& path) {
  std::ifstream stream(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << stream.rdbuf();
  return bytes.str();
}

nlohmann::json readJson(const std::filesystem::path& path) {
  std::ifstream stream(path);
  return nlohmann::json::parse(stream);
}

std::multiset<std::array<uint64_t, 5>> triangleKeys(const SurfaceMesh& mesh) {
  std::multiset<std::array<uint64_t, 5>> keys;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    std::array<uint64_t, 3> ids{};
    for (int c = 0; c < 3; ++c) ids[c] = mesh.vertexIds[mesh.triangles[t][c]];
    const auto smallest = std::min_element(ids.begin(), ids.end()) - ids.begin();
    std::rotate(ids.begin(), ids.begin() + smallest, ids.end());
    keys.insert({ids[0], ids[1], ids[2], static_cast<uint64_t>(static_cast<uint32_t>(mesh.triangleLabels[t][0])),
                 static_cast<uint64_t>(static_cast<uint32_t>(mesh.triangleLabels[t][1]))});
  }
  return keys;
}

}  // namespace grainmesh::testing
