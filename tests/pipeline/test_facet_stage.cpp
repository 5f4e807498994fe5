#include "grainmesh/pipeline/facet_stage.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <numeric>
#include <set>

#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/verify/verify_mesh.hpp"
#include "grainmesh/volume/synth.hpp"
#include "grainmesh/errors.hpp"
#include "grainmesh/pipeline/facet_store.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

MemoryVolume voronoi(Dims dims, int64_t grains, uint64_t seed) {
  return testing::synthVolume(SynthShape::kVoronoi, dims, grains, seed);
}

using testing::triangleKeys;

TEST(FacetStage, WithoutSimplificationGlueGivesExactlyTheMidpointSurface) {
  MemoryVolume volume = voronoi({20, 18, 13}, 10, 4);
  const FacetIndex index = buildFacetIndex(volume);
  testing::ScratchDir scratch;
  FacetStore store(scratch / "store");
  FacetStageOptions options;
  options.chunkLayers = 3;
  options.simplify = false;
  const FacetStageStats stats = runFacetStage(volume, index, store, options);
  EXPECT_EQ(stats.facets, static_cast<int64_t>(index.entries.size()));
  EXPECT_EQ(store.size(), stats.facets);
  EXPECT_GT(stats.batches, 1);
  GlueStats glueStats;
  const SurfaceMesh glued = glueFacets(store, &glueStats);
  const ExtractResult whole = extractMidpointSurface(volume);
  EXPECT_EQ(glued.triangles.size(), whole.mesh.triangles.size());
  EXPECT_EQ(glued.vertices.size(), whole.mesh.vertices.size());
  EXPECT_EQ(triangleKeys(glued), triangleKeys(whole.mesh));
  EXPECT_EQ(stats.midpointTriangles, static_cast<int64_t>(whole.mesh.triangles.size()));
  // Hooks are the triangles with a triple-line vertex.
  int64_t hooks = 0;
  for (const auto& tri : whole.mesh.triangles) {
    bool hook = false;
    for (int32_t v : tri) hook |= isTripleLineVertex(volume.header(), whole.mesh.vertexIds[v]);
    hooks += hook;
  }
  EXPECT_EQ(stats.hookTriangles, hooks);
  EXPECT_GT(hooks, 0);
}

TEST(FacetStage, SimplifiedFacetsKeepTheirHooksAndShrink) {
  MemoryVolume volume = voronoi({20, 18, 13}, 10, 4);
  const FacetIndex index = buildFacetIndex(volume);
  testing::ScratchDir scratch;
  FacetStore store(scratch / "store");
  FacetStageOptions options;
  options.chunkLayers = 4;
  const FacetStageStats stats = runFacetStage(volume, index, store, options);
  // Hooks (a third of this small volume's triangles) stay, so well under 1x but not 10x.
  EXPECT_LT(stats.outputTriangles * 10, stats.midpointTriangles * 7);
  EXPECT_GT(stats.collapses, 0);
  // Every hook of the midpoint surface is still there, unchanged (glue needs
  // the triple-line vertices of all facets to agree).
  const ExtractResult whole = extractMidpointSurface(volume);
  std::map<uint64_t, Vec3> tripleVertices;
  for (size_t v = 0; v < whole.mesh.vertices.size(); ++v) {
    if (isTripleLineVertex(volume.header(), whole.mesh.vertexIds[v])) {
      tripleVertices[whole.mesh.vertexIds[v]] = whole.mesh.vertices[v];
    }
  }
  GlueStats glueStats;
  const SurfaceMesh glued = glueFacets(store, &glueStats);
  size_t found = 0;
  for (size_t v = 0; v < glued.vertices.size(); ++v) {
    const auto it = tripleVertices.find(glued.vertexIds[v]);
    if (it == tripleVertices.end()) continue;
    ++found;
    EXPECT_EQ(glued.vertices[v], it->second);
  }
  EXPECT_EQ(found, tripleVertices.size());
  EXPECT_GT(glueStats.sharedVertices, 0);
  // Facets simplified alone, each confined to its own tetrahedra, still form
  // a correct separating surface without crossings once glued.
  const VerifyReport report = verifyMesh(volume, glued, VerifyOptions{});
  EXPECT_EQ(report.separation.violations, 0);
  EXPECT_EQ(report.mesh.intersections.intersectingPairs, 0);
  EXPECT_TRUE(report.passed()) << formatVerifySummary(report);
}

TEST(FacetStage, StoredFacetsAreSkippedOnAResumedRun) {
  MemoryVolume volume = voronoi({16, 16, 30}, 40, 9);
  const FacetIndex index = buildFacetIndex(volume);
  testing::ScratchDir scratch;
  FacetStageOptions options;
  options.chunkLayers = 2;
  options.simplify = false;
  // Stop after the second batch, as a crash would.
  int batches = 0;
  options.checkpoint = [&] {
    if (++batches == 2) throw InterruptedError("stop");
  };
  {
    FacetStore store(scratch / "store");
    EXPECT_THROW(runFacetStage(volume, index, store, options), InterruptedError);
  }
  FacetStore store(scratch / "store");
  const int64_t storedBefore = store.size();
  EXPECT_GT(storedBefore, 0);
  EXPECT_LT(storedBefore, static_cast<int64_t>(index.entries.size()));
  options.checkpoint = nullptr;
  const FacetStageStats stats = runFacetStage(volume, index, store, options);
  EXPECT_EQ(stats.facetsFromStore, storedBefore);
  EXPECT_EQ(store.size(), static_cast<int64_t>(index.entries.size()));
  const SurfaceMesh glued = glueFacets(store);
  EXPECT_EQ(triangleKeys(glued), triangleKeys(extractMidpointSurface(volume).mesh));
}

