#include "grainmesh/volume/synth.hpp"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <tuple>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

struct Generated {
  SynthResult result;
  MemoryVolume truth;
  std::optional<MemoryVolume> sparse;
};

Generated generate(const SynthOptions& options) {
  MemoryVolume truth(synthHeader(options));
  std::optional<MemoryVolume> sparse;
  if (options.keepEvery > 0) sparse.emplace(synthSparseHeader(options));
  SynthResult result = synthesize(options, truth, sparse ? &*sparse : nullptr);
  return {std::move(result), std::move(truth), std::move(sparse)};
}

SynthOptions voronoiOptions(Dims dims, int64_t grains, uint64_t seed) {
  SynthOptions options;
  options.shape = SynthShape::kVoronoi;
  options.dims = dims;
  options.grains = grains;
  options.seed = seed;
  return options;
}

int64_t distinctRegions(const MemoryVolume& volume) {
  std::set<int32_t> labels;
  for (int32_t label : volume.labels()) {
    if (label >= 0) labels.insert(label);
  }
  return static_cast<int64_t>(labels.size());
}

// Label at (x, y, z) with the void outside the volume.
int32_t labelOrVoid(const MemoryVolume& volume, int64_t x, int64_t y, int64_t z) {
  const Dims& d = volume.header().dims;
  if (x < 0 || y < 0 || z < 0 || x >= d.nx || y >= d.ny || z >= d.nz) return kVoidLabel;
  return volume.label(x, y, z);
}

// Label pairs (a < b) that touch across a voxel face, the void included.
std::set<std::pair<int32_t, int32_t>> touchingPairs(const MemoryVolume& volume) {
  const Dims& d = volume.header().dims;
  std::set<std::pair<int32_t, int32_t>> pairs;
  for (int64_t z = -1; z < d.nz; ++z) {
    for (int64_t y = -1; y < d.ny; ++y) {
      for (int64_t x = -1; x < d.nx; ++x) {
        const int32_t a = labelOrVoid(volume, x, y, z);
        const int32_t next[3] = {labelOrVoid(volume, x + 1, y, z), labelOrVoid(volume, x, y + 1, z),
                                 labelOrVoid(volume, x, y, z + 1)};
        for (const int32_t b : next) {
          if (a != b) pairs.insert({std::min(a, b), std::max(a, b)});
        }
      }
    }
  }
  return pairs;
}

TEST(Synth, ShapeNamesRoundTripAndUnknownNamesAreConfigErrors) {
  for (SynthShape shape : {SynthShape::kSphere, SynthShape::kSphereBoxes, SynthShape::kSpiral, SynthShape::kVoronoi}) {
    EXPECT_EQ(parseSynthShape(synthShapeName(shape)), shape);
  }
  EXPECT_THROW(parseSynthShape("cube"), ConfigError);
  EXPECT_EQ(synthDefaultDims(SynthShape::kSphere), (Dims{32, 32, 32}));
  EXPECT_EQ(synthDefaultDims(SynthShape::kSphereBoxes), (Dims{64, 64, 64}));
  EXPECT_EQ(synthDefaultDims(SynthShape::kSpiral), (Dims{128, 128, 128}));
}

TEST(Synth, HeaderUsesDefaultsAndListsEverySliceAsKnown) {
  SynthOptions options;
  options.shape = SynthShape::kSpiral;
  options.spacing = {0.5, 0.5, 2.0};
  const VolumeHeader header = synthHeader(options);
  EXPECT_EQ(header.dims, (Dims{128, 128, 128}));
  EXPECT_TRUE(header.fullySegmented());
  EXPECT_TRUE(header.hasOptical);
  EXPECT_EQ(header.spacing, (std::array<double, 3>{0.5, 0.5, 2.0}));
  options.optical = false;
  EXPECT_FALSE(synthHeader(options).hasOptical);
}

