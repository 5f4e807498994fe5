// grainmesh run: the whole pipeline from a configuration, its outputs, the
// memory budget check, interruption and resuming.
#include "grainmesh/pipeline/run.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "grainmesh/io/draco_mesh.hpp"
#include "grainmesh/io/dream3d_mesh.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/pipeline/cluster.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

namespace fs = std::filesystem;
using testing::runCli;
using testing::ScratchDir;

using testing::readBytes;
using testing::readJson;

class RunCli : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto synth = runCli("-q synth voronoi --size 28x24x13 --grains 14 --keep-every 4 --seed 5 -o " +
                              (scratch / "in.h5").string());
    ASSERT_EQ(synth.exitCode, 0) << synth.output;
  }
  // Writes a config for output folder `name` and returns its path.
  fs::path config(const std::string& name, const std::string& extra = "") {
    const fs::path path = scratch / (name + ".toml");
    std::ofstream(path) << "version = 1\n[input]\npath = \"" << (scratch / "in.sparse.h5").string()
                        << "\"\n[output]\nfolder = \"" << (scratch / name).string()
                        << "\"\n[simplify]\nchunk_layers = 3\n"
                        << extra;
    return path;
  }
  ScratchDir scratch;
};

TEST_F(RunCli, WholePipelineWritesVerifiedOutputsThatRoundTrip) {
  const auto result = runCli("run " + config("out").string());
  ASSERT_EQ(result.exitCode, 0) << result.output;
  const fs::path out = scratch / "out";
  const nlohmann::json report = readJson(out / "report.json");
  const int64_t midpoint = report["midpoint_triangles"], output = report["output_triangles"];
  EXPECT_GT(midpoint, 10000);
  EXPECT_LT(output * 5, midpoint);  // simplified well below the midpoint surface
  EXPECT_TRUE(report["stages"]["verify"]["passed"].get<bool>());
  EXPECT_EQ(report["stages"]["verify"]["violations"], 0);
  EXPECT_EQ(report["stages"]["verify"]["intersecting_pairs"], 0);
  for (const char* stage : {"interpolate", "facet_index", "facets", "glue", "simplify", "outputs", "verify"}) {
    EXPECT_TRUE(report["stages"].contains(stage)) << stage;
    EXPECT_GE(report["stages"][stage]["seconds"].get<double>(), 0.0) << stage;
  }
  const SurfaceMesh ply = readPlyMesh(out / "surface.ply");
  EXPECT_EQ(static_cast<int64_t>(ply.triangles.size()), output);
  const SurfaceMesh draco = readDracoMesh(out / "surface.drc");
  EXPECT_EQ(draco.triangles.size(), ply.triangles.size());
  std::multiset<std::array<int32_t, 2>> plyLabels(ply.triangleLabels.begin(), ply.triangleLabels.end());
  std::multiset<std::array<int32_t, 2>> dracoLabels(draco.triangleLabels.begin(), draco.triangleLabels.end());
  EXPECT_EQ(plyLabels, dracoLabels);
  const SurfaceMesh dream3d = readDream3dSurfaceMesh(out / "surface.dream3d");
  EXPECT_EQ(dream3d.triangles, ply.triangles);
  EXPECT_EQ(dream3d.triangleLabels, ply.triangleLabels);
  EXPECT_TRUE(fs::exists(out / "surface.xdmf"));
  EXPECT_TRUE(fs::exists(out / "interpolated.h5"));
  EXPECT_TRUE(fs::exists(out / "config.toml"));
  EXPECT_TRUE(fs::exists(out / "run.log"));
  EXPECT_TRUE(fs::exists(out / "verify.json"));
}

// Every output holds the positions of one Draco grid (by default the fewest
// bits giving 1/1024 voxel), so the quantised surface.drc decodes to exactly
// the PLY's vertices and separates the voxels as it does; 0 bits keeps float32.
TEST_F(RunCli, DracoGridKeepsTheCompressedFileExact) {
  auto positionSet = [](const SurfaceMesh& mesh) { return std::set<Vec3>(mesh.vertices.begin(), mesh.vertices.end()); };
  const auto automatic = runCli("run " + config("grid").string());
  ASSERT_EQ(automatic.exitCode, 0) << automatic.output;
  const nlohmann::json grid = readJson(scratch / "grid" / "report.json")["positions"];
  ASSERT_EQ(grid["grid"], "draco") << grid;
  EXPECT_EQ(grid["bits"], 15);        // 30 padded voxels at 1/1024 voxel: 30720 steps
  EXPECT_EQ(grid["step"], 1.0 / 1024);  // spacing 1
  const SurfaceMesh ply = readPlyMesh(scratch / "grid" / "surface.ply");
  for (const Vec3& p : ply.vertices) {
    for (int k = 0; k < 3; ++k) {
      const double steps = (p[k] - grid["origin"][k].get<double>()) / grid["step"].get<double>();
      ASSERT_EQ(steps, std::round(steps)) << p[k];
    }
  }
  EXPECT_EQ(positionSet(readDracoMesh(scratch / "grid" / "surface.drc")), positionSet(ply));
  const auto verified = runCli("verify " + (scratch / "grid" / "work" / "volume.h5").string() + " " +
                               (scratch / "grid" / "surface.drc").string());
  EXPECT_EQ(verified.exitCode, 0) << verified.output;

  const auto none = runCli("-q run " + config("float").string() + " --set output.draco_quantization_bits=0");
  ASSERT_EQ(none.exitCode, 0) << none.output;
  EXPECT_EQ(readJson(scratch / "float" / "report.json")["positions"]["grid"], "float32");
  EXPECT_EQ(positionSet(readDracoMesh(scratch / "float" / "surface.drc")),
            positionSet(readPlyMesh(scratch / "float" / "surface.ply")));
  EXPECT_LT(fs::file_size(scratch / "grid" / "surface.drc"), fs::file_size(scratch / "float" / "surface.drc"));

  // Too coarse to keep the midpoint surface intact: refused before any work,
  // with the bits that would do.
  const auto coarse = runCli("run " + config("coarse").string() + " --set output.draco_quantization_bits=8");
  EXPECT_EQ(coarse.exitCode, 2) << coarse.output;
  EXPECT_NE(coarse.output.find("at least 13 bits"), std::string::npos) << coarse.output;
  EXPECT_FALSE(fs::exists(scratch / "coarse" / "work" / "volume.h5"));
  const auto bad = runCli("run " + config("bad").string() + " --set output.draco_quantization_bits=25");
  EXPECT_EQ(bad.exitCode, 2) << bad.output;
  EXPECT_NE(bad.output.find("draco_quantization_bits"), std::string::npos) << bad.output;
}