// Wide slices: the sweep tile by tile keeps fewer facets open and stores the
// same records byte for byte as one sweep over whole slices.
TEST(FacetStage, TiledSweepStoresTheWholeSliceSweepsRecordsByteForByte) {
  MemoryVolume volume = voronoi({40, 34, 12}, 30, 3);
  const FacetIndex index = buildFacetIndex(volume);
  testing::ScratchDir scratch;
  FacetStageOptions options;
  options.chunkLayers = 3;
  FacetStore whole(scratch / "whole");
  const FacetStageStats wholeStats = runFacetStage(volume, index, whole, options);
  EXPECT_EQ(wholeStats.tiles, 1);
  EXPECT_EQ(wholeStats.sliceReads, volume.header().dims.nz);  // the slice cache: each slice decoded once
  EXPECT_GT(wholeStats.collapses, 0);
  for (int64_t tileCubes : {int64_t{8}, int64_t{15}}) {
    options.tileCubes = tileCubes;
    FacetStore tiled(scratch / fmt::format("tiled{}", tileCubes));
    const FacetStageStats stats = runFacetStage(volume, index, tiled, options);
    EXPECT_GT(stats.tiles, 4) << tileCubes;
    EXPECT_LT(stats.maxOpenTriangles, wholeStats.maxOpenTriangles) << tileCubes;
    EXPECT_EQ(stats.midpointTriangles, wholeStats.midpointTriangles);
    EXPECT_EQ(stats.outputTriangles, wholeStats.outputTriangles);
    ASSERT_EQ(tiled.size(), whole.size());
    for (int64_t f = 0; f < static_cast<int64_t>(index.entries.size()); ++f) {
      const std::optional<FacetRecord> a = whole.get(f), b = tiled.get(f);
      ASSERT_TRUE(a.has_value() && b.has_value()) << "facet " << f;
      EXPECT_EQ(encodeFacetRecord(*a), encodeFacetRecord(*b)) << "tile " << tileCubes << ", facet " << f;
    }
  }
}

// Distributed runs compute facets in units of any grouping (issue 8): each
// facet's record is the sweep's byte for byte, whatever else is in its unit.
TEST(FacetStage, UnitsOfAnyGroupingGiveTheSweepsRecordsByteForByte) {
  MemoryVolume volume = voronoi({22, 20, 14}, 12, 6);
  const FacetIndex index = buildFacetIndex(volume);
  testing::ScratchDir scratch;
  FacetStore store(scratch / "store");
  FacetStageOptions options;
  options.chunkLayers = 3;
  runFacetStage(volume, index, store, options);
  std::vector<int64_t> all(index.entries.size());
  std::iota(all.begin(), all.end(), int64_t{0});
  for (int64_t targetUnits : {int64_t{0}, int64_t{5}}) {
    FacetUnitOptions unitOptions;
    unitOptions.targetUnits = targetUnits;
    unitOptions.slabLayers = 4;
    const std::vector<FacetUnit> units = facetUnits(index, volume.header(), all, unitOptions);
    if (targetUnits == 0) {
      EXPECT_EQ(units.size(), all.size());  // one facet each
    } else {
      EXPECT_GE(units.size(), 5u);
    }
    std::vector<int> covered(index.entries.size(), 0);
    int64_t collapses = 0;
    for (const FacetUnit& unit : units) {
      EXPECT_GT(unit.cost, 0.0);
      for (int64_t f : unit.facets) {
        ++covered[static_cast<size_t>(f)];
        EXPECT_EQ(index.entries[f].lastLayer() / 4, index.entries[unit.facets.front()].lastLayer() / 4);
        EXPECT_LE(unit.cubeRect[0], index.entries[f].cubeMin[0]);
        EXPECT_GT(unit.cubeRect[3], index.entries[f].cubeMax[1]);
      }
      const FacetUnitResult result = computeFacetUnit(volume, index, unit, options);
      ASSERT_EQ(result.records.size(), unit.facets.size());
      collapses += result.collapses;
      for (const auto& [facetId, record] : result.records) {
        const std::optional<FacetRecord> swept = store.get(facetId);
        ASSERT_TRUE(swept.has_value());
        EXPECT_EQ(encodeFacetRecord(record), encodeFacetRecord(*swept)) << "facet " << facetId;
      }
    }
    EXPECT_EQ(covered, std::vector<int>(index.entries.size(), 1));
    EXPECT_GT(collapses, 0);
  }
  // The unit key names the grouping: another grouping, another file.
  FacetUnit one, two;
  one.facets = {1, 2};
  two.facets = {1, 3};
  EXPECT_NE(one.key(), two.key());
  // The documented hash (docs/formats.md, "Work folder") of the ids' bytes,
  // so that unit files of earlier processes keep their names.
  uint64_t expected = 1469598103934665603ull;
  for (int64_t id : one.facets) {
    for (int k = 0; k < 8; ++k) expected = (expected ^ ((static_cast<uint64_t>(id) >> (8 * k)) & 0xff)) * 1099511628211ull;
  }
  EXPECT_EQ(one.key(), expected);
}

}  // namespace
}  // namespace grainmesh