TEST(Synth, SparseKnownSlicesBracketTheStack) {
  EXPECT_EQ(sparseKnownSlices(10, 3), (std::vector<int32_t>{0, 3, 6, 9}));
  EXPECT_EQ(sparseKnownSlices(11, 3), (std::vector<int32_t>{0, 3, 6, 9, 10}));
  EXPECT_EQ(sparseKnownSlices(1, 5), (std::vector<int32_t>{0}));
  EXPECT_EQ(sparseKnownSlices(4, 1), (std::vector<int32_t>{0, 1, 2, 3}));
  EXPECT_EQ(sparseKnownSlices(4, 9), (std::vector<int32_t>{0, 3}));
  EXPECT_THROW(sparseKnownSlices(4, 0), ConfigError);
  EXPECT_EQ(synthSparsePath("out/v.h5"), std::filesystem::path("out/v.sparse.h5"));
  EXPECT_EQ(synthSparsePath("v.vdb"), std::filesystem::path("v.sparse.vdb"));
}

TEST(Synth, SameSeedGivesIdenticalVolumesAndOtherSeedsDiffer) {
  const SynthOptions options = voronoiOptions({40, 30, 12}, 50, 3);
  Generated a = generate(options);
  Generated b = generate(options);
  EXPECT_EQ(a.truth.labels(), b.truth.labels());
  EXPECT_EQ(a.truth.optical(), b.truth.optical());

  Generated c = generate(voronoiOptions({40, 30, 12}, 50, 4));
  EXPECT_NE(a.truth.labels(), c.truth.labels());
  EXPECT_NE(a.truth.optical(), c.truth.optical());

  // The noise of the analytic shapes follows the seed too; their labels do not.
  SynthOptions sphere;
  sphere.shape = SynthShape::kSphere;
  sphere.seed = 1;
  Generated s1 = generate(sphere);
  sphere.seed = 2;
  Generated s2 = generate(sphere);
  EXPECT_EQ(s1.truth.labels(), s2.truth.labels());
  EXPECT_NE(s1.truth.optical(), s2.truth.optical());
}

TEST(Synth, ResultsDoNotDependOnTheThreadCount) {
  for (SynthOptions options : {voronoiOptions({48, 40, 19}, 80, 11), SynthOptions{}}) {
    if (options.shape != SynthShape::kVoronoi) {
      options.shape = SynthShape::kSpiral;
      options.dims = {32, 30, 20};
    }
    std::optional<Generated> one, two;
    tbb::task_arena(1).execute([&] { one.emplace(generate(options)); });
    tbb::task_arena(2).execute([&] { two.emplace(generate(options)); });
    EXPECT_EQ(one->truth.labels(), two->truth.labels()) << synthShapeName(options.shape);
    EXPECT_EQ(one->truth.optical(), two->truth.optical()) << synthShapeName(options.shape);
    EXPECT_EQ(one->result.regions, two->result.regions);
  }
}

TEST(Synth, SparseOutputKeepsEveryKthSliceAndTheLast) {
  SynthOptions options = voronoiOptions({16, 12, 11}, 20, 5);
  options.keepEvery = 4;
  Generated g = generate(options);
  ASSERT_TRUE(g.sparse);
  const std::vector<int32_t> expected{0, 4, 8, 10};
  EXPECT_EQ(g.result.sparseHeader.knownSlices, expected);
  EXPECT_EQ(g.sparse->header().knownSlices, expected);
  EXPECT_TRUE(g.result.header.fullySegmented());
  const Dims& d = g.truth.header().dims;
  for (int64_t z = 0; z < d.nz; ++z) {
    const bool known = std::find(expected.begin(), expected.end(), z) != expected.end();
    for (int64_t y = 0; y < d.ny; ++y) {
      for (int64_t x = 0; x < d.nx; ++x) {
        const int32_t sparseLabel = g.sparse->label(x, y, z);
        if (known) {
          ASSERT_EQ(sparseLabel, g.truth.label(x, y, z)) << x << "," << y << "," << z;
        } else {
          ASSERT_EQ(sparseLabel, kUnknownLabel) << x << "," << y << "," << z;
        }
      }
    }
  }
  // The optical guide is complete in both files.
  EXPECT_EQ(g.truth.optical(), g.sparse->optical());
}

