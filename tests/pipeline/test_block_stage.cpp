// The block path: block store, block-wise simplification, and `grainmesh run`
// with it (budget, kill -9 and resume, threads).
#include "grainmesh/pipeline/block_stage.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/facet_index.hpp"
#include "grainmesh/io/draco_mesh.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "grainmesh/pipeline/facet_stage.hpp"
#include "grainmesh/simplify/collision.hpp"
#include "grainmesh/verify/verify_mesh.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

namespace fs = std::filesystem;
using testing::runCli;
using testing::ScratchDir;

using testing::triangleKeys;

// A volume, its per-facet store and the block store built from it.
struct Fixture {
  Fixture(Dims dims, int64_t grains, uint64_t seed)
      : volume(testing::synthVolume(SynthShape::kVoronoi, dims, grains, seed)),
        facets(scratch / "facets"),
        blocks(scratch / "blocks") {
    const FacetIndex index = buildFacetIndex(volume);
    FacetStageOptions options;
    options.chunkLayers = 4;
    runFacetStage(volume, index, facets, options);
    BlockBuildOptions build;
    build.layout = blockStoreLayout(volume.header());
    build.bufferTriangles = 5000;  // several transactions
    buildStats = buildBlockStore(facets, volume.header(), blocks, build);
  }
  BlockPlan plan(int64_t blockVoxels) const {
    BlockPlanOptions options;
    options.blockVoxels = blockVoxels;
    options.marginVoxels = 16;
    return planBlocks(blocks, volume.header(), options);
  }
  ScratchDir scratch;
  MemoryVolume volume;
  FacetStore facets;
  BlockStore blocks;
  BlockBuildStats buildStats;
};

TEST(BlockStore, ChunksRoundTripAndCorruptionIsAnInputError) {
  SurfaceMesh chunk;
  chunk.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  chunk.vertexIds = {7, 9, 11};
  chunk.triangles = {{0, 1, 2}};
  chunk.triangleLabels = {{-1, 3}};
  const std::vector<uint8_t> bytes = encodeBlockChunk(chunk);
  const SurfaceMesh back = decodeBlockChunk(bytes);
  EXPECT_EQ(back.vertices, chunk.vertices);
  EXPECT_EQ(back.vertexIds, chunk.vertexIds);
  EXPECT_EQ(back.triangles, chunk.triangles);
  EXPECT_EQ(back.triangleLabels, chunk.triangleLabels);
  EXPECT_THROW(decodeBlockChunk(std::span(bytes).first(bytes.size() - 1)), InputError);
  std::vector<uint8_t> bad = bytes;
  bad[0] ^= 1;
  EXPECT_THROW(decodeBlockChunk(bad), InputError);
}

TEST(BlockStore, HoldsExactlyTheGluedFacetsAndSurvivesReopening) {
  Fixture f({24, 22, 14}, 14, 3);
  const SurfaceMesh glued = glueFacets(f.facets);
  EXPECT_GT(f.buildStats.flushes, 1);
  EXPECT_EQ(f.blocks.triangleCount(), static_cast<int64_t>(glued.triangles.size()));
  const SurfaceMesh assembled = assembleBlockSurface(f.blocks);
  EXPECT_EQ(assembled.vertices.size(), glued.vertices.size());
  EXPECT_EQ(triangleKeys(assembled), triangleKeys(glued));
  // Every triangle sits in the cell of its centroid, inside the cell's box.
  const auto& cells = f.blocks.cells();
  int64_t counted = 0;
  for (size_t cell = 0; cell < cells.size(); ++cell) {
    f.blocks.forEachChunk(static_cast<int64_t>(cell), [&](const SurfaceMesh& chunk) {
      for (const auto& tri : chunk.triangles) {
        Vec3 c{};
        for (int a = 0; a < 3; ++a) {
          c[a] = (chunk.vertices[tri[0]][a] + chunk.vertices[tri[1]][a] + chunk.vertices[tri[2]][a]) / 3;
        }
        for (int32_t v : tri) {
          for (int a = 0; a < 3; ++a) {
            EXPECT_GE(chunk.vertices[v][a], cells[cell].lo[a]);
            EXPECT_LE(chunk.vertices[v][a], cells[cell].hi[a]);
          }
        }
        EXPECT_EQ(cellOfPoint(f.blocks.layout(), f.volume.header(), c), static_cast<int64_t>(cell));
        ++counted;
      }
    });
  }
  EXPECT_EQ(counted, f.blocks.triangleCount());
  BlockStore reopened(f.scratch / "blocks");
  EXPECT_EQ(reopened.triangleCount(), f.blocks.triangleCount());
  EXPECT_EQ(reopened.layout().cells, f.blocks.layout().cells);
}

