// grainmesh verify VOLUME MESH.ply [--json REPORT.json] [--reference REF.ply]
// [--max-list N]: the exact separation and mesh check; exit code 6 on failure.
#include <fmt/format.h>

#include <iostream>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"
#include "grainmesh/io/mesh_io.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/verify/verify_mesh.hpp"

namespace grainmesh::cli {
namespace {

struct VerifyArguments {
  std::string volume;
  std::string mesh;
  std::string json;
  std::string reference;
  std::string dataset = "/labels";
  size_t maxList = 20;
  double cellVoxels = 1.0;
};

void run(const VerifyArguments& arguments, GlobalOptions& global) {
  if (!arguments.json.empty()) {
    std::vector<std::filesystem::path> inputs{arguments.volume, arguments.mesh};
    if (!arguments.reference.empty()) inputs.emplace_back(arguments.reference);
    checkOutputPath("--json", arguments.json, inputs);
  }
  const VolumeReadOptions readOptions = labelsOnlyReadOptions(arguments.volume, arguments.dataset);
  auto reader = openVolumeReader(arguments.volume, readOptions);
  const SurfaceMesh mesh = readSurfaceMesh(arguments.mesh);
  SurfaceMesh reference;
  VerifyOptions options;
  options.maxListed = arguments.maxList;
  options.gridCellVoxels = arguments.cellVoxels;
  if (!arguments.reference.empty()) {
    reference = readSurfaceMesh(arguments.reference);
    options.reference = &reference;
  }
  auto progress = makeProgressSink(global);
  const VerifyReport report = verifyMesh(*reader, mesh, options, *progress);
  // The summary first: a report that cannot be saved must not hide a FAIL.
  std::cout << fmt::format("file:           {}\n", arguments.mesh) << formatVerifySummary(report) << std::flush;
  if (!report.passed()) global.exitCode = static_cast<int>(ExitCode::kVerifyFailed);
  if (!arguments.json.empty()) writeVerifyReportJson(arguments.json, report);
}

void setup(CLI::App& app, GlobalOptions& global) {
  auto* command = app.add_subcommand(
      "verify", "Check exactly that a boundary mesh separates the voxels of a label volume (exit 6 on failure)");
  auto arguments = std::make_shared<VerifyArguments>();
  command->add_option("volume", arguments->volume, "Label volume (.h5, .dream3d, .vdb)")->required();
  command->add_option("mesh", arguments->mesh, "Boundary mesh (.ply, .drc, .dream3d)")->required();
  command->add_option("--json", arguments->json, "Write the full report as JSON here");
  command->add_option("--reference", arguments->reference, "Reference mesh for the Hausdorff distance (.ply, .drc, .dream3d)");
  command->add_option("--max-list", arguments->maxList, "List at most N violations of each kind")
      ->check(nonNegativeNumber());
  command->add_option("--cell-voxels", arguments->cellVoxels, "Acceleration grid cell size in voxels (tuning)")
      ->check(positiveNumber());
  command->add_option("--dataset", arguments->dataset, "HDF5 labels dataset (or DREAM.3D FeatureIds path)");
  command->callback([arguments, &global] { run(*arguments, global); });
}

GRAINMESH_REGISTER_COMMAND(60, setup);

}  // namespace
}  // namespace grainmesh::cli