TEST(Synth, EachShapeHasItsRegionCount) {
  SynthOptions options;
  options.shape = SynthShape::kSphere;
  Generated sphere = generate(options);
  EXPECT_EQ(sphere.truth.header().dims, (Dims{32, 32, 32}));
  EXPECT_EQ(sphere.result.regions, 2);
  EXPECT_EQ(distinctRegions(sphere.truth), 2);

  options.shape = SynthShape::kSphereBoxes;
  options.dims = {32, 32, 32};
  Generated boxes = generate(options);
  EXPECT_EQ(boxes.result.regions, 3);
  EXPECT_EQ(distinctRegions(boxes.truth), 3);

  options.shape = SynthShape::kSpiral;
  options.dims = {48, 48, 24};
  Generated spiral = generate(options);
  EXPECT_EQ(spiral.result.regions, 5);
  EXPECT_EQ(distinctRegions(spiral.truth), 5);

  // More seeds than fit: some own no voxel and do not count as regions.
  Generated voronoi = generate(voronoiOptions({12, 10, 6}, 300, 9));
  EXPECT_EQ(voronoi.result.regions, distinctRegions(voronoi.truth));
  EXPECT_LT(voronoi.result.regions, 300);
  EXPECT_GT(voronoi.result.regions, 100);
  const auto [low, high] = std::minmax_element(voronoi.truth.labels().begin(), voronoi.truth.labels().end());
  EXPECT_GE(*low, 0);
  EXPECT_LT(*high, 300);

  Generated few = generate(voronoiOptions({30, 30, 30}, 7, 9));
  EXPECT_EQ(few.result.regions, 7);
}

TEST(Synth, SphereHasTheCalibratedRadius) {
  SynthOptions options;
  options.shape = SynthShape::kSphere;
  options.optical = false;
  Generated g = generate(options);
  // Radius 9.9 around (15.5, 15.5, 15.5): the voxel count of that ball.
  int64_t expected = 0;
  for (int z = 0; z < 32; ++z)
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 32; ++x)
        expected += (x - 15.5) * (x - 15.5) + (y - 15.5) * (y - 15.5) + (z - 15.5) * (z - 15.5) <= 9.9 * 9.9;
  EXPECT_EQ(std::count(g.truth.labels().begin(), g.truth.labels().end(), 1), expected);
  EXPECT_EQ(g.truth.label(15, 15, 15), 1);
  EXPECT_EQ(g.truth.label(0, 0, 0), 0);
}