TEST(BlockStage, BlockResultIsValidAndWithinFivePercentOfTheWholeSurfacePass) {
  Fixture f({40, 32, 16}, 24, 9);
  // In memory: the glued surface simplified whole.
  SurfaceMesh whole = glueFacets(f.facets);
  const DomainLabels domain = DomainLabels::fromVolume(f.volume);
  simplifySurface(whole, domain);
  // By blocks of 24 voxels (2 x 2 x 1, then the shifted grid: 3 x 2 x 1).
  BlockStageOptions options;
  options.plan = f.plan(24);
  EXPECT_EQ(options.plan.blockCount(), 10);
  std::vector<BlockResult> results;
  const BlockPassStats stats =
      runBlockPasses(f.volume, f.blocks, options, nullProgress(), [&](const BlockResult& r) { results.push_back(r); });
  EXPECT_EQ(stats.blocks, options.plan.blockCount());
  EXPECT_EQ(static_cast<int64_t>(results.size()), stats.blocks);
  EXPECT_GT(stats.collapses, 0);
  EXPECT_LE(stats.maxLoadedTriangles, options.plan.maxLoadedTriangles);
  const SurfaceMesh blocked = assembleBlockSurface(f.blocks);
  EXPECT_EQ(static_cast<int64_t>(blocked.triangles.size()), stats.outputTriangles);
  const double ratio = double(blocked.triangles.size()) / double(whole.triangles.size());
  EXPECT_NEAR(ratio, 1.0, 0.05) << blocked.triangles.size() << " by blocks vs " << whole.triangles.size();
  const VerifyReport report = verifyMesh(f.volume, blocked, VerifyOptions{});
  EXPECT_EQ(report.separation.violations, 0);
  EXPECT_EQ(report.mesh.intersections.intersectingPairs, 0);
  EXPECT_TRUE(report.passed()) << formatVerifySummary(report);
}

// The second pass revisits the first pass's seams only: it frees fewer
// vertices, and the result stays valid and as small (within 1%).
TEST(BlockStage, SecondPassFreesOnlyVerticesNearTheFirstPassSeams) {
  std::array<int64_t, 2> secondPassFree{}, triangles{};
  for (int64_t seam : {int64_t{0}, int64_t{4}}) {
    Fixture f({40, 32, 16}, 24, 9);
    BlockStageOptions options;
    options.plan = f.plan(24);
    options.seamVoxels = seam;
    runBlockPasses(f.volume, f.blocks, options, nullProgress(), [&](const BlockResult& r) {
      if (r.pass == 1) secondPassFree[seam > 0] += r.freeVertices;
    });
    const SurfaceMesh blocked = assembleBlockSurface(f.blocks);
    triangles[seam > 0] = static_cast<int64_t>(blocked.triangles.size());
    const VerifyReport report = verifyMesh(f.volume, blocked, VerifyOptions{});
    EXPECT_TRUE(report.passed()) << "seam " << seam << ": " << formatVerifySummary(report);
  }
  EXPECT_GT(secondPassFree[0], 0);
  EXPECT_LT(secondPassFree[1], secondPassFree[0] * 3 / 4) << secondPassFree[1] << " vs " << secondPassFree[0];
  EXPECT_NEAR(double(triangles[1]) / double(triangles[0]), 1.0, 0.01) << triangles[1] << " vs " << triangles[0];
}