TEST_F(RunCli, PerFacetAndInMemorySimplificationAgreeWithinFivePercent) {
  // 40 grains rather than the fixture's 14: on 14 grains the two counts
  // differ by up to 7.5% from seed to seed, on 40 by at most 2.3% (5 seeds).
  const auto synth = runCli("-q synth voronoi --size 40x36x17 --grains 40 --keep-every 4 --seed 5 -o " +
                            (scratch / "in.h5").string());
  ASSERT_EQ(synth.exitCode, 0) << synth.output;
  ASSERT_EQ(runCli("-q run " + config("facets").string()).exitCode, 0);
  const auto whole = runCli("-q run " + config("whole", "per_facet = false\n").string());
  ASSERT_EQ(whole.exitCode, 0) << whole.output;
  const double perFacet = readJson(scratch / "facets" / "report.json")["output_triangles"];
  const double inMemory = readJson(scratch / "whole" / "report.json")["output_triangles"];
  EXPECT_NEAR(perFacet / inMemory, 1.0, 0.05) << perFacet << " vs " << inMemory;
  EXPECT_TRUE(readJson(scratch / "whole" / "report.json")["stages"]["verify"]["passed"].get<bool>());
}

// Spacings such as 0.3 or 0.11 round differently in a piece of the volume
// than in the whole: the per-facet and block stages once judged triangles
// against voxel centres an ulp off and left voxels on the wrong side (the
// ferrite EBSD sections, spacing 0.4 x 0.4 x 0.12, failed verification).
TEST_F(RunCli, AnisotropicSpacingRunsVerifyPerFacetTiledAndByBlocks) {
  const auto synth = runCli("-q synth voronoi --size 28x24x13 --grains 30 --keep-every 4 --seed 5 --spacing "
                            "0.3,0.7,0.11 -o " + (scratch / "in.h5").string());
  ASSERT_EQ(synth.exitCode, 0) << synth.output;
  for (const auto& [name, extra] : std::vector<std::pair<std::string, std::string>>{
           {"spaced", ""}, {"spaced_blocks", "block_voxels = 8\n"}, {"spaced_tiled", "facet_tile_voxels = 6\n"}}) {
    const auto result = runCli("-q run " + config(name, extra).string() +
                               (extra.empty() ? " --set output.glued_ply=true" : ""));
    ASSERT_EQ(result.exitCode, 0) << name << ": " << result.output;
    const nlohmann::json report = readJson(scratch / name / "report.json");
    EXPECT_EQ(report["stages"]["verify"]["violations"], 0) << name;
    EXPECT_EQ(report["stages"]["verify"]["intersecting_pairs"], 0) << name;
    // A facet's result depends on the facet alone, not on the crop of the
    // volume it was simplified in (its order was once keyed on the crop's
    // rounded origin).
    if (name == "spaced_tiled") {
      EXPECT_EQ(readBytes(scratch / name / "surface.ply"), readBytes(scratch / "spaced" / "surface.ply"));
    }
    // The glued per-facet surface, before the whole-surface pass, too (the
    // block path never holds it whole, so it writes none).
    if (!extra.empty()) continue;
    const auto glued = runCli("verify " + (scratch / name / "interpolated.h5").string() + " " +
                              (scratch / name / "glued.ply").string());
    EXPECT_EQ(glued.exitCode, 0) << name << ": " << glued.output;
  }
}

