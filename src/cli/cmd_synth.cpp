// grainmesh synth SHAPE -o OUT.h5: the paper's synthetic cases and Voronoi
// polycrystals as ground truth, plus (--keep-every K) the sparse input beside it.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <charconv>
#include <cmath>
#include <filesystem>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/util/memory.hpp"
#include "grainmesh/volume/synth.hpp"

namespace grainmesh::cli {
namespace {

struct SynthArguments {
  std::string shape;
  std::string size;
  std::string spacing;
  std::string output;
  int64_t grains = 100;
  uint64_t seed = 1;
  int keepEvery = 0;
  bool noOptical = false;
  double noise = 0.1;
  double boundaryWidth = 1.0;
};

std::vector<std::string> splitAt(const std::string& text, char separator) {
  std::vector<std::string> parts(1);
  for (char c : text) {
    if (c == separator) {
      parts.emplace_back();
    } else {
      parts.back() += c;
    }
  }
  return parts;
}

// "800x213x71" -> Dims; every extent a positive integer.
Dims parseSize(const std::string& text) {
  const auto parts = splitAt(text, 'x');
  int64_t values[3] = {0, 0, 0};
  bool ok = parts.size() == 3;
  for (size_t i = 0; ok && i < 3; ++i) {
    const std::string& part = parts[i];
    const auto [end, error] = std::from_chars(part.data(), part.data() + part.size(), values[i]);
    ok = !part.empty() && error == std::errc() && end == part.data() + part.size() && values[i] > 0;
  }
  if (!ok) {
    throw ConfigError(fmt::format("synth: --size '{}' is not valid; expected three positive integers XxYxZ, "
                                  "e.g. 800x213x71",
                                  text));
  }
  return {values[0], values[1], values[2]};
}

// "1,1,5" -> spacing in x, y, z; each a positive number.
std::array<double, 3> parseSpacing(const std::string& text) {
  const auto parts = splitAt(text, ',');
  std::array<double, 3> values{};
  bool ok = parts.size() == 3;
  for (size_t i = 0; ok && i < 3; ++i) {
    const std::string& part = parts[i];
    const auto [end, error] = std::from_chars(part.data(), part.data() + part.size(), values[i]);
    ok = !part.empty() && error == std::errc() && end == part.data() + part.size() && values[i] > 0 &&
         std::isfinite(values[i]);
  }
  if (!ok) {
    throw ConfigError(fmt::format("synth: --spacing '{}' is not valid; expected three positive numbers "
                                  "SX,SY,SZ, e.g. 1,1,5",
                                  text));
  }
  return values;
}

void run(const SynthArguments& arguments, bool keepEveryGiven, const GlobalOptions& global) {
  SynthOptions options;
  options.shape = parseSynthShape(arguments.shape);
  if (!arguments.size.empty()) options.dims = parseSize(arguments.size);
  if (!arguments.spacing.empty()) options.spacing = parseSpacing(arguments.spacing);
  options.grains = arguments.grains;
  options.seed = arguments.seed;
  options.optical = !arguments.noOptical;
  options.opticalNoise = arguments.noise;
  options.boundaryWidth = arguments.boundaryWidth;
  if (keepEveryGiven && arguments.keepEvery < 1) {
    throw ConfigError(fmt::format("synth: --keep-every is {}; expected at least 1", arguments.keepEvery));
  }
  options.keepEvery = keepEveryGiven ? arguments.keepEvery : 0;

  // Validate everything and open both writers before the work starts.
  const VolumeHeader header = synthHeader(options);
  const std::filesystem::path truthPath(arguments.output);
  auto truth = openVolumeWriter(truthPath, header);
  std::filesystem::path sparsePath;
  std::unique_ptr<VolumeWriter> sparse;
  if (options.keepEvery > 0) {
    sparsePath = synthSparsePath(truthPath);
    sparse = openVolumeWriter(sparsePath, synthSparseHeader(options));
  }

  auto progress = makeProgressSink(global);
  const SynthResult result = synthesize(options, *truth, sparse.get(), *progress);

  // Both outputs or neither: the sparse file goes first and is removed again
  // if the ground truth cannot be committed.
  if (sparse) sparse->commit();
  try {
    truth->commit();
  } catch (...) {
    if (sparse) {
      std::error_code ignored;
      std::filesystem::remove(sparsePath, ignored);
    }
    throw;
  }

  const Dims& d = result.header.dims;
  std::string written = truthPath.string();
  if (sparse) {
    written += fmt::format(" and {} ({} known slices)", sparsePath.string(), result.sparseHeader.knownSlices.size());
  }
  spdlog::info("synth {}: {}x{}x{}, {} regions in {:.2f} s, peak memory {}; wrote {}", synthShapeName(options.shape),
               d.nx, d.ny, d.nz, result.regions, result.seconds, formatBytes(peakResidentBytes()), written);
}

void setup(CLI::App& app, GlobalOptions& global) {
  auto* command = app.add_subcommand("synth", "Write a synthetic label volume (sphere, sphere-boxes, spiral, voronoi)");
  auto arguments = std::make_shared<SynthArguments>();
  command->add_option("shape", arguments->shape, "sphere | sphere-boxes | spiral | voronoi")->required();
  command->add_option("--size", arguments->size, "Volume size XxYxZ (default: the shape's, e.g. 32x32x32)");
  command->add_option("--grains", arguments->grains, "Voronoi grain count")->capture_default_str();
  command->add_option("--seed", arguments->seed, "Random seed (grain positions, noise)")->capture_default_str();
  auto* keepEvery = command->add_option("--keep-every", arguments->keepEvery,
                                        "Also write OUT.sparse.EXT keeping slices 0, K, 2K, ... and the last");
  command->add_flag("--no-optical", arguments->noOptical, "Do not write the optical (grey) volume");
  command->add_option("--noise", arguments->noise, "Gaussian noise sigma of the optical volume")
      ->capture_default_str();
  command->add_option("--boundary-width", arguments->boundaryWidth,
                      "Width (sigma, voxels) of the dark band on boundaries in the optical volume")
      ->capture_default_str();
  command->add_option("--spacing", arguments->spacing, "Voxel spacing SX,SY,SZ (default 1,1,1)");
  command->add_option("-o,--output", arguments->output, "Ground-truth volume (.h5 or .vdb)")->required();
  command->callback([arguments, keepEvery, &global] { run(*arguments, keepEvery->count() > 0, global); });
}

GRAINMESH_REGISTER_COMMAND(15, setup);

}  // namespace
}  // namespace grainmesh::cli
