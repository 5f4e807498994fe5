// Unit files of distributed runs: round trips, corrupt files, job-array
// shares and the import into the facet store.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <fstream>
#include <numeric>

#include "grainmesh/errors.hpp"
#include "grainmesh/pipeline/work_units.hpp"
#include "interpolate/interpolate_fixtures.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

namespace fs = std::filesystem;

TEST(WorkUnits, AGapUnitRoundTripsAndRefusesAnotherGap) {
  testing::SynthCase synth = testing::makeVoronoiCase({24, 20, 11});
  const std::vector<GapUnit> gaps = interpolationGaps(synth.sparse.header());
  ASSERT_EQ(gaps.size(), 2u);
  const SolvedGap solved = solveInterpolationGap(synth.sparse, gaps[1], InterpolateOptions{});
  testing::ScratchDir scratch;
  const fs::path path = gapUnitPath(scratch.path(), gaps[1]);
  EXPECT_EQ(path.filename(), "gap-5-10.bin");
  writeGapUnit(path, solved);
  Gap read = makeGap(24, 20, 5, 10, GreyValues::kAbsent);
  PottsGapResult potts;
  readGapUnit(path, read, potts);
  for (int64_t z = 1; z + 1 < read.depth(); ++z) {
    EXPECT_TRUE(std::equal(read.slice(z), read.slice(z) + read.sliceVoxels(), solved.gap.slice(z)))
        << z;
  }
  EXPECT_EQ(potts.gap.quenchSweeps, solved.potts.gap.quenchSweeps);
  ASSERT_EQ(potts.sweeps.size(), solved.potts.sweeps.size());
  EXPECT_EQ(potts.sweeps.back().accepted, solved.potts.sweeps.back().accepted);
  Gap other = makeGap(24, 20, 0, 5, GreyValues::kAbsent);
  EXPECT_THROW(readGapUnit(path, other, potts), InputError);
  fs::resize_file(path, fs::file_size(path) - 3);
  EXPECT_THROW(readGapUnit(path, read, potts), InputError);
}

FacetUnit sampleUnit() {
  FacetUnit unit;
  unit.facets = {3, 5};
  return unit;
}

FacetUnitFile sampleFacetUnit() {
  FacetUnitFile unit;
  unit.key = sampleUnit().key();
  unit.rank = 2;
  FacetRecord record;
  record.mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  record.mesh.vertexIds = {11, 12, 13};
  record.mesh.triangles = {{0, 1, 2}};
  record.mesh.triangleLabels = {{-1, 4}};
  record.hookFlags = {1};
  record.inputTriangles = 9;
  unit.result.records.emplace_back(3, record);
  unit.result.records.emplace_back(5, FacetRecord{});
  unit.result.collapses = 4;
  unit.result.seconds = 0.25;
  return unit;
}

TEST(WorkUnits, AFacetUnitRoundTripsAndACorruptOneIsAnInputError) {
  testing::ScratchDir scratch;
  const FacetUnitFile unit = sampleFacetUnit();
  const fs::path path = facetUnitPath(scratch.path(), sampleUnit());
  EXPECT_EQ(path.filename(), fmt::format("facets-{:016x}.bin", sampleUnit().key()));
  writeFacetUnit(path, unit);
  const FacetUnitFile read = readFacetUnit(path);
  EXPECT_EQ(read.key, sampleUnit().key());
  EXPECT_EQ(read.rank, 2);
  EXPECT_EQ(read.result.collapses, 4);
  EXPECT_DOUBLE_EQ(read.result.seconds, 0.25);
  ASSERT_EQ(read.result.records.size(), 2u);
  EXPECT_EQ(read.result.records[0].first, 3);
  EXPECT_EQ(encodeFacetRecord(read.result.records[0].second),
            encodeFacetRecord(unit.result.records[0].second));
  EXPECT_TRUE(read.result.records[1].second.mesh.triangles.empty());
  std::ofstream(scratch / "bad.bin") << "GMGAPU01 not a facet unit";
  EXPECT_THROW(readFacetUnit(scratch / "bad.bin"), InputError);
  fs::resize_file(path, fs::file_size(path) - 1);
  EXPECT_THROW(readFacetUnit(path), InputError);
  EXPECT_THROW(readFacetUnit(scratch / "missing.bin"), InputError);
}

TEST(WorkUnits, SharesSplitTheUnitsOnceEachWithBalancedCost) {
  std::vector<double> costs;
  for (int i = 0; i < 40; ++i) costs.push_back(1.0 + (i * 37 % 11));
  std::vector<int> seen(costs.size(), 0);
  std::vector<double> load;
  for (int share = 0; share < 3; ++share) {
    double sum = 0;
    for (int64_t unit : shareOfUnits(costs, share, 3)) {
      ++seen[static_cast<size_t>(unit)];
      sum += costs[static_cast<size_t>(unit)];
    }
    load.push_back(sum);
  }
  EXPECT_EQ(seen, std::vector<int>(costs.size(), 1));
  const double most = *std::max_element(load.begin(), load.end());
  const double least = *std::min_element(load.begin(), load.end());
  EXPECT_LE(most - least, 11.0);  // within the largest unit
  EXPECT_THROW(shareOfUnits(costs, 3, 3), ConfigError);
  EXPECT_THROW(shareOfUnits(costs, 0, 0), ConfigError);
}

TEST(WorkUnits, ImportMovesEveryUnitFileIntoTheStoreAndChecksIds) {
  testing::ScratchDir scratch;
  const FacetUnitFile unit = sampleFacetUnit();
  writeFacetUnit(facetUnitPath(scratch.path(), sampleUnit()), unit);
  FacetStore store(scratch / "store");
  const FacetImportStats stats = importFacetUnits(scratch.path(), 6, store);
  EXPECT_EQ(stats.units, 1);
  EXPECT_EQ(stats.unitRanks, std::vector<int>{2});
  EXPECT_EQ(stats.facets.midpointTriangles, 9);
  EXPECT_EQ(stats.facets.hookTriangles, 1);
  EXPECT_EQ(store.ids(), (std::vector<int64_t>{3, 5}));
  EXPECT_FALSE(fs::exists(facetUnitPath(scratch.path(), sampleUnit())));
  EXPECT_EQ(importFacetUnits(scratch.path(), 6, store).units, 0);  // nothing left
  // A facet id the index does not have: another volume's work folder.
  writeFacetUnit(facetUnitPath(scratch.path(), sampleUnit()), unit);
  EXPECT_THROW(importFacetUnits(scratch.path(), 5, store), InputError);
}

}  // namespace
}  // namespace grainmesh
