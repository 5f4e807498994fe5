#include "grainmesh/interpolate/potts.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "grainmesh/errors.hpp"
#include "interpolate/interpolate_fixtures.hpp"

namespace grainmesh {
namespace {

using testing::edgeOf;
using testing::makeMovingPlaneGap;

// The second gap (known slices 5 and 10) of a small Voronoi case, with grey.
Gap voronoiGap(uint64_t seed = 3) {
  testing::SynthCase synth = testing::makeVoronoiCase({48, 40, 11}, seed);
  Gap gap = makeGap(48, 40, 5, 10, GreyValues::kPresent);
  const int64_t n = gap.sliceVoxels();
  for (int64_t z = 5; z <= 10; ++z) {
    synth.sparse.readOptical(z, std::span<float>(gap.grey.data() + (z - 5) * n, n));
  }
  synth.sparse.readLabels(5, std::span<int32_t>(gap.slice(0), n));
  synth.sparse.readLabels(10, std::span<int32_t>(gap.slice(5), n));
  return gap;
}

std::vector<int32_t> sliceOf(const Gap& gap, int64_t z) {
  return {gap.slice(z), gap.slice(z) + gap.sliceVoxels()};
}

TEST(InterpolatePotts, OnlyUnknownSlicesChange) {
  for (PottsInit init : {PottsInit::kRandom, PottsInit::kBracket, PottsInit::kNearest, PottsInit::kDistance,
                         PottsInit::kLinear}) {
    Gap gap = voronoiGap();
    const auto lower = sliceOf(gap, 0), upper = sliceOf(gap, 5);
    InterpolateOptions options;
    options.init = init;
    options.sweeps = 3;
    solvePottsGap(gap, options);
    EXPECT_EQ(sliceOf(gap, 0), lower) << toString(init);
    EXPECT_EQ(sliceOf(gap, 5), upper) << toString(init);
    for (int64_t z = 1; z <= 4; ++z) {
      for (int32_t label : sliceOf(gap, z)) EXPECT_GE(label, 0) << toString(init);
    }
  }
}

TEST(InterpolatePotts, FrozenVoxelsKeepTheLabelBothSlicesAgreeOn) {
  Gap gap = voronoiGap();
  InterpolateOptions options;
  options.init = PottsInit::kRandom;
  options.sweeps = 4;
  options.freezeAgreement = true;
  solvePottsGap(gap, options);
  const int64_t n = gap.sliceVoxels();
  int64_t agreeing = 0;
  for (int64_t i = 0; i < n; ++i) {
    if (gap.slice(0)[i] != gap.slice(5)[i]) continue;
    ++agreeing;
    for (int64_t z = 1; z <= 4; ++z) ASSERT_EQ(gap.slice(z)[i], gap.slice(0)[i]);
  }
  EXPECT_GT(agreeing, n / 4);
}

TEST(InterpolatePotts, UniformGapConvergesAfterOneQuenchSweep) {
  Gap gap = makeGap(20, 20, 0, 5, GreyValues::kAbsent);
  std::fill(gap.labels.begin(), gap.labels.end(), 7);
  InterpolateOptions options;
  options.init = PottsInit::kRandom;
  options.freezeAgreement = false;
  options.sweeps = 3;
  options.maxQuenchSweeps = 50;
  const PottsGapResult result = solvePottsGap(gap, options);
  EXPECT_EQ(result.gap.constantSweeps, 3);
  EXPECT_EQ(result.gap.quenchSweeps, 1);
  EXPECT_TRUE(result.gap.converged);
  ASSERT_EQ(result.sweeps.size(), 4u);
  for (const SweepStats& sweep : result.sweeps) {
    EXPECT_EQ(sweep.proposals, 0);  // every neighbourhood is uniform: all skipped
    EXPECT_EQ(sweep.accepted, 0);
  }
  EXPECT_TRUE(std::all_of(gap.labels.begin(), gap.labels.end(), [](int32_t l) { return l == 7; }));
}

TEST(InterpolatePotts, QuenchStopsWhenTheChangeRateFallsBelowTheThreshold) {
  Gap gap = voronoiGap();
  InterpolateOptions options;
  options.init = PottsInit::kBracket;
  options.quenchThreshold = 1e-3;
  options.maxQuenchSweeps = 200;
  const PottsGapResult result = solvePottsGap(gap, options);
  ASSERT_FALSE(result.sweeps.empty());
  EXPECT_TRUE(result.gap.converged);
  EXPECT_LT(result.gap.quenchSweeps, 200);
  EXPECT_LT(result.sweeps.back().changeRate(), 1e-3);
  for (size_t k = 0; k + 1 < result.sweeps.size(); ++k) EXPECT_GE(result.sweeps[k].changeRate(), 1e-3);
  // At t = 0 the energy only falls, and voxels with no better label are skipped.
  EXPECT_LT(result.sweeps.back().visited, result.sweeps.front().visited);

  // Threshold 0: quench until a sweep changes nothing.
  Gap exact = voronoiGap();
  options.quenchThreshold = 0;
  const PottsGapResult full = solvePottsGap(exact, options);
  EXPECT_TRUE(full.gap.converged);
  EXPECT_EQ(full.sweeps.back().accepted, 0);
  EXPECT_GT(full.gap.quenchSweeps, result.gap.quenchSweeps);
}

TEST(InterpolatePotts, UnconvergedQuenchIsReported) {
  Gap gap = voronoiGap();
  InterpolateOptions options;
  options.init = PottsInit::kRandom;
  options.quenchThreshold = 0;
  options.maxQuenchSweeps = 1;
  const PottsGapResult result = solvePottsGap(gap, options);
  EXPECT_EQ(result.gap.quenchSweeps, 1);
  EXPECT_FALSE(result.gap.converged);
}

// The AVX2 kernel and the scalar kernel must agree bit for bit, for every
// energy variant (counts, direction weights, grey, fidelity) and temperature.
TEST(InterpolatePotts, VectorAndScalarKernelsAgree) {
  struct Variant {
    NeighbourWeighting weighting;
    OpticalMode optical;
    double fidelity;
    int sweeps;
  };
  const Variant variants[] = {
      {NeighbourWeighting::kUniform, OpticalMode::kNone, 0.0, 4},
      {NeighbourWeighting::kInverseDistance, OpticalMode::kNone, 0.0, 4},
      {NeighbourWeighting::kInverseSquareDistance, OpticalMode::kPositive, 0.0, 4},
      {NeighbourWeighting::kInverseDistance, OpticalMode::kGradient, 2.0, 2},
  };
  for (const Variant& variant : variants) {
    InterpolateOptions options;
    options.neighbourWeighting = variant.weighting;
    options.optical = variant.optical;
    options.initFidelity = variant.fidelity;
    options.sweeps = variant.sweeps;
    options.init = PottsInit::kBracket;
    Gap vector = voronoiGap(), scalar = voronoiGap();
    options.vectorKernel = true;
    const PottsGapResult a = solvePottsGap(vector, options);
    options.vectorKernel = false;
    const PottsGapResult b = solvePottsGap(scalar, options);
    EXPECT_EQ(vector.labels, scalar.labels) << toString(variant.weighting) << " " << toString(variant.optical);
    ASSERT_EQ(a.sweeps.size(), b.sweeps.size());
    for (size_t k = 0; k < a.sweeps.size(); ++k) {
      EXPECT_EQ(a.sweeps[k].accepted, b.sweeps[k].accepted);
      EXPECT_EQ(a.sweeps[k].visited, b.sweeps[k].visited);
    }
  }
}

TEST(InterpolatePotts, SameResultForAnyThreadCountAndTileSize) {
  InterpolateOptions options;
  options.sweeps = 3;
  options.init = PottsInit::kBracket;
  std::vector<std::vector<int32_t>> results;
  for (int threads : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    for (int tile : {8, 40}) {
      options.tileSize = tile;
      Gap gap = voronoiGap();
      solvePottsGap(gap, options);
      results.push_back(gap.labels);
    }
  }
  for (const auto& result : results) EXPECT_EQ(result, results.front());
}

TEST(InterpolatePotts, DifferentSeedsGiveDifferentSamples) {
  InterpolateOptions options;
  options.init = PottsInit::kBracket;
  options.sweeps = 4;
  Gap a = voronoiGap(), b = voronoiGap();
  options.seed = 1;
  solvePottsGap(a, options);
  options.seed = 2;
  solvePottsGap(b, options);
  EXPECT_NE(a.labels, b.labels);
}

TEST(InterpolatePotts, OpticalCoefficientModes) {
  Gap gap = makeGap(8, 4, 0, 2, GreyValues::kPresent);
  for (size_t i = 0; i < gap.grey.size(); ++i) gap.grey[i] = (i % 8) < 4 ? 0.2f : 0.8f;  // a step along x
  InterpolateOptions options;
  options.optical = OpticalMode::kPositive;
  options.opticalWeight = 1.0;
  std::vector<float> u = opticalCoefficient(gap, options);
  ASSERT_EQ(u.size(), gap.grey.size());
  EXPECT_FLOAT_EQ(u[0], 0.2f);
  EXPECT_FLOAT_EQ(u[5], 0.8f);
  options.opticalWeight = 0.5;
  u = opticalCoefficient(gap, options);
  EXPECT_FLOAT_EQ(u[0], 0.6f);
  options.optical = OpticalMode::kInverted;
  options.opticalWeight = 1.0;
  u = opticalCoefficient(gap, options);
  EXPECT_FLOAT_EQ(u[0], 0.8f);
  options.optical = OpticalMode::kGradient;
  u = opticalCoefficient(gap, options);
  EXPECT_FLOAT_EQ(u[0], 1.0f);  // flat grey: no boundary
  EXPECT_LT(u[3], 0.5f);        // at the step
  EXPECT_LT(u[4], 0.5f);
  options.optical = OpticalMode::kNone;
  EXPECT_TRUE(opticalCoefficient(gap, options).empty());
  options.optical = OpticalMode::kAuto;
  EXPECT_EQ(opticalCoefficient(gap, options).size(), gap.grey.size());  // auto = positive with grey

  Gap noGrey = makeGap(8, 4, 0, 2, GreyValues::kAbsent);
  EXPECT_TRUE(opticalCoefficient(noGrey, options).empty());  // auto = none without grey
  options.optical = OpticalMode::kPositive;
  EXPECT_THROW(opticalCoefficient(noGrey, options), ConfigError);
}

// A boundary that stays at x = 15 through the gap although the known slices
// put it at 10 and 20: only the grey image (dark at x = 15) can tell.
TEST(InterpolatePotts, GreyImagePullsTheBoundaryOntoDarkVoxels) {
  auto solve = [](OpticalMode mode) {
    Gap gap = makeMovingPlaneGap(32, 12, 4, 10, 20, true);
    for (int64_t z = 0; z < gap.depth(); ++z) {
      for (int64_t y = 0; y < gap.ny; ++y) {
        for (int64_t x = 0; x < gap.nx; ++x) {
          const double d = std::abs(double(x) - 14.5);
          gap.grey[(z * gap.ny + y) * gap.nx + x] = static_cast<float>(1.0 - std::exp(-d * d / 2));
        }
      }
    }
    InterpolateOptions options;
    options.optical = mode;
    options.sweeps = 8;
    solvePottsGap(gap, options);
    double error = 0;
    for (int64_t z = 1; z <= 4; ++z) {
      for (int64_t y = 0; y < gap.ny; ++y) error += std::abs(double(edgeOf(gap, z, y)) - 15.0);
    }
    return error / (4.0 * double(gap.ny));
  };
  const double withGrey = solve(OpticalMode::kPositive);
  const double without = solve(OpticalMode::kNone);
  EXPECT_LT(withGrey, 1.0);
  EXPECT_GT(without, withGrey + 1.0);
}

TEST(InterpolatePotts, NoGreyKeepsTheLinearlyMovingPlane) {
  Gap gap = makeMovingPlaneGap(32, 12, 4, 10, 20);
  InterpolateOptions options;
  solvePottsGap(gap, options);
  for (int64_t z = 1; z <= 4; ++z) {
    for (int64_t y = 0; y < gap.ny; ++y) EXPECT_NEAR(edgeOf(gap, z, y), 10 + 2 * z, 1);
  }
}

}  // namespace
}  // namespace grainmesh