// The case that found it: the real ferrite EBSD sections (spacing 0.4 x 0.4 x
// 0.12), every 5th slice kept and interpolated, through the whole run.
TEST_F(RunCli, FerriteSectionsRunVerifies) {
  const auto path = testing::sharedDataFile("ferrite_ebsd.h5");
  if (path.empty()) GTEST_SKIP() << "shared data folder absent";
  const fs::path interpolated = scratch / "ferrite.i.h5";
  const auto interpolate = runCli("-q interpolate " + path.string() + " -o " + interpolated.string() +
                                  " --keep-every 5 --optical gradient");
  ASSERT_EQ(interpolate.exitCode, 0) << interpolate.output;
  const fs::path configPath = scratch / "ferrite.toml";
  std::ofstream(configPath) << "version = 1\n[input]\npath = \"" << interpolated.string() << "\"\n[output]\nfolder = \""
                            << (scratch / "ferrite").string() << "\"\n";
  const auto result = runCli("-q run " + configPath.string());
  ASSERT_EQ(result.exitCode, 0) << result.output;
  const nlohmann::json report = readJson(scratch / "ferrite" / "report.json");
  EXPECT_EQ(report["stages"]["verify"]["violations"], 0);
  EXPECT_EQ(report["stages"]["verify"]["intersecting_pairs"], 0);
  EXPECT_LT(report["output_triangles"].get<int64_t>() * 10, report["midpoint_triangles"].get<int64_t>());
  // Every delivered file separates the voxels, not only the double PLY: the
  // float32 DREAM.3D and Draco copies left 16 and 30 voxels on the wrong side
  // before the simplifier kept its positions in float32.
  for (const char* file : {"surface.ply", "surface.dream3d", "surface.drc"}) {
    const auto verified =
        runCli("verify " + (scratch / "ferrite" / "work" / "volume.h5").string() + " " + (scratch / "ferrite" / file).string());
    EXPECT_EQ(verified.exitCode, 0) << file << ": " << verified.output;
  }
}

// The glue stage alone on a stopped run's stored facets gives the run's own
// glued surface; it refuses folders whose facet stage is not finished.
TEST_F(RunCli, GlueCommandGluesAStoppedRunsFacetsAsTheRunDoes) {
  ASSERT_EQ(runCli("-q run " + config("full").string() + " --set output.glued_ply=true").exitCode, 0);
  ASSERT_EQ(runCli("-q run " + config("stopped").string() + " --stop-after facets").exitCode, 0);
  const fs::path glued = scratch / "glued.ply";
  const auto glue = runCli("-q glue " + (scratch / "stopped").string() + " -o " + glued.string());
  ASSERT_EQ(glue.exitCode, 0) << glue.output;
  EXPECT_EQ(readBytes(glued), readBytes(scratch / "full" / "glued.ply"));
  const SurfaceMesh mesh = readPlyMesh(glued);
  EXPECT_GT(mesh.triangles.size(), 1000u);
  const auto verify = runCli("verify " + (scratch / "stopped" / "work" / "volume.h5").string() + " " + glued.string());
  EXPECT_EQ(verify.exitCode, 0) << verify.output;
  // The work folder itself works too.
  const auto fromWork = runCli("-q glue " + (scratch / "stopped" / "work").string() + " -o " +
                               (scratch / "glued2.ply").string());
  ASSERT_EQ(fromWork.exitCode, 0) << fromWork.output;
  EXPECT_EQ(readBytes(scratch / "glued2.ply"), readBytes(glued));

  ASSERT_EQ(runCli("-q run " + config("volume_only").string() + " --stop-after volume").exitCode, 0);
  const auto early = runCli("glue " + (scratch / "volume_only").string() + " -o " + (scratch / "x.ply").string());
  EXPECT_EQ(early.exitCode, 3);
  EXPECT_NE(early.output.find("facet stage is not finished"), std::string::npos) << early.output;
  EXPECT_FALSE(fs::exists(scratch / "x.ply"));
  const auto none = runCli("glue " + scratch.path().string() + " -o " + (scratch / "x.ply").string());
  EXPECT_EQ(none.exitCode, 3);
  EXPECT_NE(none.output.find("no work manifest"), std::string::npos) << none.output;
}

TEST_F(RunCli, TiledFacetStageGivesTheWholeSliceOutputsByteForByte) {
  ASSERT_EQ(runCli("-q run " + config("whole").string()).exitCode, 0);
  const auto tiled = runCli("-q run " + config("tiled", "facet_tile_voxels = 8\n").string());
  ASSERT_EQ(tiled.exitCode, 0) << tiled.output;
  const nlohmann::json wholeReport = readJson(scratch / "whole" / "report.json");
  const nlohmann::json tiledReport = readJson(scratch / "tiled" / "report.json");
  EXPECT_EQ(wholeReport["stages"]["facets"]["tiles"], 1);
  // 14 grains: 7 of the 16 tiles of 8 cubes hold a facet's lowest corner.
  EXPECT_GE(tiledReport["stages"]["facets"]["tiles"].get<int64_t>(), 4);
  EXPECT_EQ(tiledReport["stages"]["facet_index"]["facet_tile_voxels"], 8);
  EXPECT_LT(tiledReport["stages"]["facets"]["max_open_triangles"].get<int64_t>(),
            wholeReport["stages"]["facets"]["max_open_triangles"].get<int64_t>());
  for (const char* file : {"surface.ply", "surface.drc"}) {
    EXPECT_EQ(readBytes(scratch / "whole" / file), readBytes(scratch / "tiled" / file)) << file;
  }
  // HDF5 files carry their own metadata: the mesh itself is compared.
  const SurfaceMesh wholeMesh = readDream3dSurfaceMesh(scratch / "whole" / "surface.dream3d");
  const SurfaceMesh tiledMesh = readDream3dSurfaceMesh(scratch / "tiled" / "surface.dream3d");
  EXPECT_EQ(wholeMesh.triangles, tiledMesh.triangles);
  EXPECT_EQ(wholeMesh.vertices, tiledMesh.vertices);
}