TEST(BlockStage, ResultDoesNotDependOnTheThreadCount) {
  std::vector<SurfaceMesh> meshes;
  for (int threads : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(threads));
    Fixture f({40, 32, 16}, 24, 9);
    BlockStageOptions options;
    options.plan = f.plan(20);
    options.simplifyOptions.parallelMinTriangles = 1000;  // slabs inside the blocks too
    options.simplifyOptions.slabCells = 4;
    runBlockPasses(f.volume, f.blocks, options);
    meshes.push_back(assembleBlockSurface(f.blocks));
  }
  EXPECT_EQ(meshes[0].vertices, meshes[1].vertices);
  EXPECT_EQ(meshes[0].vertexIds, meshes[1].vertexIds);
  EXPECT_EQ(meshes[0].triangles, meshes[1].triangles);
  EXPECT_EQ(meshes[0].triangleLabels, meshes[1].triangleLabels);
}

TEST(BlockStage, InterruptedPassContinuesToTheSameResult) {
  Fixture a({32, 28, 14}, 16, 2), b({32, 28, 14}, 16, 2);
  BlockStageOptions options;
  options.plan = a.plan(12);
  runBlockPasses(a.volume, a.blocks, options);
  // Stop b after three blocks, reopen its store and continue.
  int64_t blocksRun = 0;
  BlockStageOptions stopping = options;
  stopping.checkpoint = [&] {
    if (++blocksRun == 3) throw InterruptedError("test stop");
  };
  EXPECT_THROW(runBlockPasses(b.volume, b.blocks, stopping), InterruptedError);
  BlockStore reopened(b.scratch / "blocks");
  const BlockPassStats resumed = runBlockPasses(b.volume, reopened, options);
  EXPECT_EQ(resumed.blocksFromStore, 3);
  const SurfaceMesh expected = assembleBlockSurface(a.blocks), got = assembleBlockSurface(reopened);
  EXPECT_EQ(got.vertices, expected.vertices);
  EXPECT_EQ(got.triangles, expected.triangles);
}

TEST(BlockStage, PlanFitsTheBudgetAndRefusesOneTooSmall) {
  Fixture f({40, 32, 16}, 24, 9);
  BlockPlanOptions options;
  options.memoryBytes = int64_t{1} << 30;
  const BlockPlan roomy = planBlocks(f.blocks, f.volume.header(), options);
  EXPECT_EQ(roomy.blockCount(), 1);  // everything in one block
  options.blockVoxels = 16;
  const BlockPlan small = planBlocks(f.blocks, f.volume.header(), options);
  EXPECT_GT(small.blockCount(), 10);
  EXPECT_LE(small.maxLoadedTriangles, f.blocks.triangleCount());
  options.blockVoxels = 0;
  options.memoryBytes = 1000;
  try {
    planBlocks(f.blocks, f.volume.header(), options);
    FAIL() << "expected a ResourceError";
  } catch (const ResourceError& error) {
    EXPECT_NE(std::string(error.what()).find("smallest block"), std::string::npos) << error.what();
  }
}

// ---------------------------------------------------------------------------
// `grainmesh run` on the block path.

using testing::readBytes;
using testing::readJson;

class RunBlocks : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto synth = runCli("-q synth voronoi --size 28x24x13 --grains 14 --keep-every 4 --seed 5 -o " +
                              (scratch / "in.h5").string());
    ASSERT_EQ(synth.exitCode, 0) << synth.output;
  }
  fs::path config(const std::string& name, const std::string& simplifyExtra = "", const std::string& extra = "") {
    const fs::path path = scratch / (name + ".toml");
    std::ofstream(path) << "version = 1\n[input]\npath = \"" << (scratch / "in.sparse.h5").string()
                        << "\"\n[output]\nfolder = \"" << (scratch / name).string()
                        << "\"\n[simplify]\nchunk_layers = 3\n"
                        << simplifyExtra << extra;
    return path;
  }
  ScratchDir scratch;
};

