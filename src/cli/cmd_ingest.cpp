// grainmesh ingest: read any supported input (config [input]) and write it as
// .vdb (sparse, Blosc) or HDF5 per the conventions.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/pipeline/input.hpp"
#include "grainmesh/util/memory.hpp"
#include "grainmesh/volume/label_volume.hpp"

namespace grainmesh::cli {
namespace {


void setup(CLI::App& app, GlobalOptions& global) {
  auto* command = app.add_subcommand("ingest", "Convert an input volume or TIFF stack to .vdb or .h5");
  auto options = std::make_shared<ConfigOptions>();
  auto input = std::make_shared<std::string>();
  auto output = std::make_shared<std::string>();
  command->add_option("input", *input, "Input volume (overrides input.path)");
  command->add_option("-o,--output", *output, "Output volume (.vdb or .h5)")->required();
  addConfigOptions(*command, *options);
  command->callback([options, input, output, &global] {
    Config config = resolveConfig(*options);
    applyLogLevel(global, config.getString("log.level"));
    if (!input->empty()) config.set("input.path=" + tomlBasicString(*input));
    checkOutputPath("-o", *output, {config.getString("input.path")});
    const auto start = std::chrono::steady_clock::now();
    auto reader = openInput(config);
    const VolumeHeader& header = reader->header();
    auto progress = makeProgressSink(global);
    progress->begin("ingest", header.dims.nz);
    if (formatFromPath(*output) == VolumeFormat::kVdb) {
      // Through LabelVolume so the sparse grid is built slice by slice and pruned.
      LabelVolume volume(header);
      std::vector<int32_t> labels(header.dims.sliceVoxels());
      std::vector<float> grey(header.hasOptical ? header.dims.sliceVoxels() : 0);
      for (int64_t z = 0; z < header.dims.nz; ++z) {
        reader->readLabels(z, labels);
        volume.setLabelSlice(z, labels);
        if (header.hasOptical) {
          reader->readOptical(z, grey);
          volume.setOpticalSlice(z, grey);
        }
        if ((z + 1) % 8 == 0) volume.prune();
        progress->update(z + 1);
      }
      volume.prune();
      volume.saveVdb(*output);
      const LabelVolumeStats stats = volume.stats();
      spdlog::debug("vdb: {} leaves, {} tiles, {}", stats.leafNodes, stats.tiles, formatBytes(stats.memoryBytes));
    } else {
      auto writer = openVolumeWriter(*output, header);
      copyVolume(*reader, *writer);
      writer->commit();
    }
    progress->end();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    spdlog::info("ingest: {} -> {} ({}x{}x{}, {} known slices) in {:.2f} s, peak memory {}", reader->source(),
                 *output, header.dims.nx, header.dims.ny, header.dims.nz, header.knownSlices.size(), seconds,
                 formatBytes(peakResidentBytes()));
  });
}

GRAINMESH_REGISTER_COMMAND(10, setup);

}  // namespace
}  // namespace grainmesh::cli
