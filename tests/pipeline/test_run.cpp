// grainmesh run: the whole pipeline from a configuration, its outputs, the
// memory budget check, interruption and resuming.
#include "grainmesh/pipeline/run.hpp"

#include <gtest/gtest.h>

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

TEST_F(RunCli, PerFacetAndInMemorySimplificationAgreeWithinFivePercent) {
  ASSERT_EQ(runCli("-q run " + config("facets").string()).exitCode, 0);
  const auto whole = runCli("-q run " + config("whole", "per_facet = false\n").string());
  ASSERT_EQ(whole.exitCode, 0) << whole.output;
  const double perFacet = readJson(scratch / "facets" / "report.json")["output_triangles"];
  const double inMemory = readJson(scratch / "whole" / "report.json")["output_triangles"];
  EXPECT_NEAR(perFacet / inMemory, 1.0, 0.05) << perFacet << " vs " << inMemory;
  EXPECT_TRUE(readJson(scratch / "whole" / "report.json")["stages"]["verify"]["passed"].get<bool>());
}

TEST_F(RunCli, KillNineInTheFacetStageThenResumeGivesIdenticalOutputs) {
  ASSERT_EQ(runCli("-q run " + config("reference").string()).exitCode, 0);
  const fs::path crashed = config("crashed");
  const fs::path marker = scratch / "paused";
  // Start the run in the background; it pauses after two facet batches and
  // writes its pid into the marker; then kill -9 it.
  const std::string background = std::string(GRAINMESH_CLI) + " -q --no-progress run " + crashed.string() +
                                 " --debug-pause-after-batches 2 --debug-pause-marker " + marker.string() +
                                 " >/dev/null 2>&1 &";
  ASSERT_EQ(std::system(background.c_str()), 0);
  for (int i = 0; i < 600 && !fs::exists(marker); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(fs::exists(marker));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_EQ(std::system(("kill -9 $(cat " + marker.string() + ")").c_str()), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_FALSE(fs::exists(scratch / "crashed" / "surface.ply"));
  const auto resumed = runCli("run " + crashed.string() + " --resume");
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  const nlohmann::json report = readJson(scratch / "crashed" / "report.json");
  EXPECT_GT(report["stages"]["facets"]["facets_from_store"].get<int64_t>(), 0);
  for (const char* file : {"surface.ply", "surface.drc"}) {
    EXPECT_EQ(readBytes(scratch / "crashed" / file), readBytes(scratch / "reference" / file)) << file;
  }
  EXPECT_EQ(readDream3dSurfaceMesh(scratch / "crashed" / "surface.dream3d").triangles,
            readDream3dSurfaceMesh(scratch / "reference" / "surface.dream3d").triangles);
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

TEST_F(RunCli, TooSmallMemoryLimitFailsEarlyWithExitFour) {
  const auto result = runCli("run " + config("small").string() + " --set resources.memory_limit=\\\"1MiB\\\"");
  EXPECT_EQ(result.exitCode, 4) << result.output;
  EXPECT_NE(result.output.find("memory_limit"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("raise the limit"), std::string::npos) << result.output;
  EXPECT_FALSE(fs::exists(scratch / "small" / "surface.ply"));
}

TEST_F(RunCli, MissingInputIsAnInputError) {
  const fs::path path = scratch / "missing.toml";
  std::ofstream(path) << "version = 1\n[input]\npath = \"" << (scratch / "nope.h5").string() << "\"\n[output]\nfolder = \""
                      << (scratch / "m").string() << "\"\n";
  const auto result = runCli("run " + path.string());
  EXPECT_EQ(result.exitCode, 3) << result.output;
  EXPECT_NE(result.output.find("nope.h5"), std::string::npos) << result.output;
}

}  // namespace
}  // namespace grainmesh