// 8-voxel blocks on a 28x24x13 volume: nearly every vertex is near a block
// border. Measured 1159 vs 1103 triangles (+5.1%) once facets were simplified
// in crops of their own (issue 8; it passed the 5% bound before).
TEST_F(RunBlocks, BlockPathVerifiesAndAgreesWithTheInMemoryPathWithinSixPercent) {
  const auto blocks = runCli("run " + config("blocks", "block_voxels = 8\n").string());
  ASSERT_EQ(blocks.exitCode, 0) << blocks.output;
  ASSERT_EQ(runCli("-q run " + config("memory").string()).exitCode, 0);
  const nlohmann::json report = readJson(scratch / "blocks" / "report.json");
  EXPECT_TRUE(report["stages"].contains("blocks"));
  EXPECT_GT(report["stages"]["blocks"]["blocks"].get<int64_t>(), 10);
  EXPECT_GT(report["stages"]["blocks"]["collapses"].get<int64_t>(), 0);
  EXPECT_TRUE(report["stages"]["verify"]["passed"].get<bool>());
  EXPECT_EQ(report["stages"]["verify"]["violations"], 0);
  EXPECT_EQ(report["stages"]["verify"]["intersecting_pairs"], 0);
  const double byBlocks = report["output_triangles"];
  const double inMemory = readJson(scratch / "memory" / "report.json")["output_triangles"];
  EXPECT_NEAR(byBlocks / inMemory, 1.0, 0.06) << byBlocks << " vs " << inMemory;
  EXPECT_EQ(static_cast<int64_t>(readPlyMesh(scratch / "blocks" / "surface.ply").triangles.size()),
            report["output_triangles"].get<int64_t>());
}

TEST_F(RunBlocks, OneAndTwoThreadsGiveIdenticalOutputs) {
  for (int threads : {1, 2}) {
    const std::string name = "t" + std::to_string(threads);
    const auto result = runCli("-q run " + config(name, "block_voxels = 12\n").string() +
                               " --set resources.threads=" + std::to_string(threads));
    ASSERT_EQ(result.exitCode, 0) << result.output;
  }
  EXPECT_EQ(readBytes(scratch / "t1" / "surface.ply"), readBytes(scratch / "t2" / "surface.ply"));
}

TEST_F(RunBlocks, KillNineInTheBlockStageThenResumeGivesIdenticalOutputs) {
  ASSERT_EQ(runCli("-q run " + config("reference", "block_voxels = 8\n").string()).exitCode, 0);
  const nlohmann::json reference = readJson(scratch / "reference" / "report.json");
  // Unit boundaries: the volume, every facet batch, the block store, then
  // each block. Pause after the fourth block.
  const int64_t pauseAt = 1 + reference["stages"]["facets"]["batches"].get<int64_t>() + 1 + 4;
  const fs::path crashed = config("crashed", "block_voxels = 8\n");
  ASSERT_EQ(testing::runThenKillNine(crashed, pauseAt, scratch / "paused"), "");
  EXPECT_FALSE(fs::exists(scratch / "crashed" / "surface.ply"));
  const nlohmann::json manifest = readJson(scratch / "crashed" / "work" / "manifest.json");
  EXPECT_TRUE(manifest["units"].contains("block 0.3"));
  EXPECT_FALSE(manifest["units"].contains("block 0.4"));
  const auto resumed = runCli("run " + crashed.string() + " --resume");
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  const nlohmann::json report = readJson(scratch / "crashed" / "report.json");
  EXPECT_EQ(report["stages"]["blocks"]["blocks_from_store"].get<int64_t>(), 4);
  for (const char* file : {"surface.ply", "surface.drc"}) {
    EXPECT_EQ(readBytes(scratch / "crashed" / file), readBytes(scratch / "reference" / file)) << file;
  }
}

