#include "grainmesh/extract/facet_index.hpp"

#include <gtest/gtest.h>

#include <map>
#include <set>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/volume/synth.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::synthVolume;

TEST(FacetIndex, TwoBoxesHaveThreePairsAndTheirExtents) {
  VolumeHeader header;
  header.dims = {4, 3, 2};
  header.knownSlices = {0, 1};
  MemoryVolume volume(header);
  for (int64_t z = 0; z < 2; ++z)
    for (int64_t y = 0; y < 3; ++y)
      for (int64_t x = 0; x < 4; ++x) volume.label(x, y, z) = x < 2 ? 5 : 9;
  const FacetIndex index = buildFacetIndex(volume);
  ASSERT_EQ(index.entries.size(), 3u);
  EXPECT_EQ(index.entries[0].labels, (std::array<int32_t, 2>{-1, 5}));
  EXPECT_EQ(index.entries[1].labels, (std::array<int32_t, 2>{-1, 9}));
  EXPECT_EQ(index.entries[2].labels, (std::array<int32_t, 2>{5, 9}));
  // 5|9 touch only in the cubes with min corner x = 1 (columns x = 1, 2),
  // every y and z cube of the padded grid: y -1..2, z -1..1.
  const FacetIndexEntry& inner = index.entries[2];
  EXPECT_EQ(inner.cubeMin, (std::array<int64_t, 3>{1, -1, -1}));
  EXPECT_EQ(inner.cubeMax, (std::array<int64_t, 3>{1, 2, 1}));
  EXPECT_EQ(inner.cubes, 4 * 3);
  EXPECT_EQ(inner.firstLayer(), 0);
  EXPECT_EQ(inner.lastLayer(), 2);
  EXPECT_EQ(index.find(5, 9), 2);
  EXPECT_EQ(index.find(9, 5), -1);
  EXPECT_EQ(index.find(5, 6), -1);
}

TEST(FacetIndex, CoversEveryTriangleOfTheMidpointSurfaceInItsLayers) {
  MemoryVolume volume = synthVolume(SynthShape::kVoronoi, {24, 20, 14}, 12);
  const FacetIndex index = buildFacetIndex(volume, FacetIndexOptions{.slicesPerRead = 3});
  const Dims dims = volume.header().dims;
  std::set<std::array<int32_t, 2>> pairsWithTriangles;
  for (int64_t layer = 0; layer <= dims.nz; ++layer) {
    ExtractOptions options;
    options.layerBegin = layer;
    options.layerEnd = layer + 1;
    const ExtractResult piece = extractMidpointSurface(volume, options);
    for (const auto& labels : piece.mesh.triangleLabels) {
      const int64_t facet = index.find(labels[0], labels[1]);
      ASSERT_GE(facet, 0) << labels[0] << "|" << labels[1];
      EXPECT_GE(layer, index.entries[facet].firstLayer());
      EXPECT_LE(layer, index.entries[facet].lastLayer());
      pairsWithTriangles.insert(labels);
    }
  }
  // Pairs meeting only across a cube's body diagonal have no triangles; all
  // others do.
  EXPECT_GE(index.entries.size(), pairsWithTriangles.size());
  EXPECT_LE(index.entries.size(), pairsWithTriangles.size() + pairsWithTriangles.size() / 5);
}

TEST(FacetIndex, UnknownLabelsAreRejected) {
  VolumeHeader header;
  header.dims = {3, 3, 2};
  header.knownSlices = {0};
  MemoryVolume volume(header);
  for (int64_t y = 0; y < 3; ++y)
    for (int64_t x = 0; x < 3; ++x) volume.label(x, y, 1) = kUnknownLabel;
  EXPECT_THROW(buildFacetIndex(volume), InputError);
}

}  // namespace
}  // namespace grainmesh