// Every output file of two runs is the same bytes (the HDF5 files carry no
// object times); report.json and verify.json hold timings, so not those.
void expectSameOutputs(const fs::path& out, const fs::path& reference) {
  for (const char* file : {"surface.ply", "surface.drc", "surface.dream3d", "surface.xdmf", "interpolated.h5"}) {
    EXPECT_EQ(readBytes(out / file), readBytes(reference / file)) << file;
  }
}

TEST_F(RunCli, ASecondRunOnAFolderInUseStopsWithoutTouchingIt) {
  ASSERT_EQ(runCli("-q run " + config("reference").string()).exitCode, 0);
  const fs::path busy = config("busy");
  testing::CommandResult second, share;
  std::string manifestWhilePaused;
  ASSERT_EQ(testing::runThenKillNine(busy, 2, scratch / "paused", "",
                                     [&] {
                                       manifestWhilePaused = readBytes(scratch / "busy" / "work" / "manifest.json");
                                       second = runCli("run " + busy.string());
                                       share = runCli("run " + busy.string() + " --share 1/2");
                                     }),
            "");
  EXPECT_EQ(second.exitCode, 4) << second.output;
  EXPECT_NE(second.output.find((scratch / "busy").string() + " is in use by another grainmesh run (pid "),
            std::string::npos)
      << second.output;
  EXPECT_EQ(share.exitCode, 4) << share.output;
  // The paused run's work folder was neither cleared nor written.
  EXPECT_FALSE(manifestWhilePaused.empty());
  EXPECT_EQ(readBytes(scratch / "busy" / "work" / "manifest.json"), manifestWhilePaused);
  // kill -9 released the folder: --resume finishes the first run's work.
  const auto resumed = runCli("run " + busy.string() + " --resume");
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  EXPECT_GT(readJson(scratch / "busy" / "report.json")["stages"]["facets"]["facets_from_store"].get<int64_t>(), 0);
  EXPECT_EQ(readBytes(scratch / "busy" / "surface.ply"), readBytes(scratch / "reference" / "surface.ply"));
}

TEST_F(RunCli, KillNineInTheFacetStageThenResumeGivesIdenticalOutputs) {
  ASSERT_EQ(runCli("-q run " + config("reference").string()).exitCode, 0);
  const fs::path crashed = config("crashed");
  // The run pauses after two facet batches (unit boundaries 1 and 2 are the
  // volume and the first batch), writes its pid into the marker and is killed.
  ASSERT_EQ(testing::runThenKillNine(crashed, 2, scratch / "paused"), "");
  EXPECT_FALSE(fs::exists(scratch / "crashed" / "surface.ply"));
  const auto resumed = runCli("run " + crashed.string() + " --resume");
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  const nlohmann::json report = readJson(scratch / "crashed" / "report.json");
  EXPECT_GT(report["stages"]["facets"]["facets_from_store"].get<int64_t>(), 0);
  // The triangle totals count the facets stored before the crash too.
  const nlohmann::json reference = readJson(scratch / "reference" / "report.json");
  EXPECT_EQ(report["midpoint_triangles"], reference["midpoint_triangles"]);
  for (const char* key : {"midpoint_triangles", "hook_triangles", "output_triangles"}) {
    EXPECT_EQ(report["stages"]["facets"][key], reference["stages"]["facets"][key]) << key;
  }
  expectSameOutputs(scratch / "crashed", scratch / "reference");
}

TEST_F(RunCli, JobArraySharesThenResumeGiveTheSingleProcessOutputs) {
  ASSERT_EQ(runCli("-q run " + config("reference").string()).exitCode, 0);
  const fs::path path = config("array");
  const auto early = runCli("run " + path.string() + " --share 0/2");
  EXPECT_EQ(early.exitCode, 2) << early.output;  // the volume stage must come first
  EXPECT_NE(early.output.find("--stop-after volume"), std::string::npos) << early.output;
  const auto volume = runCli("run " + path.string() + " --stop-after volume");
  ASSERT_EQ(volume.exitCode, 0) << volume.output;
  EXPECT_FALSE(fs::exists(scratch / "array" / "surface.ply"));
  for (const char* share : {"0/2", "1/2"}) {
    const auto ran = runCli("run " + path.string() + " --share " + share);
    ASSERT_EQ(ran.exitCode, 0) << ran.output;
  }
  int unitFiles = 0;
  for (const auto& entry : fs::directory_iterator(scratch / "array" / "work" / "units")) {
    unitFiles += entry.path().filename().string().starts_with("facets-");
  }
  EXPECT_GE(unitFiles, 3);
  EXPECT_EQ(runCli("run " + path.string() + " --share 2/2").exitCode, 2);
  const auto glued = runCli("run " + path.string() + " --resume");
  ASSERT_EQ(glued.exitCode, 0) << glued.output;
  const nlohmann::json report = readJson(scratch / "array" / "report.json");
  EXPECT_EQ(report["stages"]["facets"]["units_imported"].get<int>(), unitFiles);
  EXPECT_EQ(report["stages"]["facets"]["batches"].get<int>(), 0);  // nothing left for the sweep
  expectSameOutputs(scratch / "array", scratch / "reference");
}