// Fig. 3: with the void, the boundary surface has six facets, four edges and
// two vertices. Checked on the voxels: every pair of the four regions touches,
// each region is connected, the 2x2x2 dual cells holding three labels form one
// connected chain per triple (the edges), and those holding all four form two
// clusters (the vertices).
TEST(Synth, SphereBoxesHaveTheTopologyOfFigure3) {
  SynthOptions options;
  options.shape = SynthShape::kSphereBoxes;
  options.optical = false;
  Generated g = generate(options);
  const MemoryVolume& v = g.truth;
  const Dims& d = v.header().dims;
  ASSERT_EQ(d, (Dims{64, 64, 64}));

  const std::set<std::pair<int32_t, int32_t>> expectedPairs{{-1, 0}, {-1, 1}, {-1, 2}, {0, 1}, {0, 2}, {1, 2}};
  EXPECT_EQ(touchingPairs(v), expectedPairs);

  // Each region is one 6-connected piece.
  for (int32_t label = 0; label < 3; ++label) {
    std::vector<char> seen(v.labels().size(), 0);
    const auto first = std::find(v.labels().begin(), v.labels().end(), label) - v.labels().begin();
    std::vector<int64_t> stack{first};
    seen[first] = 1;
    int64_t reached = 0;
    while (!stack.empty()) {
      const int64_t i = stack.back();
      stack.pop_back();
      ++reached;
      const int64_t x = i % d.nx, y = (i / d.nx) % d.ny, z = i / (d.nx * d.ny);
      const int64_t steps[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
      for (const auto& s : steps) {
        const int64_t nx = x + s[0], ny = y + s[1], nz = z + s[2];
        if (labelOrVoid(v, nx, ny, nz) != label) continue;
        const int64_t j = (nz * d.ny + ny) * d.nx + nx;
        if (!seen[j]) {
          seen[j] = 1;
          stack.push_back(j);
        }
      }
    }
    EXPECT_EQ(reached, std::count(v.labels().begin(), v.labels().end(), label)) << "label " << label;
  }

  // Dual cells (corner at voxel (x, y, z), spanning +1 on each axis) by label set.
  std::map<std::set<int32_t>, std::set<std::tuple<int64_t, int64_t, int64_t>>> junctions;
  for (int64_t z = -1; z < d.nz; ++z) {
    for (int64_t y = -1; y < d.ny; ++y) {
      for (int64_t x = -1; x < d.nx; ++x) {
        std::set<int32_t> labels;
        for (int c = 0; c < 8; ++c) labels.insert(labelOrVoid(v, x + (c & 1), y + (c >> 1 & 1), z + (c >> 2)));
        if (labels.size() >= 3) junctions[labels].insert({x, y, z});
      }
    }
  }
  auto clusters = [](const std::set<std::tuple<int64_t, int64_t, int64_t>>& cells) {
    std::set<std::tuple<int64_t, int64_t, int64_t>> left = cells;
    int count = 0;
    while (!left.empty()) {
      ++count;
      std::vector<std::tuple<int64_t, int64_t, int64_t>> stack{*left.begin()};
      left.erase(left.begin());
      while (!stack.empty()) {
        const auto [x, y, z] = stack.back();
        stack.pop_back();
        for (int dz = -1; dz <= 1; ++dz)
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              auto it = left.find({x + dx, y + dy, z + dz});
              if (it == left.end()) continue;
              stack.push_back(*it);
              left.erase(it);
            }
      }
    }
    return count;
  };
  const std::vector<std::set<int32_t>> triples{{0, 1, 2}, {-1, 0, 1}, {-1, 0, 2}, {-1, 1, 2}};
  std::set<std::set<int32_t>> expectedSets(triples.begin(), triples.end());
  expectedSets.insert({-1, 0, 1, 2});
  std::set<std::set<int32_t>> foundSets;
  for (const auto& [labels, cells] : junctions) foundSets.insert(labels);
  EXPECT_EQ(foundSets, expectedSets);
  // An edge's chain includes the vertex cells at its two ends.
  const auto& vertexCells = junctions[{-1, 0, 1, 2}];
  for (const auto& triple : triples) {
    std::set<std::tuple<int64_t, int64_t, int64_t>> chain = junctions[triple];
    chain.insert(vertexCells.begin(), vertexCells.end());
    EXPECT_EQ(clusters(chain), 1) << "edge " << *triple.begin() << "," << *std::next(triple.begin()) << ","
                                  << *triple.rbegin();
  }
  EXPECT_EQ(clusters(vertexCells), 2);
}

