#include "grainmesh/interpolate/gap.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "interpolate/interpolate_fixtures.hpp"

namespace grainmesh {
namespace {

using testing::edgeOf;
using testing::makeMovingPlaneGap;

TEST(InterpolateGap, MakeGapHasBothKnownSlicesAndUnknownBetween) {
  const Gap gap = makeGap(5, 4, 10, 14, GreyValues::kPresent, {0.5, 0.5, 2.0});
  EXPECT_EQ(gap.depth(), 5);
  EXPECT_EQ(gap.unknownSlices(), 3);
  EXPECT_EQ(gap.labels.size(), 5u * 20u);
  EXPECT_EQ(gap.grey.size(), gap.labels.size());
  EXPECT_TRUE(std::all_of(gap.labels.begin(), gap.labels.end(), [](int32_t l) { return l == kUnknownLabel; }));
}

TEST(InterpolateGap, NearestCopiesTheCloserSliceAndTiesGoToTheLowerOne) {
  Gap gap = makeMovingPlaneGap(8, 3, 3, 2, 6);  // unknown local slices 1, 2, 3
  solveNearestGap(gap);
  EXPECT_EQ(edgeOf(gap, 1, 0), 2);
  EXPECT_EQ(edgeOf(gap, 2, 1), 2);  // equidistant: the lower slice
  EXPECT_EQ(edgeOf(gap, 3, 2), 6);

  Gap even = makeMovingPlaneGap(8, 3, 2, 2, 6);
  solveNearestGap(even);
  EXPECT_EQ(edgeOf(even, 1, 0), 2);
  EXPECT_EQ(edgeOf(even, 2, 0), 6);
}

TEST(InterpolateGap, DistanceMovesAPlaneLinearly) {
  // The edge moves from x = 10 to x = 20 over 5 steps: 12, 14, 16, 18.
  Gap gap = makeMovingPlaneGap(32, 6, 4, 10, 20);
  solveDistanceGap(gap, 16);
  for (int64_t z = 1; z <= 4; ++z) {
    for (int64_t y = 0; y < 6; ++y) EXPECT_NEAR(edgeOf(gap, z, y), 10 + 2 * z, 1) << "slice " << z;
  }
}

TEST(InterpolateGap, LinearRuleMovesAPlaneLinearly) {
  Gap gap = makeMovingPlaneGap(32, 6, 4, 10, 20);
  solveLinearGap(gap, 16);
  for (int64_t z = 1; z <= 4; ++z) {
    for (int64_t y = 0; y < 6; ++y) EXPECT_NEAR(edgeOf(gap, z, y), 10 + 2 * z, 1) << "slice " << z;
  }
}

TEST(InterpolateGap, KnownSlicesAreNeverWritten) {
  Gap gap = makeMovingPlaneGap(16, 5, 3, 4, 12);
  const std::vector<int32_t> lower(gap.slice(0), gap.slice(0) + gap.sliceVoxels());
  const std::vector<int32_t> upper(gap.slice(4), gap.slice(4) + gap.sliceVoxels());
  for (auto solve : {+[](Gap& g) { solveNearestGap(g); }, +[](Gap& g) { solveDistanceGap(g, 8); },
                     +[](Gap& g) { solveLinearGap(g, 8); }}) {
    solve(gap);
    EXPECT_EQ(std::vector<int32_t>(gap.slice(0), gap.slice(0) + gap.sliceVoxels()), lower);
    EXPECT_EQ(std::vector<int32_t>(gap.slice(4), gap.slice(4) + gap.sliceVoxels()), upper);
  }
}

TEST(InterpolateGap, RegionOfOneSliceOnlyGrowsFromIt) {
  // Label 3, a 6x6 square, exists only in the upper slice: the distance and
  // linear rules let it appear near that slice, never next to the lower one.
  Gap distance = makeGap(20, 20, 0, 5, GreyValues::kAbsent);
  for (int64_t i = 0; i < 400; ++i) {
    distance.slice(0)[i] = 1;
    const int64_t x = i % 20, y = i / 20;
    distance.slice(5)[i] = (x >= 7 && x < 13 && y >= 7 && y < 13) ? 3 : 1;
  }
  Gap linear = distance;
  solveDistanceGap(distance, 8);
  solveLinearGap(linear, 8);
  for (const Gap* gap : {&distance, &linear}) {
    auto countOf = [&](int64_t z) { return std::count(gap->slice(z), gap->slice(z) + 400, 3); };
    EXPECT_EQ(countOf(1), 0);
    EXPECT_GT(countOf(4), 0);
    EXPECT_LE(countOf(4), 36);
    for (int64_t z = 1; z < 4; ++z) EXPECT_LE(countOf(z), countOf(z + 1));
  }
}

TEST(InterpolateGap, LabelsComeFromTheBracketingSlices) {
  Gap gap = makeGap(12, 12, 0, 4, GreyValues::kAbsent);
  for (int64_t i = 0; i < 144; ++i) {
    gap.slice(0)[i] = static_cast<int32_t>((i % 12) / 4);        // 0, 1, 2 in stripes along x
    gap.slice(4)[i] = static_cast<int32_t>(10 + (i / 12) / 6);   // 10, 11 in halves along y
  }
  solveLinearGap(gap, 8);
  const std::set<int32_t> allowed{0, 1, 2, 10, 11};
  for (int64_t z = 1; z <= 3; ++z) {
    for (int64_t i = 0; i < 144; ++i) EXPECT_TRUE(allowed.count(gap.slice(z)[i])) << gap.slice(z)[i];
  }
}

}  // namespace
}  // namespace grainmesh