// mpirun as the CI machine has it (root, 2 cores, 3 ranks).
std::string mpirun(int ranks) {
  std::string command = "mpirun --allow-run-as-root --oversubscribe -np " + std::to_string(ranks);
#ifdef GRAINMESH_SANITIZED
  // Open MPI leaks at exit from components LSan cannot name (no suppression
  // can match them): leak checks stay on for every single-process test.
  command += " -x ASAN_OPTIONS=detect_leaks=0";
#endif
  return command;
}

bool mpiAvailable() { return clusterSupportBuilt() && std::system("command -v mpirun >/dev/null 2>&1") == 0; }

TEST_F(RunCli, MpiThreeRanksGiveTheSingleProcessOutputs) {
  if (!mpiAvailable()) GTEST_SKIP() << "built without MPI or no mpirun";
  ASSERT_EQ(runCli("-q run " + config("reference").string()).exitCode, 0);
  const auto ranks = runCli("-q --no-progress run " + config("mpi").string(), mpirun(3));
  ASSERT_EQ(ranks.exitCode, 0) << ranks.output;
  const nlohmann::json report = readJson(scratch / "mpi" / "report.json");
  const nlohmann::json& facets = report["stages"]["facets"];
  EXPECT_EQ(facets["ranks"].get<int>(), 3);
  EXPECT_EQ(facets["units_run"].get<int>(), facets["units"].get<int>());
  const std::vector<int> unitRanks = facets["unit_ranks"];
  EXPECT_GE(std::set<int>(unitRanks.begin(), unitRanks.end()).size(), 2u) << facets.dump();
  EXPECT_TRUE(report["stages"]["verify"]["passed"].get<bool>());
  for (const auto& entry : fs::directory_iterator(scratch / "mpi" / "work" / "units")) {
    EXPECT_FALSE(entry.path().filename().string().starts_with("facets-")) << entry.path();  // imported, removed
  }
  EXPECT_GT(facets["units"].get<int>(), 9);  // finer than the facet stage's chunks
  expectSameOutputs(scratch / "mpi", scratch / "reference");
}

TEST_F(RunCli, MpiMaxTimeStopsWithExitFiveAndResumeGivesTheSingleProcessOutputs) {
  if (!mpiAvailable()) GTEST_SKIP() << "built without MPI or no mpirun";
  ASSERT_EQ(runCli("-q run " + config("reference").string()).exitCode, 0);
  // Every rank stops at its first unit boundary: rank 0 hands out nothing
  // more, waits for the units the others hold, and the job ends with 5.
  const fs::path path = config("stopped");
  const auto stopped = runCli("-q --no-progress run " + path.string() + " --max-time 0.000001", mpirun(2));
  EXPECT_EQ(stopped.exitCode, 5) << stopped.output;
  EXPECT_FALSE(fs::exists(scratch / "stopped" / "surface.ply"));
  const auto resumed = runCli("-q --no-progress run " + path.string() + " --resume", mpirun(2));
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  expectSameOutputs(scratch / "stopped", scratch / "reference");
}