// Exact nearest-seed labels and bisector distances against brute force, with
// anisotropic spacing.
void expectVoronoiMatchesBruteForce(Dims dims, int64_t grains, std::array<double, 3> spacing) {
  SynthOptions options = voronoiOptions(dims, grains, 21);
  options.spacing = spacing;
  options.opticalNoise = 0.0;
  options.boundaryWidth = 1.5;
  Generated g = generate(options);
  const auto seeds = voronoiSeeds(options);
  ASSERT_EQ(static_cast<int64_t>(seeds.size()), grains);
  const double smallest = std::min({spacing[0], spacing[1], spacing[2]});
  const double scale[3] = {spacing[0] / smallest, spacing[1] / smallest, spacing[2] / smallest};
  auto distance2 = [&](const std::array<double, 3>& p, const std::array<double, 3>& s) {
    double sum = 0;
    for (int a = 0; a < 3; ++a) sum += (p[a] - s[a]) * (p[a] - s[a]) * scale[a] * scale[a];
    return sum;
  };
  const Dims& d = g.truth.header().dims;
  const double cap = 4.0 * options.boundaryWidth;
  for (int64_t z = 0; z < d.nz; ++z) {
    for (int64_t y = 0; y < d.ny; ++y) {
      for (int64_t x = 0; x < d.nx; ++x) {
        const std::array<double, 3> p{double(x), double(y), double(z)};
        size_t best = 0;
        for (size_t i = 1; i < seeds.size(); ++i) {
          if (distance2(p, seeds[i]) < distance2(p, seeds[best])) best = i;
        }
        const int32_t label = g.truth.label(x, y, z);
        ASSERT_GE(label, 0);
        ASSERT_LT(label, grains);
        ASSERT_NEAR(distance2(p, seeds[label]), distance2(p, seeds[best]), 1e-9) << x << "," << y << "," << z;
        double toPlane = cap;
        for (size_t j = 0; j < seeds.size(); ++j) {
          if (j == best) continue;
          const double separation = std::sqrt(distance2(seeds[j], seeds[best]));
          toPlane = std::min(toPlane, (distance2(p, seeds[j]) - distance2(p, seeds[best])) / (2 * separation));
        }
        const double grey = 1.0 - std::exp(-toPlane * toPlane / (2 * 1.5 * 1.5));
        ASSERT_NEAR(g.truth.grey(x, y, z), grey, 1e-5) << x << "," << y << "," << z;
      }
    }
  }
}

TEST(Synth, VoronoiMatchesBruteForce) {
  expectVoronoiMatchesBruteForce({20, 16, 10}, 30, {1.0, 1.0, 2.5});
  expectVoronoiMatchesBruteForce({30, 24, 12}, 250, {1.0, 1.0, 1.0});
  expectVoronoiMatchesBruteForce({9, 40, 7}, 12, {0.5, 2.0, 1.0});
  expectVoronoiMatchesBruteForce({6, 5, 4}, 1, {1.0, 1.0, 1.0});
}

// Voxels whose (2r+1)^3 neighbourhood lies inside the volume and holds one
// label only (separable running min and max of the labels).
std::vector<char> uniformNeighbourhoods(const MemoryVolume& volume, int r) {
  const Dims& d = volume.header().dims;
  std::vector<int32_t> low = volume.labels(), high = volume.labels();
  const int64_t stride[3] = {1, d.nx, d.nx * d.ny};
  const int64_t extent[3] = {d.nx, d.ny, d.nz};
  std::vector<char> inside(low.size(), 1);
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<int32_t> nextLow = low, nextHigh = high;
    for (int64_t i = 0; i < static_cast<int64_t>(low.size()); ++i) {
      const int64_t c = (i / stride[axis]) % extent[axis];
      if (c < r || c >= extent[axis] - r) {
        inside[i] = 0;
        continue;
      }
      for (int k = -r; k <= r; ++k) {
        nextLow[i] = std::min(nextLow[i], low[i + k * stride[axis]]);
        nextHigh[i] = std::max(nextHigh[i], high[i + k * stride[axis]]);
      }
    }
    low.swap(nextLow);
    high.swap(nextHigh);
  }
  std::vector<char> uniform(low.size());
  for (size_t i = 0; i < low.size(); ++i) uniform[i] = inside[i] && low[i] == high[i];
  return uniform;
}

