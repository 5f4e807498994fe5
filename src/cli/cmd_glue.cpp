// grainmesh glue FOLDER -o GLUED.ply [--ascii]: the glue stage alone on the
// stored facets of a run (e.g. one stopped with --stop-after facets), for a
// look at the per-facet result or a whole-surface simplification by hand.
#include <spdlog/spdlog.h>

#include "cli/cli.hpp"
#include "grainmesh/io/mesh_io.hpp"
#include "grainmesh/pipeline/run.hpp"

namespace grainmesh::cli {
namespace {

struct GlueArguments {
  std::string folder;
  std::string output;
  bool ascii = false;
};

void run(const GlueArguments& arguments) {
  checkSurfaceMeshExtension(arguments.output, "-o");
  checkOutputPath("-o", arguments.output);
  GlueStats stats;
  const SurfaceMesh surface = glueRunFacets(arguments.folder, &stats);
  writeSurfaceMesh(arguments.output, surface, {.ascii = arguments.ascii});
  spdlog::info("glued {} facets: {} triangles, {} vertices ({} shared) in {:.2f} s; wrote {}", stats.facets,
               stats.triangles, stats.vertices, stats.sharedVertices, stats.seconds, arguments.output);
}

void setup(CLI::App& app, GlobalOptions& /*global*/) {
  auto* command = app.add_subcommand(
      "glue", "Glue the stored facets of a run (after `run --stop-after facets`) into one surface, in memory");
  auto arguments = std::make_shared<GlueArguments>();
  command->add_option("folder", arguments->folder, "Output folder of a `grainmesh run` (or its work/ folder)")
      ->required();
  command->add_option("-o,--output", arguments->output, "Glued surface (.ply, .drc or .dream3d, by extension)")->required();
  command->add_flag("--ascii", arguments->ascii, "Write ascii PLY instead of binary_little_endian");
  command->callback([arguments] { run(*arguments); });
}

}  // namespace

GRAINMESH_REGISTER_COMMAND(52, setup);

}  // namespace grainmesh::cli