TEST_F(RunCli, MpiRankKilledMidRunThenResumeGivesTheSingleProcessOutputs) {
  if (!mpiAvailable()) GTEST_SKIP() << "built without MPI or no mpirun";
  ASSERT_EQ(runCli("-q run " + config("reference").string() + " --set simplify.chunk_layers=1").exitCode, 0);
  const fs::path crashed = config("killed");
  const fs::path marker = scratch / "paused", finished = scratch / "mpirun.rc";
  // Rank 1 pauses after three facet units and writes its pid; kill -9 it:
  // mpirun then ends the job. (Counting the interpolation's gap units too, a
  // slow start could pause it before the facet stage, which then never came.)
  const std::string background = "(" + mpirun(3) + " " + GRAINMESH_CLI + " -q --no-progress run " + crashed.string() +
                                 " --set simplify.chunk_layers=1 --debug-pause-after-batches 3 --debug-pause-stage facets --debug-pause-rank 1"
                                 " --debug-pause-marker " +
                                 marker.string() + " >/dev/null 2>&1; echo $? > " + finished.string() + ") >/dev/null 2>&1 &";
  ASSERT_EQ(std::system(background.c_str()), 0);
  // Should an assertion below fail, the paused rank must not outlive the test
  // (it would hold ctest's output pipe open until the timeout).
  struct KillPausedRank {
    fs::path marker, finished;
    ~KillPausedRank() {
      if (fs::exists(marker) && !fs::exists(finished)) {
        [[maybe_unused]] const int rc = std::system(("kill -9 $(cat " + marker.string() + ") 2>/dev/null").c_str());
      }
    }
  } killPausedRank{marker, finished};
  for (int i = 0; i < 900 && !fs::exists(marker); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(fs::exists(marker));
  // The other ranks go on with the facet units meanwhile (rank 0 then waits
  // for rank 1): kill once some are finished.
  auto facetUnitFiles = [&] {
    int files = 0;
    std::error_code error;
    for (const auto& entry : fs::directory_iterator(scratch / "killed" / "work" / "units", error)) {
      files += entry.path().filename().string().starts_with("facets-");
    }
    return files;
  };
  for (int i = 0; i < 600 && facetUnitFiles() < 2; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_GE(facetUnitFiles(), 2);
  ASSERT_EQ(std::system(("kill -9 $(cat " + marker.string() + ")").c_str()), 0);
  for (int i = 0; i < 600 && !fs::exists(finished); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(fs::exists(finished));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_NE(readBytes(finished), "0\n");  // the job failed
  EXPECT_FALSE(fs::exists(scratch / "killed" / "surface.ply"));
  const auto resumed =
      runCli("-q --no-progress run " + crashed.string() + " --set simplify.chunk_layers=1 --resume", mpirun(3));
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  const nlohmann::json facets = readJson(scratch / "killed" / "report.json")["stages"]["facets"];
  EXPECT_GT(facets["units_from_earlier_runs"].get<int>(), 0) << facets.dump();  // finished units kept
  expectSameOutputs(scratch / "killed", scratch / "reference");
}

TEST_F(RunCli, MaxTimeInterruptsWithExitFiveAndResumeFinishes) {
  const fs::path path = config("timed");
  const auto stopped = runCli("run " + path.string() + " --max-time 0.000001");
  EXPECT_EQ(stopped.exitCode, 5) << stopped.output;
  EXPECT_NE(stopped.output.find("--resume"), std::string::npos) << stopped.output;
  EXPECT_FALSE(fs::exists(scratch / "timed" / "surface.ply"));
  const auto resumed = runCli("-q run " + path.string() + " --resume");
  EXPECT_EQ(resumed.exitCode, 0) << resumed.output;
  EXPECT_TRUE(fs::exists(scratch / "timed" / "surface.ply"));
}

TEST_F(RunCli, ResumeWithAnotherConfigurationIsRefused) {
  const fs::path path = config("changed");
  ASSERT_EQ(runCli("run " + path.string() + " --max-time 0.000001").exitCode, 5);
  const auto resumed = runCli("run " + path.string() + " --resume --set interpolate.seed=9");
  EXPECT_EQ(resumed.exitCode, 2) << resumed.output;
  EXPECT_NE(resumed.output.find("another configuration"), std::string::npos) << resumed.output;
}

// A signal during the whole-surface simplification (no unit boundary for
// its whole length) stops the run there: it was ignored until the run ended.
TEST_F(RunCli, SignalDuringTheWholeSurfaceSimplificationStopsThenResumeGivesTheSameOutputs) {
  ASSERT_EQ(runCli("-q run " + config("reference").string()).exitCode, 0);
  const fs::path path = config("signalled");
  const auto stopped = runCli("run " + path.string() + " --debug-stop-in-simplification");
  EXPECT_EQ(stopped.exitCode, 5) << stopped.output;
  EXPECT_NE(stopped.output.find("stopped by a signal during the surface simplification"), std::string::npos)
      << stopped.output;
  EXPECT_FALSE(fs::exists(scratch / "signalled" / "surface.ply"));
  const nlohmann::json manifest = readJson(scratch / "signalled" / "work" / "manifest.json");
  EXPECT_TRUE(manifest["units"].contains("facets"));  // the units before the pass are kept
  const auto resumed = runCli("run " + path.string() + " --resume");
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  expectSameOutputs(scratch / "signalled", scratch / "reference");
}

TEST_F(RunCli, ResumeWithADamagedManifestIsAnInputError) {
  const fs::path path = config("damaged");
  ASSERT_EQ(runCli("run " + path.string() + " --max-time 0.000001").exitCode, 5);
  const fs::path manifest = scratch / "damaged" / "work" / "manifest.json";
  ASSERT_TRUE(fs::exists(manifest));
  for (const char* text : {"{\"units\": ", "[1, 2]", "{\"fingerprint\": \"x\", \"units\": 3}"}) {
    std::ofstream(manifest) << text;
    const auto resumed = runCli("run " + path.string() + " --resume");
    EXPECT_EQ(resumed.exitCode, 3) << text << ": " << resumed.output;
    EXPECT_NE(resumed.output.find("manifest.json"), std::string::npos) << resumed.output;
    EXPECT_NE(resumed.output.find("remove the work folder"), std::string::npos) << resumed.output;
  }
  // As the message says, a run without --resume starts over.
  const auto fresh = runCli("-q run " + path.string());
  EXPECT_EQ(fresh.exitCode, 0) << fresh.output;
}

// A previous run's work/volume.h5 or interpolated.h5 as the input of a run
// into the same folder: the work volume was deleted with the work folder
// before the run read it.
TEST_F(RunCli, AnInputAmongTheRunsOwnOutputsIsRefusedAndKept) {
  ASSERT_EQ(runCli("-q run " + config("first").string()).exitCode, 0);
  const fs::path folder = scratch / "first";
  for (const fs::path& input : {folder / "work" / "volume.h5", folder / "interpolated.h5"}) {
    const std::string before = readBytes(input);
    ASSERT_FALSE(before.empty()) << input;
    const fs::path path = scratch / "again.toml";
    std::ofstream(path) << "version = 1\n[input]\npath = \"" << input.string() << "\"\n[output]\nfolder = \""
                        << folder.string() << "\"\n";
    const auto refused = runCli("run " + path.string());
    EXPECT_EQ(refused.exitCode, 2) << refused.output;
    EXPECT_NE(refused.output.find("input " + input.string() + " lies"), std::string::npos) << refused.output;
    EXPECT_EQ(readBytes(input), before) << input;
  }
}

// OUTPUT/work is cleared on a fresh run: never when the user keeps a folder
// of that name there (it was deleted before).
TEST_F(RunCli, AWorkFolderThatGrainmeshDidNotMakeIsNeverCleared) {
  const fs::path path = config("mine");
  fs::create_directories(scratch / "mine" / "work");
  std::ofstream(scratch / "mine" / "work" / "thesis.tex") << "precious\n";
  std::ofstream(scratch / "mine" / "work" / "manifest.json") << "{\"format\": \"a web app\"}\n";
  const auto refused = runCli("run " + path.string());
  EXPECT_EQ(refused.exitCode, 4) << refused.output;
  EXPECT_NE(refused.output.find((scratch / "mine" / "work").string() + " is not a grainmesh work folder"),
            std::string::npos)
      << refused.output;
  const auto notResumed = runCli("run " + path.string() + " --resume");
  EXPECT_EQ(notResumed.exitCode, 3) << notResumed.output;
  EXPECT_NE(notResumed.output.find("not a grainmesh work manifest"), std::string::npos) << notResumed.output;
  EXPECT_EQ(readBytes(scratch / "mine" / "work" / "thesis.tex"), "precious\n");
  // Moved away, the run goes ahead; its own work folder it clears next time.
  fs::rename(scratch / "mine" / "work", scratch / "mine" / "kept");
  ASSERT_EQ(runCli("-q run " + path.string() + " --stop-after volume").exitCode, 0);
  EXPECT_TRUE(fs::exists(scratch / "mine" / "work" / "volume.h5"));
  ASSERT_EQ(runCli("-q run " + path.string()).exitCode, 0);
  EXPECT_TRUE(fs::exists(scratch / "mine" / "surface.ply"));
}

// An input edited after a run stopped (a corrected segmentation) must not be
// resumed with the old input's finished units: that gave the old surface and
// exit 0 before the manifest recorded the input's identity.
TEST_F(RunCli, ResumeAfterTheInputChangedIsAnInputErrorAndAFreshRunUsesTheNewInput) {
  const fs::path path = config("edited");
  ASSERT_EQ(runCli("-q run " + path.string() + " --stop-after volume").exitCode, 0);
  ASSERT_EQ(runCli("-q run " + path.string() + " --stop-after volume --resume").exitCode, 0);  // unchanged: fine
  const auto synth = runCli("-q synth voronoi --size 28x24x13 --grains 9 --keep-every 4 --seed 6 -o " +
                            (scratch / "in.h5").string());
  ASSERT_EQ(synth.exitCode, 0) << synth.output;
  const auto resumed = runCli("run " + path.string() + " --resume");
  EXPECT_EQ(resumed.exitCode, 3) << resumed.output;
  EXPECT_NE(resumed.output.find("the input changed since the work folder was made"), std::string::npos)
      << resumed.output;
  EXPECT_NE(resumed.output.find("in.sparse.h5"), std::string::npos) << resumed.output;
  EXPECT_FALSE(fs::exists(scratch / "edited" / "surface.ply"));
  ASSERT_EQ(runCli("-q run " + path.string()).exitCode, 0);
  ASSERT_EQ(runCli("-q run " + config("direct").string()).exitCode, 0);
  EXPECT_EQ(readBytes(scratch / "edited" / "surface.ply"), readBytes(scratch / "direct" / "surface.ply"));
}

TEST_F(RunCli, LogLevelKeySetsTheLogOutputAndVerbosityShiftsIt) {
  const fs::path path = config("logged", "[log]\nlevel = \"warn\"\n");
  const auto quiet = runCli("--no-progress run " + path.string() + " --stop-after volume");
  ASSERT_EQ(quiet.exitCode, 0) << quiet.output;
  EXPECT_EQ(quiet.output.find("[I]"), std::string::npos) << quiet.output;
  const auto shifted = runCli("-v --no-progress run " + path.string() + " --stop-after volume --resume");
  ASSERT_EQ(shifted.exitCode, 0) << shifted.output;
  EXPECT_NE(shifted.output.find("[I]"), std::string::npos) << shifted.output;
  EXPECT_EQ(shifted.output.find("[D]"), std::string::npos) << shifted.output;
}

// A fresh run over a finished folder leaves none of the earlier run's
// deliveries beside its own; run.log holds the run's info lines under -q and
// ends with the error that stopped it; a run refused before it owns the
// folder (a missing input) changes nothing in it.
TEST_F(RunCli, AFreshRunReplacesTheEarlierRunsFilesAndItsLogRecordsTheEnd) {
  const fs::path out = scratch / "again";
  ASSERT_EQ(runCli("-q run " + config("again").string()).exitCode, 0);
  EXPECT_TRUE(fs::exists(out / "surface.drc") && fs::exists(out / "surface.dream3d"));
  EXPECT_NE(readBytes(out / "run.log").find("run finished"), std::string::npos);  // -q quiets the terminal only
  // The report names the delivered volume, not work/ (safe to delete).
  EXPECT_EQ(readJson(out / "verify.json")["volume"]["source"], (out / "interpolated.h5").string());

  const auto fewer = runCli("-q run " + config("again").string() +
                            " --set output.draco=false --set output.dream3d=false --set output.interpolated=false");
  ASSERT_EQ(fewer.exitCode, 0) << fewer.output;
  for (const char* gone : {"surface.drc", "surface.dream3d", "surface.xdmf", "interpolated.h5"}) {
    EXPECT_FALSE(fs::exists(out / gone)) << gone;
  }
  EXPECT_TRUE(fs::exists(out / "surface.ply"));

  const std::string log = readBytes(out / "run.log"), ply = readBytes(out / "surface.ply");
  const auto missing = runCli("-q run " + config("again").string() + " --set input.path=" +
                              (scratch / "nothere.h5").string());
  EXPECT_EQ(missing.exitCode, 3) << missing.output;
  EXPECT_EQ(readBytes(out / "run.log"), log);
  EXPECT_EQ(readBytes(out / "surface.ply"), ply);
  EXPECT_TRUE(fs::exists(out / "work" / "manifest.json"));

  const auto tooSmall = runCli("-q run " + config("again").string() + " --set resources.memory_limit=40MiB");
  ASSERT_EQ(tooSmall.exitCode, 4) << tooSmall.output;
  const std::string failedLog = readBytes(out / "run.log");
  const size_t lastLine = failedLog.rfind('\n', failedLog.size() - 2);
  const std::string last = failedLog.substr(lastLine == std::string::npos ? 0 : lastLine + 1);
  EXPECT_NE(last.find("[error] resources.memory_limit = 40.0 MiB cannot work"), std::string::npos) << failedLog;
}

TEST_F(RunCli, TooSmallMemoryLimitFailsEarlyWithExitFour) {
  const auto result = runCli("run " + config("small").string() + " --set resources.memory_limit=\\\"1MiB\\\"");
  EXPECT_EQ(result.exitCode, 4) << result.output;
  EXPECT_NE(result.output.find("memory_limit"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("raise the limit"), std::string::npos) << result.output;
  EXPECT_FALSE(fs::exists(scratch / "small" / "surface.ply"));
  // The figure it gives is a budget that works, and one well below it does not.
  const std::string marker = "the run needs about ";
  const size_t at = result.output.find(marker);
  ASSERT_NE(at, std::string::npos) << result.output;
  const double needed = std::stod(result.output.substr(at + marker.size()));
  ASSERT_EQ(result.output.substr(result.output.find(' ', at + marker.size()) + 1, 3), "MiB") << result.output;
  const auto enough = runCli("-q run " + config("small").string() + " --set resources.memory_limit=\\\"" +
                             std::to_string(static_cast<int>(needed) + 1) + "MiB\\\"");
  EXPECT_EQ(enough.exitCode, 0) << enough.output;
  const auto less = runCli("-q run " + config("small").string() + " --set resources.memory_limit=\\\"" +
                           std::to_string(static_cast<int>(needed) - 8) + "MiB\\\"");
  EXPECT_EQ(less.exitCode, 4) << less.output;
}

TEST_F(RunCli, UnreadableMemoryLimitNamesTheLineAndKey) {
  const fs::path path = config("badsize", "[resources]\nmemory_limit = \"-1GiB\"\n");
  const auto result = runCli("run " + path.string());
  EXPECT_EQ(result.exitCode, 2) << result.output;
  EXPECT_NE(result.output.find("badsize.toml:9: key 'resources.memory_limit': '-1GiB' is not a size"),
            std::string::npos)
      << result.output;
}

TEST_F(RunCli, MissingInputIsAnInputError) {
  const fs::path path = scratch / "missing.toml";
  std::ofstream(path) << "version = 1\n[input]\npath = \"" << (scratch / "nope.h5").string() << "\"\n[output]\nfolder = \""
                      << (scratch / "m").string() << "\"\n";
  const auto result = runCli("run " + path.string());
  EXPECT_EQ(result.exitCode, 3) << result.output;
  EXPECT_NE(result.output.find("nope.h5"), std::string::npos) << result.output;
}

TEST_F(RunCli, AllVoidVolumeIsAnInputErrorNamingTheCause) {
  VolumeHeader header;
  header.dims = {5, 4, 3};
  header.knownSlices = {0, 1, 2};
  auto writer = openVolumeWriter(scratch / "void.h5", header);
  const std::vector<int32_t> slice(20, kVoidLabel);
  for (int64_t z = 0; z < 3; ++z) writer->writeLabels(z, slice);
  writer->commit();
  const fs::path path = scratch / "void.toml";
  std::ofstream(path) << "version = 1\n[input]\npath = \"" << (scratch / "void.h5").string()
                      << "\"\n[output]\nfolder = \"" << (scratch / "v").string() << "\"\n";
  const auto result = runCli("run " + path.string());
  EXPECT_EQ(result.exitCode, 3) << result.output;
  EXPECT_NE(result.output.find("every voxel is void"), std::string::npos) << result.output;
  EXPECT_FALSE(fs::exists(scratch / "v" / "surface.ply"));
}

}  // namespace
}  // namespace grainmesh