TEST(Synth, OpticalIsInUnitRangeAndDarkerOnBoundaries) {
  std::vector<SynthOptions> cases(4);
  cases[0].shape = SynthShape::kSphere;
  cases[1].shape = SynthShape::kSphereBoxes;
  cases[1].dims = {32, 32, 32};
  cases[2].shape = SynthShape::kSpiral;
  cases[2].dims = {64, 64, 128};  // arms ~6 voxels wide, tilted by the rotation in z
  cases[3] = voronoiOptions({40, 40, 20}, 20, 2);
  for (SynthOptions& options : cases) {
    options.opticalNoise = 0.1;
    Generated g = generate(options);
    const MemoryVolume& v = g.truth;
    const Dims& d = v.header().dims;
    const std::vector<char> interior = uniformNeighbourhoods(v, 2);
    double boundarySum = 0, interiorSum = 0;
    int64_t boundaryCount = 0, interiorCount = 0;
    for (int64_t z = 0; z < d.nz; ++z) {
      for (int64_t y = 0; y < d.ny; ++y) {
        for (int64_t x = 0; x < d.nx; ++x) {
          const float grey = g.truth.grey(x, y, z);
          ASSERT_GE(grey, 0.0f);
          ASSERT_LE(grey, 1.0f);
          const int32_t label = v.label(x, y, z);
          bool boundary = false;
          for (const int32_t other : {labelOrVoid(v, x + 1, y, z), labelOrVoid(v, x - 1, y, z), labelOrVoid(v, x, y + 1, z),
                                      labelOrVoid(v, x, y - 1, z), labelOrVoid(v, x, y, z + 1), labelOrVoid(v, x, y, z - 1)}) {
            boundary = boundary || (other != kVoidLabel && other != label);
          }
          if (boundary) {
            boundarySum += grey;
            ++boundaryCount;
          } else if (interior[(z * d.ny + y) * d.nx + x]) {
            interiorSum += grey;
            ++interiorCount;
          }
        }
      }
    }
    ASSERT_GT(boundaryCount, 0) << synthShapeName(options.shape);
    ASSERT_GT(interiorCount, 0) << synthShapeName(options.shape);
    EXPECT_LT(boundarySum / boundaryCount + 0.4, interiorSum / interiorCount) << synthShapeName(options.shape);
    EXPECT_GT(interiorSum / interiorCount, 0.85) << synthShapeName(options.shape);
  }
}

TEST(Synth, WithoutOpticalOnlyLabelsAreWritten) {
  SynthOptions options = voronoiOptions({10, 10, 5}, 4, 1);
  options.optical = false;
  options.keepEvery = 2;
  Generated g = generate(options);
  EXPECT_FALSE(g.truth.header().hasOptical);
  EXPECT_FALSE(g.sparse->header().hasOptical);
  EXPECT_EQ(g.result.regions, distinctRegions(g.truth));
}

TEST(Synth, BadOptionsAreConfigErrors) {
  auto expectConfigError = [](const SynthOptions& options) {
    EXPECT_THROW(synthHeader(options), ConfigError);
    MemoryVolume sink(VolumeHeader{});
    EXPECT_THROW(synthesize(options, sink, nullptr), ConfigError);
  };
  SynthOptions zero = voronoiOptions({0, 10, 10}, 5, 1);
  expectConfigError(zero);
  expectConfigError(voronoiOptions({10, -1, 10}, 5, 1));
  expectConfigError(voronoiOptions({10, 10, 10}, 0, 1));
  expectConfigError(voronoiOptions({10, 10, 10}, 1001, 1));  // more grains than voxels
  SynthOptions spacing = voronoiOptions({10, 10, 10}, 5, 1);
  spacing.spacing = {1.0, 0.0, 1.0};
  expectConfigError(spacing);
  SynthOptions keep = voronoiOptions({10, 10, 10}, 5, 1);
  keep.keepEvery = -1;
  expectConfigError(keep);
  SynthOptions noise = voronoiOptions({10, 10, 10}, 5, 1);
  noise.opticalNoise = -0.5;
  expectConfigError(noise);
  SynthOptions width = voronoiOptions({10, 10, 10}, 5, 1);
  width.boundaryWidth = 0.0;
  expectConfigError(width);

  // A sparse writer needs keepEvery >= 1.
  const SynthOptions ok = voronoiOptions({10, 10, 10}, 5, 1);
  MemoryVolume truth(synthHeader(ok)), sparse(synthHeader(ok));
  EXPECT_THROW(synthesize(ok, truth, &sparse), ConfigError);
}