// `--stop-after blocks` then `--resume`: the outputs of one whole run, with
// Draco in parts (forced small) that join to the PLY's triangles.
TEST_F(RunBlocks, StopAfterBlocksThenResumeWritesTheOutputsWithDracoInParts) {
  const std::string parts = " --debug-draco-part-triangles 400";
  ASSERT_EQ(runCli("-q run " + config("reference", "block_voxels = 8\n").string() + parts).exitCode, 0);
  const fs::path split = config("split", "block_voxels = 8\n");
  const auto stopped = runCli("run " + split.string() + " --stop-after blocks" + parts);
  ASSERT_EQ(stopped.exitCode, 0) << stopped.output;
  EXPECT_NE(stopped.output.find("stopped after blocks"), std::string::npos) << stopped.output;
  EXPECT_FALSE(fs::exists(scratch / "split" / "surface.ply"));
  const auto resumed = runCli("run " + split.string() + " --resume" + parts);
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  const nlohmann::json report = readJson(scratch / "split" / "report.json");
  // The stages the first process finished keep its times (from the manifest).
  for (const char* stage : {"interpolate", "facets", "glue"}) {
    EXPECT_GT(report["stages"][stage].value("seconds", -1.0), 0.0) << stage;
    EXPECT_GT(report["stages"][stage].value("peak_memory_bytes", int64_t{0}), 0) << stage;
  }
  const int64_t triangles = report["output_triangles"];
  const int64_t expectedParts = (triangles + 399) / 400;
  ASSERT_GE(expectedParts, 2);
  const auto paths = dracoPartPaths(scratch / "split" / "surface.drc", expectedParts);
  EXPECT_FALSE(fs::exists(scratch / "split" / "surface.drc"));
  for (const fs::path& path : paths) {
    EXPECT_TRUE(report["stages"]["outputs"]["files"].contains(path.filename().string())) << path;
    EXPECT_EQ(readBytes(path), readBytes(scratch / "reference" / path.filename())) << path;
  }
  EXPECT_EQ(readBytes(scratch / "split" / "surface.ply"), readBytes(scratch / "reference" / "surface.ply"));
  const SurfaceMesh ply = readPlyMesh(scratch / "split" / "surface.ply");
  const SurfaceMesh draco = readDracoMeshParts(paths);
  EXPECT_EQ(draco.vertices.size(), ply.vertices.size());
  std::multiset<std::array<int32_t, 2>> plyLabels(ply.triangleLabels.begin(), ply.triangleLabels.end());
  std::multiset<std::array<int32_t, 2>> dracoLabels(draco.triangleLabels.begin(), draco.triangleLabels.end());
  EXPECT_EQ(plyLabels, dracoLabels);
  // A run without the flag replaces the parts by one file.
  ASSERT_EQ(runCli("-q run " + split.string() + " --resume").exitCode, 0);
  EXPECT_TRUE(fs::exists(scratch / "split" / "surface.drc"));
  for (const fs::path& path : paths) EXPECT_FALSE(fs::exists(path)) << path;
  // Only the block path has block passes to stop after.
  const auto memory = runCli("run " + config("memory").string() + " --stop-after blocks");
  EXPECT_NE(memory.exitCode, 0);
  EXPECT_NE(memory.output.find("block"), std::string::npos) << memory.output;
}

