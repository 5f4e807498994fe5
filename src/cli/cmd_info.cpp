// grainmesh info FILE: dimensions, spacing, labels, known slices and a memory estimate.
#include <fmt/format.h>

#include <iostream>

#include "cli/cli.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/pipeline/input.hpp"
#include "grainmesh/util/memory.hpp"

namespace grainmesh::cli {
namespace {

std::string sliceRanges(const std::vector<int32_t>& slices) {
  std::string text;
  for (size_t i = 0; i < slices.size();) {
    size_t j = i;
    while (j + 1 < slices.size() && slices[j + 1] == slices[j] + 1) ++j;
    if (!text.empty()) text += ",";
    text += j == i ? std::to_string(slices[i]) : fmt::format("{}-{}", slices[i], slices[j]);
    i = j + 1;
  }
  return text.empty() ? "none" : text;
}

void setup(CLI::App& app, GlobalOptions&) {
  auto* command = app.add_subcommand("info", "Describe a label volume (dimensions, spacing, labels, memory)");
  auto path = std::make_shared<std::string>();
  auto dataset = std::make_shared<std::string>();
  auto options = std::make_shared<ConfigOptions>();
  command->add_option("file", *path, "Label volume (.h5, .dream3d, .vdb), or a folder / glob of TIFF label slices")
      ->required();
  command->add_option("--dataset", *dataset, "HDF5 labels dataset (or DREAM.3D FeatureIds path)");
  addConfigOptions(*command, *options);
  command->callback([path, dataset, options] {
    // Through the run's input reader, so TIFF stacks and their [input]
    // settings (--config, --set) are described as a run would read them.
    Config config = resolveConfig(*options);
    config.set("input.path=" + tomlBasicString(*path));
    if (!dataset->empty()) {
      (void)labelsOnlyReadOptions(*path, *dataset);  // refuses --dataset for a VDB volume
      const bool dream3d = formatFromPath(*path) == VolumeFormat::kDream3d;
      config.set(std::string(dream3d ? "input.dream3d_feature_ids=" : "input.labels_dataset=") +
                 tomlBasicString(*dataset));
    }
    auto reader = openInput(config);
    const VolumeHeader& header = reader->header();
    const LabelSummary summary = summarizeLabels(*reader);
    const int64_t voxels = header.dims.voxels();
    // Dense labels (+ grey) of one copy, plus the interpolation's working copy;
    // later stages stream, so this is the in-memory peak of the simple path.
    const int64_t denseBytes = voxels * (4 + (header.hasOptical ? 4 : 0));
    const std::string labels = summary.distinctLabels == 0
                                   ? std::string("none (every voxel is void)")
                                   : fmt::format("{} regions, range {}..{}", summary.distinctLabels, summary.minLabel,
                                                 summary.maxLabel);
    std::cout << fmt::format("file:          {}\n", reader->source())
              << fmt::format("dimensions:    {} x {} x {} (x, y, z), {} voxels\n", header.dims.nx,
                             header.dims.ny, header.dims.nz, voxels)
              << fmt::format("spacing:       {} {} {} (x, y, z)\n", header.spacing[0], header.spacing[1],
                             header.spacing[2])
              << fmt::format("origin:        {} {} {}\n", header.origin[0], header.origin[1], header.origin[2])
              << fmt::format("labels:        {}\n", labels) << fmt::format("void voxels:   {}\n", summary.voidVoxels)
              << fmt::format("known slices:  {} of {} ({})\n", header.knownSlices.size(), header.dims.nz,
                             sliceRanges(header.knownSlices))
              << fmt::format("optical:       {}\n", header.hasOptical ? "yes" : "no")
              << fmt::format("memory (est.): {} dense volume, {} for an in-memory run\n", formatBytes(denseBytes),
                             formatBytes(denseBytes * 3));
  });
}

GRAINMESH_REGISTER_COMMAND(20, setup);

}  // namespace
}  // namespace grainmesh::cli
