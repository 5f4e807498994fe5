// grainmesh interpolate SPARSE -o OUT: fill the unsegmented slices (paper
// section 4), optionally score the result against ground truth and write PNG
// previews of chosen slices.
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <tbb/global_control.h>

#include <charconv>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/cli.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "grainmesh/errors.hpp"
#include "grainmesh/interpolate/accuracy.hpp"
#include "grainmesh/interpolate/interpolate.hpp"
#include "grainmesh/interpolate/preview.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/util/memory.hpp"
#include "grainmesh/volume/synth.hpp"

namespace grainmesh::cli {
namespace {

struct InterpolateArguments {
  std::string input;
  std::string output;
  std::string method = "potts";
  std::string optical = "auto";
  std::string init;
  std::string neighbours;
  std::string truth;
  std::string preview;
  std::string previewDir;
  std::string reportJson;
  int threads = 0;
  int keepEvery = 0;
  // Deflate level 1: the output is written serially while the gaps are
  // solved, and level 4 costs 1.5 s more CPU on the 800x213x71 benchmark for
  // a 5% smaller file.
  int compressionLevel = 1;
  ScoreOptions score;
  InterpolateOptions options;
};

std::vector<int64_t> parseSliceList(const std::string& text) {
  std::vector<int64_t> slices;
  size_t begin = 0;
  while (begin <= text.size()) {
    size_t end = text.find(',', begin);
    if (end == std::string::npos) end = text.size();
    const std::string part = text.substr(begin, end - begin);
    int64_t value = 0;
    const auto [stop, error] = std::from_chars(part.data(), part.data() + part.size(), value);
    if (part.empty() || error != std::errc() || stop != part.data() + part.size() || value < 0) {
      throw ConfigError(fmt::format("--preview '{}' is not valid; expected slice indices like 3,7,12", text));
    }
    slices.push_back(value);
    begin = end + 1;
  }
  return slices;
}

nlohmann::json scoreJson(const AccuracyScore& score) {
  return {{"voxel_accuracy", score.voxelAccuracy}, {"mean_dice", score.meanDice},
          {"scored_slices", score.scoredSlices},    {"scored_voxels", score.scoredVoxels},
          {"regions", score.regions}};
}

void run(InterpolateArguments& arguments, const GlobalOptions& global) {
  InterpolateOptions& options = arguments.options;
  options.method = parseInterpolationMethod(arguments.method);
  options.optical = parseOpticalMode(arguments.optical);
  if (!arguments.init.empty()) options.init = parsePottsInit(arguments.init);
  if (!arguments.neighbours.empty()) options.neighbourWeighting = parseNeighbourWeighting(arguments.neighbours);
  validateInterpolateOptions(options);
  if (arguments.threads < 0) throw ConfigError(fmt::format("--threads is {}; expected >= 1", arguments.threads));
  if (arguments.keepEvery < 0) {
    throw ConfigError(fmt::format("--keep-every is {}; expected >= 1", arguments.keepEvery));
  }
  if (arguments.keepEvery > 0 && !arguments.truth.empty()) {
    throw ConfigError("--keep-every scores against the input itself; do not combine it with --truth");
  }
  std::vector<int64_t> previewSlices;
  if (!arguments.preview.empty()) {
    if (arguments.previewDir.empty()) throw ConfigError("--preview needs --preview-dir DIR");
    previewSlices = parseSliceList(arguments.preview);
  }
  std::optional<tbb::global_control> threadLimit;
  if (arguments.threads > 0) {
    threadLimit.emplace(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(arguments.threads));
  }

  auto input = openVolumeReader(arguments.input);
  VolumeReader* sparse = input.get();
  std::unique_ptr<VolumeReader> view;
  if (arguments.keepEvery > 0) {
    if (!input->header().fullySegmented()) {
      throw InputError(fmt::format("{}: --keep-every needs a fully segmented input ({} of {} slices known)",
                                   input->source(), input->header().knownSlices.size(), input->header().dims.nz));
    }
    view = sparseView(*input, sparseKnownSlices(input->header().dims.nz, arguments.keepEvery));
    sparse = view.get();
  }
  std::unique_ptr<VolumeReader> truth;
  if (!arguments.truth.empty()) truth = openVolumeReader(arguments.truth);
  for (int64_t z : previewSlices) {
    if (z >= sparse->header().dims.nz) {
      throw ConfigError(fmt::format("--preview slice {} is outside the volume (0..{})", z,
                                    sparse->header().dims.nz - 1));
    }
  }

  VolumeWriteOptions writeOptions;
  writeOptions.compressionLevel = arguments.compressionLevel;
  auto writer = openVolumeWriter(arguments.output, interpolatedHeader(sparse->header()), writeOptions);
  auto progress = makeProgressSink(global);
  const InterpolateResult result = interpolate(*sparse, *writer, options, *progress);
  writer->commit();
  writer.reset();

  nlohmann::json report;
  report["input"] = arguments.input;
  report["output"] = arguments.output;
  report["method"] = toString(options.method);
  report["dims"] = {sparse->header().dims.nx, sparse->header().dims.ny, sparse->header().dims.nz};
  report["known_slices"] = sparse->header().knownSlices.size();
  report["unknown_voxels"] = result.unknownVoxels;
  report["seconds"] = result.seconds;
  report["peak_memory_bytes"] = result.peakMemoryBytes;
  if (options.method == InterpolationMethod::kPotts) {
    report["optical"] = toString(resolveOpticalMode(options.optical, greyOf(sparse->header())));
    report["init"] = toString(options.init);
    report["neighbours"] = toString(options.neighbourWeighting);
    report["temperature"] = options.temperature;
    report["constant_sweeps"] = result.constantSweeps;
    report["max_quench_sweeps"] = result.maxQuenchSweeps;
    report["unconverged_gaps"] = result.unconvergedGaps;
    report["voxel_updates"] = result.voxelUpdates;
    report["updates_per_second"] = result.updatesPerSecond;
    report["swept_voxels"] = result.sweptVoxels;
    report["swept_voxels_per_second"] = result.seconds > 0 ? double(result.sweptVoxels) / result.seconds : 0.0;
    nlohmann::json sweeps = nlohmann::json::array();
    for (const SweepStats& sweep : result.sweeps) {
      sweeps.push_back({{"temperature", sweep.temperature},
                        {"acceptance", sweep.acceptanceRate()},
                        {"change", sweep.changeRate()}});
    }
    report["sweeps"] = sweeps;
  }

  std::cout << fmt::format("interpolated {} ({} slices, {} known) -> {} with {} in {:.2f} s, peak memory {}\n",
                           arguments.input, result.slices, sparse->header().knownSlices.size(), arguments.output,
                           toString(options.method), result.seconds, formatBytes(result.peakMemoryBytes));
  if (options.method == InterpolationMethod::kPotts) {
    std::cout << fmt::format(
        "potts: {} sweeps at t={}, quench {} sweeps at most ({} gaps unconverged), {} voxel updates ({:.1f} M/s; "
        "{} swept, {:.1f} M/s)\n",
        result.constantSweeps, options.temperature, result.maxQuenchSweeps, result.unconvergedGaps,
        result.voxelUpdates, result.updatesPerSecond / 1e6, result.sweptVoxels,
        result.seconds > 0 ? double(result.sweptVoxels) / result.seconds / 1e6 : 0.0);
    double solveSeconds = 0;
    for (const GapStats& gap : result.gaps) solveSeconds += gap.seconds;
    spdlog::debug("potts: {:.2f} s solving gaps (summed over gaps), {:.1f} M voxel updates/s per gap thread",
                  solveSeconds, solveSeconds > 0 ? double(result.voxelUpdates) / solveSeconds / 1e6 : 0.0);
    if (!result.sweeps.empty() && global.verbosity > 0) {
      for (size_t k = 0; k < result.sweeps.size(); ++k) {
        const SweepStats& sweep = result.sweeps[k];
        std::cout << fmt::format("  sweep {:3d} t={:.3f} acceptance {:.4f} changed {:.5f}\n", k, sweep.temperature,
                                 sweep.acceptanceRate(), sweep.changeRate());
      }
    }
  }

  if (truth || view) {
    auto resultReader = openVolumeReader(arguments.output);
    VolumeReader& reference = truth ? *truth : *input;
    const AccuracyScore score =
        scoreInterpolation(*resultReader, reference, sparse->header().knownSlices, arguments.score);
    std::cout << fmt::format("accuracy on {} unknown slices: voxel accuracy {:.4f}, mean Dice {:.4f} ({} regions)\n",
                             score.scoredSlices, score.voxelAccuracy, score.meanDice, score.regions);
    report["score"] = scoreJson(score);
  }

  if (!previewSlices.empty()) {
    auto resultReader = openVolumeReader(arguments.output);
    PreviewOptions previewOptions;
    for (int64_t z : previewSlices) {
      const auto path = std::filesystem::path(arguments.previewDir) / fmt::format("slice_{:04d}.png", z);
      writeInterpolationPreview(path, *sparse, *resultReader, truth ? truth.get() : (view ? input.get() : nullptr), z,
                                previewOptions);
      std::cout << fmt::format("preview: {}\n", path.string());
    }
  }

  if (!arguments.reportJson.empty()) writeFileAtomically(arguments.reportJson, report.dump(2) + "\n");
}

void setup(CLI::App& app, GlobalOptions& global) {
  auto* command = app.add_subcommand("interpolate", "Fill the unsegmented slices of a sparse label volume");
  auto arguments = std::make_shared<InterpolateArguments>();
  InterpolateOptions& o = arguments->options;
  command->add_option("sparse", arguments->input, "Sparse label volume (.h5, .dream3d, .vdb)")->required();
  command->add_option("-o,--output", arguments->output, "Interpolated volume (.h5 or .vdb)")->required();
  command->add_option("--method", arguments->method, "potts, nearest or distance")->capture_default_str();
  command->add_option("--temperature", o.temperature, "Metropolis temperature of the constant phase")
      ->capture_default_str();
  command->add_option("--sweeps", o.sweeps, "Sweeps at constant temperature before the quench")
      ->capture_default_str();
  command->add_option("--quench-threshold", o.quenchThreshold,
                      "Stop the quench when this fraction of unknown voxels changed in a sweep")
      ->capture_default_str();
  command->add_option("--max-quench-sweeps", o.maxQuenchSweeps, "Upper bound on quench sweeps")
      ->capture_default_str();
  command->add_option("--optical", arguments->optical, "auto, none, positive, inverted or gradient")
      ->capture_default_str();
  command->add_option("--optical-weight", o.opticalWeight, "w in U = (1 - w) + w * grey")->capture_default_str();
  command->add_option("--gradient-scale", o.gradientScale,
                      "gradient mode: |grad| giving boundary likelihood 1 (0 = 95th percentile)")
      ->capture_default_str();
  command->add_option("--init", arguments->init, "linear, random, bracket, nearest or distance (default linear)");
  command->add_option("--neighbours", arguments->neighbours,
                      "uniform, inverse-distance or inverse-square-distance neighbour weights (default inverse-distance)");
  command->add_option("--distance-margin", o.distanceMargin, "Distance method: clamp distances at N voxels")
      ->capture_default_str();
  command->add_option("--seed", o.seed, "Random seed")->capture_default_str();
  command->add_option("--threads", arguments->threads, "Worker threads (default: all cores)");
  command->add_option("--tile-size", o.tileSize, "x/y size of the blocks one task sweeps")->capture_default_str();
  command->add_option("--gaps-in-flight", o.gapsInFlight, "Gaps held in memory at once (0 = threads + 1)")
      ->capture_default_str();
  command->add_option("--compression-level", arguments->compressionLevel, "HDF5 deflate level of the output (0-9)")
      ->capture_default_str()
      ->check(CLI::Range(0, 9));
  command->add_option("--init-fidelity", o.initFidelity, "Weight holding voxels to their initial label")
      ->capture_default_str();
  command->add_option("--freeze-agreement", o.freezeAgreement,
                      "Keep unknown voxels whose bracketing known slices agree (true/false)")
      ->capture_default_str();
  command->add_flag("--scalar-kernel", [arguments](int64_t) { arguments->options.vectorKernel = false; },
                    "Use the scalar Potts kernel (bit-identical, slower; for testing)")
      ->group("");
  command->add_option("--truth", arguments->truth, "Ground truth volume: score the unknown slices against it");
  command->add_option("--keep-every", arguments->keepEvery,
                      "Treat the (fully segmented) input as truth, keep every K-th slice and score the rest");
  command->add_option("--score-min-radius", arguments->score.minRadius,
                      "Score only voxels at least this far (voxels) from the slice centre");
  command->add_option("--score-max-radius", arguments->score.maxRadius,
                      "Score only voxels nearer than this (voxels) to the slice centre");
  command->add_option("--preview", arguments->preview, "Slices to preview as PNG, e.g. 3,7,12");
  command->add_option("--preview-dir", arguments->previewDir, "Folder for the preview PNGs");
  command->add_option("--report-json", arguments->reportJson, "Write run statistics (and scores) as JSON");
  command->callback([arguments, &global] { run(*arguments, global); });
}

GRAINMESH_REGISTER_COMMAND(40, setup);

}  // namespace
}  // namespace grainmesh::cli