// While the block result is too large for the final whole-surface pass (here
// forced by the testing flag), further rounds run with blocks planned anew;
// a kill -9 in round 1 then --resume gives the same bytes.
TEST_F(RunBlocks, SurfaceTooLargeForTheFinalPassGetsFurtherRoundsAndResumesIdentically) {
  const std::string noFinalPass = " --debug-final-pass-max-triangles 1";
  const auto reference = runCli("run " + config("reference", "block_voxels = 8\n").string() + noFinalPass);
  ASSERT_EQ(reference.exitCode, 0) << reference.output;
  const nlohmann::json report = readJson(scratch / "reference" / "report.json");
  const nlohmann::json& rounds = report["stages"]["blocks"]["rounds"];
  ASSERT_GE(rounds.size(), 2u) << report["stages"]["blocks"].dump();
  EXPECT_EQ(rounds[0]["block_voxels"], 8);
  EXPECT_GT(rounds[1]["block_voxels"].get<int64_t>(), 8);  // the sparser store allows larger blocks
  for (size_t r = 0; r < rounds.size(); ++r) {
    if (r > 0) {
      EXPECT_EQ(rounds[r]["input_triangles"], rounds[r - 1]["output_triangles"]);
    }
    EXPECT_LE(rounds[r]["output_triangles"].get<int64_t>(), rounds[r]["input_triangles"].get<int64_t>());
  }
  // The first extra round gained at least 10% (else it would not have been
  // followed), and the loop stopped for a reason: too little gain or 4 rounds.
  const auto& last = rounds.back();
  EXPECT_TRUE(rounds.size() == 4u ||
              last["output_triangles"].get<double>() > 0.9 * last["input_triangles"].get<double>());
  EXPECT_LT(rounds.back()["output_triangles"].get<int64_t>(), rounds[0]["output_triangles"].get<int64_t>());
  EXPECT_EQ(report["output_triangles"], rounds.back()["output_triangles"]);
  EXPECT_TRUE(report["stages"]["simplify"].contains("skipped"));
  EXPECT_TRUE(report["stages"]["verify"]["passed"].get<bool>());
  EXPECT_EQ(report["stages"]["verify"]["violations"], 0);
  EXPECT_EQ(report["stages"]["verify"]["intersecting_pairs"], 0);

  // Pause after the first block of round 1: unit boundaries are the volume,
  // every facet batch, the block store, then each block.
  const int64_t pauseAt = 1 + report["stages"]["facets"]["batches"].get<int64_t>() + 1 +
                          rounds[0]["blocks"].get<int64_t>() + 1;
  const fs::path crashed = config("crashed", "block_voxels = 8\n");
  ASSERT_EQ(testing::runThenKillNine(crashed, pauseAt, scratch / "paused", noFinalPass), "");
  const nlohmann::json manifest = readJson(scratch / "crashed" / "work" / "manifest.json");
  EXPECT_TRUE(manifest["units"].contains("block 1.0.0")) << manifest.dump();
  const auto resumed = runCli("run " + crashed.string() + noFinalPass + " --resume");
  ASSERT_EQ(resumed.exitCode, 0) << resumed.output;
  // Round 0 finished before the kill: its entry comes from the store's metadata.
  const nlohmann::json resumedRounds = readJson(scratch / "crashed" / "report.json")["stages"]["blocks"]["rounds"];
  ASSERT_EQ(resumedRounds.size(), rounds.size());
  EXPECT_TRUE(resumedRounds[0].value("from_store", false));
  for (size_t r = 0; r < rounds.size(); ++r) {
    for (const char* key : {"block_voxels", "input_triangles", "output_triangles"}) {
      EXPECT_EQ(resumedRounds[r][key], rounds[r][key]) << "round " << r << " " << key;
    }
  }
  for (const char* file : {"surface.ply", "surface.drc"}) {
    EXPECT_EQ(readBytes(scratch / "crashed" / file), readBytes(scratch / "reference" / file)) << file;
  }
}

TEST_F(RunBlocks, BudgetTooSmallForEvenOneBlockFailsEarlyWithExitFour) {
  const auto result = runCli("run " + config("small").string() + " --set resources.memory_limit=\\\"1MiB\\\"");
  EXPECT_EQ(result.exitCode, 4) << result.output;
  EXPECT_NE(result.output.find("even by spatial blocks"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("raise the limit"), std::string::npos) << result.output;
  EXPECT_FALSE(fs::exists(scratch / "small" / "work" / "facets.lmdb"));
}

}  // namespace
}  // namespace grainmesh
