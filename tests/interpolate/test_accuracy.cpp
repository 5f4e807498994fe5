#include "grainmesh/interpolate/accuracy.hpp"

#include <gtest/gtest.h>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/memory_volume.hpp"

namespace grainmesh {
namespace {

MemoryVolume volumeOf(Dims dims, const std::vector<int32_t>& labels) {
  VolumeHeader header;
  header.dims = dims;
  header.knownSlices.resize(dims.nz);
  for (int64_t z = 0; z < dims.nz; ++z) header.knownSlices[z] = static_cast<int32_t>(z);
  MemoryVolume volume(header);
  volume.labels() = labels;
  return volume;
}

TEST(InterpolateAccuracy, IdenticalVolumesScorePerfectly) {
  MemoryVolume a = volumeOf({2, 2, 3}, {1, 1, 2, 2, 1, 2, 2, 2, 3, 3, 3, 3});
  MemoryVolume b = volumeOf({2, 2, 3}, a.labels());
  const AccuracyScore score = scoreInterpolation(a, b, {0});
  EXPECT_EQ(score.scoredSlices, 2);
  EXPECT_EQ(score.scoredVoxels, 8);
  EXPECT_DOUBLE_EQ(score.voxelAccuracy, 1.0);
  EXPECT_DOUBLE_EQ(score.meanDice, 1.0);
  EXPECT_EQ(score.regions, 3);  // labels 1, 2 and 3 on slices 1 and 2
}

TEST(InterpolateAccuracy, KnownSlicesAreNotScoredAndDiceIsPerRegion) {
  // Slice 0 (known) differs everywhere and must not count. On slice 1 the
  // truth is {1, 1, 1, 2}, the result {1, 1, 2, 2}.
  MemoryVolume truth = volumeOf({4, 1, 2}, {7, 7, 7, 7, 1, 1, 1, 2});
  MemoryVolume result = volumeOf({4, 1, 2}, {8, 8, 8, 8, 1, 1, 2, 2});
  const AccuracyScore score = scoreInterpolation(result, truth, {0});
  EXPECT_EQ(score.scoredVoxels, 4);
  EXPECT_EQ(score.correctVoxels, 3);
  EXPECT_DOUBLE_EQ(score.voxelAccuracy, 0.75);
  // Dice(1) = 2*2/(3+2) = 0.8, Dice(2) = 2*1/(1+2) = 2/3.
  EXPECT_NEAR(score.meanDice, (0.8 + 2.0 / 3.0) / 2, 1e-12);
  EXPECT_EQ(score.regions, 2);
}

TEST(InterpolateAccuracy, RadiusLimitsTheScoredVoxels) {
  // 5x5 slice, centre (2, 2): radius < 1.5 keeps the centre 3x3 block.
  std::vector<int32_t> labels(50, 4);
  MemoryVolume truth = volumeOf({5, 5, 2}, labels);
  labels[25 + 0] = 5;  // a wrong corner voxel on slice 1
  MemoryVolume result = volumeOf({5, 5, 2}, labels);
  ScoreOptions inner;
  inner.maxRadius = 1.5;
  EXPECT_EQ(scoreInterpolation(result, truth, {0}, inner).scoredVoxels, 9);
  EXPECT_DOUBLE_EQ(scoreInterpolation(result, truth, {0}, inner).voxelAccuracy, 1.0);
  ScoreOptions outer;
  outer.minRadius = 1.5;
  EXPECT_EQ(scoreInterpolation(result, truth, {0}, outer).scoredVoxels, 16);
  EXPECT_DOUBLE_EQ(scoreInterpolation(result, truth, {0}, outer).voxelAccuracy, 15.0 / 16.0);
}

TEST(InterpolateAccuracy, ShapeMismatchIsAnInputError) {
  MemoryVolume a = volumeOf({2, 2, 2}, std::vector<int32_t>(8, 1));
  MemoryVolume b = volumeOf({2, 2, 3}, std::vector<int32_t>(12, 1));
  EXPECT_THROW(scoreInterpolation(a, b, {0}), InputError);
}

TEST(InterpolateAccuracy, SparseViewHidesAllButTheKeptSlices) {
  std::vector<int32_t> labels(2 * 2 * 6);
  for (size_t i = 0; i < labels.size(); ++i) labels[i] = static_cast<int32_t>(i / 4);
  MemoryVolume full = volumeOf({2, 2, 6}, labels);
  full.mutableHeader().hasOptical = false;
  auto view = sparseView(full, {5, 0, 3});
  EXPECT_EQ(view->header().knownSlices, (std::vector<int32_t>{0, 3, 5}));
  std::vector<int32_t> slice(4);
  view->readLabels(3, slice);
  EXPECT_EQ(slice, (std::vector<int32_t>{3, 3, 3, 3}));
  view->readLabels(1, slice);
  EXPECT_EQ(slice, (std::vector<int32_t>(4, kUnknownLabel)));
  EXPECT_THROW(sparseView(full, {0, 6}), InputError);
}

}  // namespace
}  // namespace grainmesh