// ---- CLI ---------------------------------------------------------------------

TEST(SynthCli, WritesGroundTruthAndSparseFileBesideIt) {
  testing::ScratchDir dir;
  const auto out = dir / "s.h5";
  const auto result = testing::runCli("-q synth sphere --size 16x14x12 --keep-every 4 --seed 3 -o " + out.string());
  ASSERT_EQ(result.exitCode, 0) << result.output;
  auto truth = openVolumeReader(out);
  auto sparse = openVolumeReader(dir / "s.sparse.h5");
  EXPECT_EQ(truth->header().dims, (Dims{16, 14, 12}));
  EXPECT_TRUE(truth->header().fullySegmented());
  EXPECT_TRUE(truth->header().hasOptical);
  EXPECT_EQ(sparse->header().knownSlices, (std::vector<int32_t>{0, 4, 8, 11}));
  EXPECT_TRUE(sparse->header().hasOptical);

  // The files hold what the library generates.
  SynthOptions options;
  options.shape = SynthShape::kSphere;
  options.dims = {16, 14, 12};
  options.seed = 3;
  options.keepEvery = 4;
  Generated g = generate(options);
  MemoryVolume fromTruth = MemoryVolume::readAll(*truth);
  const MemoryVolume fromSparse = MemoryVolume::readAll(*sparse);
  EXPECT_EQ(fromTruth.labels(), g.truth.labels());
  EXPECT_EQ(fromSparse.labels(), g.sparse->labels());
  EXPECT_EQ(fromTruth.optical(), g.truth.optical());
}

TEST(SynthCli, VdbOutputAndNoOptical) {
  testing::ScratchDir dir;
  const auto out = dir / "v.vdb";
  const auto result = testing::runCli("-q synth voronoi --size 12x10x7 --grains 6 --keep-every 3 --no-optical "
                                      "--spacing 1,1,4 -o " + out.string());
  ASSERT_EQ(result.exitCode, 0) << result.output;
  ASSERT_TRUE(std::filesystem::exists(dir / "v.sparse.vdb"));
  auto truth = openVolumeReader(out);
  EXPECT_FALSE(truth->header().hasOptical);
  EXPECT_EQ(truth->header().spacing, (std::array<double, 3>{1.0, 1.0, 4.0}));
  EXPECT_EQ(openVolumeReader(dir / "v.sparse.vdb")->header().knownSlices, (std::vector<int32_t>{0, 3, 6}));
}

TEST(SynthCli, BadArgumentsExitWithUsageCodeAndWriteNothing) {
  testing::ScratchDir dir;
  const std::string out = " -o " + (dir / "x.h5").string();
  const std::vector<std::string> cases{
      "synth cube" + out,
      "synth sphere --size 0x16x16" + out,
      "synth sphere --size 16x16" + out,
      "synth sphere --size 16xAx16" + out,
      "synth voronoi --grains 0" + out,
      "synth voronoi --size 4x4x4 --grains 65" + out,
      "synth sphere --keep-every 0" + out,
      "synth sphere --keep-every -2" + out,
      "synth sphere --spacing 1,0,1" + out,
      "synth sphere --spacing 1,1" + out,
      "synth sphere --noise -1" + out,
      "synth sphere -o " + (dir / "x.xyz").string(),
      "synth sphere",
  };
  for (const std::string& args : cases) {
    const auto result = testing::runCli(args);
    EXPECT_EQ(result.exitCode, 2) << args << "\n" << result.output;
    EXPECT_TRUE(std::filesystem::is_empty(dir.path())) << args;
  }
}

TEST(SynthCli, UnwritableOutputFailsWithoutLeavingFiles) {
  testing::ScratchDir dir;
  const auto result = testing::runCli("-q synth sphere --keep-every 2 -o " + (dir / "missing" / "s.h5").string());
  EXPECT_EQ(result.exitCode, 4) << result.output;
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace grainmesh
