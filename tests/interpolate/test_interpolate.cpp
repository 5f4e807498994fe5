#include "grainmesh/interpolate/interpolate.hpp"

#include <gtest/gtest.h>
#include <hdf5.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include "grainmesh/errors.hpp"
#include "interpolate/interpolate_fixtures.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::makeVoronoiCase;
using testing::runInterpolation;
using testing::scoreAgainst;

// nz = 12, known slices 2, 4, 9, 10 (irregular), two regions split by a plane
// that moves with z, grey everywhere.
MemoryVolume irregularVolume() {
  VolumeHeader header;
  header.dims = {16, 8, 12};
  header.knownSlices = {2, 4, 9, 10};
  header.hasOptical = true;
  MemoryVolume volume(header);
  for (int32_t z : header.knownSlices) {
    for (int64_t y = 0; y < 8; ++y) {
      for (int64_t x = 0; x < 16; ++x) volume.label(x, y, z) = x < 3 + z ? 5 : 9;
    }
  }
  for (size_t i = 0; i < volume.optical().size(); ++i) volume.optical()[i] = float(i % 7) / 7.0f;
  return volume;
}

TEST(Interpolate, EverySliceIsFilledAndKnownSlicesAreCopiedUnchanged) {
  for (InterpolationMethod method :
       {InterpolationMethod::kPotts, InterpolationMethod::kNearest, InterpolationMethod::kDistance}) {
    MemoryVolume sparse = irregularVolume();
    InterpolateOptions options;
    options.method = method;
    InterpolateResult result;
    MemoryVolume out = runInterpolation(sparse, options, &result);
    EXPECT_TRUE(out.header().fullySegmented());
    EXPECT_EQ(result.slices, 12);
    EXPECT_EQ(result.extrapolatedSlices, 2 + 1);
    EXPECT_EQ(result.unknownVoxels, 8 * 16 * 8);
    EXPECT_EQ(result.gaps.size(), 3u);
    for (int64_t z = 0; z < 12; ++z) {
      for (int64_t y = 0; y < 8; ++y) {
        for (int64_t x = 0; x < 16; ++x) {
          const int32_t label = out.label(x, y, z);
          EXPECT_TRUE(label == 5 || label == 9) << toString(method) << " z=" << z;
          if (sparse.header().isKnown(z)) {
            EXPECT_EQ(label, sparse.label(x, y, z));
          }
        }
      }
    }
    // Before the first and after the last known slice: copies of it.
    for (int64_t z : {0, 1}) {
      for (int64_t x = 0; x < 16; ++x) EXPECT_EQ(out.label(x, 3, z), sparse.label(x, 3, 2));
    }
    for (int64_t x = 0; x < 16; ++x) EXPECT_EQ(out.label(x, 3, 11), sparse.label(x, 3, 10));
    EXPECT_EQ(out.optical(), sparse.optical());  // grey passes through
  }
}

TEST(Interpolate, PottsStatsCoverEverySweepOfEveryGap) {
  MemoryVolume sparse = irregularVolume();
  InterpolateOptions options;
  options.optical = OpticalMode::kNone;
  options.sweeps = 2;
  InterpolateResult result;
  runInterpolation(sparse, options, &result);
  EXPECT_EQ(result.constantSweeps, 2);
  EXPECT_GE(result.maxQuenchSweeps, 1);
  ASSERT_GE(result.sweeps.size(), 3u);
  EXPECT_GT(result.sweeps[0].temperature, 0);
  EXPECT_EQ(result.sweeps[2].temperature, 0);
  EXPECT_GT(result.voxelUpdates, 0);
  EXPECT_GT(result.seconds, 0);
  EXPECT_GT(result.peakMemoryBytes, 0);
  EXPECT_EQ(result.unconvergedGaps, 0);
}

TEST(Interpolate, RejectsFewerThanTwoKnownSlices) {
  VolumeHeader header;
  header.dims = {4, 4, 5};
  header.knownSlices = {2};
  MemoryVolume sparse(header);
  for (int64_t i = 0; i < 16; ++i) sparse.labels()[2 * 16 + i] = 1;
  MemoryVolume out(interpolatedHeader(header));
  EXPECT_THROW(interpolate(sparse, out, {}), InputError);
  sparse.mutableHeader().knownSlices.clear();
  EXPECT_THROW(interpolate(sparse, out, {}), InputError);
}

TEST(Interpolate, RejectsAKnownSliceListThatIsNotAscendingInTheVolume) {
  MemoryVolume sparse = irregularVolume();
  MemoryVolume out(interpolatedHeader(sparse.header()));
  sparse.mutableHeader().knownSlices = {2, 12};
  EXPECT_THROW(interpolate(sparse, out, {}), InputError);
  sparse.mutableHeader().knownSlices = {4, 2};
  EXPECT_THROW(interpolate(sparse, out, {}), InputError);
}

TEST(Interpolate, RejectsBadOptions) {
  MemoryVolume sparse = irregularVolume();
  MemoryVolume out(interpolatedHeader(sparse.header()));
  auto expectConfigError = [&](auto change) {
    InterpolateOptions options;
    change(options);
    EXPECT_THROW(interpolate(sparse, out, options), ConfigError);
  };
  expectConfigError([](InterpolateOptions& o) { o.temperature = -0.1; });
  expectConfigError([](InterpolateOptions& o) { o.temperature = std::numeric_limits<double>::quiet_NaN(); });
  expectConfigError([](InterpolateOptions& o) { o.sweeps = -1; });
  expectConfigError([](InterpolateOptions& o) { o.quenchThreshold = 2; });
  expectConfigError([](InterpolateOptions& o) { o.opticalWeight = 1.5; });
  expectConfigError([](InterpolateOptions& o) { o.tileSize = 1; });
  expectConfigError([](InterpolateOptions& o) { o.initFidelity = -1; });
  // A grey-based mode without a grey volume.
  MemoryVolume noGrey = irregularVolume();
  noGrey.mutableHeader().hasOptical = false;
  MemoryVolume out2(interpolatedHeader(noGrey.header()));
  InterpolateOptions options;
  options.optical = OpticalMode::kGradient;
  EXPECT_THROW(interpolate(noGrey, out2, options), ConfigError);
  options.optical = OpticalMode::kAuto;
  EXPECT_NO_THROW(interpolate(noGrey, out2, options));
}

TEST(Interpolate, NamesRoundTrip) {
  for (auto method : {InterpolationMethod::kPotts, InterpolationMethod::kNearest, InterpolationMethod::kDistance}) {
    EXPECT_EQ(parseInterpolationMethod(toString(method)), method);
  }
  for (auto mode : {OpticalMode::kAuto, OpticalMode::kNone, OpticalMode::kPositive, OpticalMode::kInverted,
                    OpticalMode::kGradient}) {
    EXPECT_EQ(parseOpticalMode(toString(mode)), mode);
  }
  for (auto init : {PottsInit::kRandom, PottsInit::kBracket, PottsInit::kNearest, PottsInit::kDistance,
                    PottsInit::kLinear}) {
    EXPECT_EQ(parsePottsInit(toString(init)), init);
  }
  for (auto weighting : {NeighbourWeighting::kUniform, NeighbourWeighting::kInverseDistance,
                         NeighbourWeighting::kInverseSquareDistance}) {
    EXPECT_EQ(parseNeighbourWeighting(toString(weighting)), weighting);
  }
  EXPECT_THROW(parseInterpolationMethod("potts2"), ConfigError);
  EXPECT_THROW(parseOpticalMode(""), ConfigError);
}

// Bit-identical volumes for 1 and 2 threads, two tile sizes and any number of
// gaps in flight.
TEST(Interpolate, DeterministicForThreadsTilesAndGapsInFlight) {
  testing::SynthCase synth = makeVoronoiCase({56, 48, 16});
  std::vector<std::vector<int32_t>> results;
  for (int threads : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    for (int tile : {16, 64}) {
      for (int inFlight : {1, 3}) {
        InterpolateOptions options;
        options.sweeps = 2;
        options.tileSize = tile;
        options.gapsInFlight = inFlight;
        results.push_back(runInterpolation(synth.sparse, options).labels());
      }
    }
  }
  for (const auto& result : results) EXPECT_EQ(result, results.front());
}

// Distributed runs solve gaps one by one elsewhere (issue 8): the same labels
// and statistics as interpolate() itself, and interpolate() takes them back.
TEST(Interpolate, GapsSolvedAloneMatchTheWholeRunAndAreTakenBack) {
  testing::SynthCase synth = makeVoronoiCase({40, 36, 16});
  InterpolateOptions options;
  options.sweeps = 2;
  InterpolateResult whole;
  MemoryVolume reference = runInterpolation(synth.sparse, options, &whole);
  const std::vector<GapUnit> gaps = interpolationGaps(synth.sparse.header());
  ASSERT_EQ(gaps.size(), 3u);  // known slices 0, 5, 10, 15
  EXPECT_EQ(gaps[1].lowerSlice, 5);
  EXPECT_EQ(gaps[1].upperSlice, 10);
  EXPECT_DOUBLE_EQ(gaps[1].cost, 4.0 * 40 * 36);
  std::vector<SolvedGap> solved;
  const int64_t n = synth.sparse.header().dims.sliceVoxels();
  std::vector<int32_t> expected(static_cast<size_t>(n));
  for (const GapUnit& gap : gaps) {
    solved.push_back(solveInterpolationGap(synth.sparse, gap, options));
    for (int64_t z = gap.lowerSlice + 1; z < gap.upperSlice; ++z) {
      reference.readLabels(z, expected);
      const int32_t* labels = solved.back().gap.slice(z - gap.lowerSlice);
      EXPECT_TRUE(std::equal(expected.begin(), expected.end(), labels)) << "slice " << z;
    }
  }
  ASSERT_EQ(whole.gaps.size(), gaps.size());
  for (size_t g = 0; g < gaps.size(); ++g) {
    EXPECT_EQ(solved[g].potts.gap.quenchSweeps, whole.gaps[g].quenchSweeps);
    EXPECT_EQ(solved[g].potts.gap.constantSweeps, 2);
  }
  // Taken back: no gap is solved again, the output and the totals agree.
  int solvedHere = 0;
  options.solvedElsewhere = [&](Gap& gap, PottsGapResult& potts) {
    for (const SolvedGap& done : solved) {
      if (done.gap.lowerSlice != gap.lowerSlice) continue;
      std::copy(done.gap.labels.begin(), done.gap.labels.end(), gap.labels.begin());
      potts = done.potts;
      return true;
    }
    ++solvedHere;
    return false;
  };
  InterpolateResult gathered;
  MemoryVolume out = runInterpolation(synth.sparse, options, &gathered);
  EXPECT_EQ(solvedHere, 0);
  EXPECT_EQ(out.labels(), reference.labels());
  EXPECT_EQ(gathered.voxelUpdates, whole.voxelUpdates);
  EXPECT_EQ(gathered.maxQuenchSweeps, whole.maxQuenchSweeps);
}

// The quality ladder on grains like the benchmark's: nearest < shape-based
// distance <= Potts without grey < Potts with grey.
TEST(Interpolate, AccuracyOnVoronoiGrains) {
  testing::SynthCase synth = makeVoronoiCase({96, 80, 21});
  auto scoreOf = [&](InterpolateOptions options) {
    MemoryVolume out = runInterpolation(synth.sparse, options);
    return scoreAgainst(out, synth.truth, synth.sparse.header());
  };
  InterpolateOptions nearest, distance, plain, grey;
  nearest.method = InterpolationMethod::kNearest;
  distance.method = InterpolationMethod::kDistance;
  plain.optical = OpticalMode::kNone;
  grey.optical = OpticalMode::kPositive;
  const AccuracyScore a = scoreOf(nearest), b = scoreOf(distance), c = scoreOf(plain), d = scoreOf(grey);
  EXPECT_EQ(a.scoredSlices, 16);
  EXPECT_LT(a.voxelAccuracy, b.voxelAccuracy);
  EXPECT_GE(c.voxelAccuracy, b.voxelAccuracy);
  EXPECT_GT(d.voxelAccuracy, c.voxelAccuracy + 0.03);
  EXPECT_GE(d.voxelAccuracy, 0.94);
  EXPECT_GE(d.meanDice, 0.93);
  EXPECT_GT(c.meanDice, a.meanDice);
}

// Paper Fig. 4: on the outer arms of the spiral the boundaries move fast and
// the grey image is needed.
TEST(Interpolate, GreyHelpsOnTheFastOuterArmsOfTheSpiral) {
  SynthOptions options;
  options.shape = SynthShape::kSpiral;
  options.dims = {64, 64, 41};
  options.keepEvery = 5;
  options.seed = 7;
  testing::SynthCase synth = testing::makeSynthCase(options);
  ScoreOptions outer;
  outer.minRadius = 20;
  auto scoreOf = [&](OpticalMode mode) {
    InterpolateOptions interpolation;
    interpolation.optical = mode;
    MemoryVolume out = runInterpolation(synth.sparse, interpolation);
    return scoreAgainst(out, synth.truth, synth.sparse.header(), outer);
  };
  const AccuracyScore withGrey = scoreOf(OpticalMode::kPositive);
  const AccuracyScore without = scoreOf(OpticalMode::kNone);
  EXPECT_GT(withGrey.voxelAccuracy, without.voxelAccuracy);
  EXPECT_GT(withGrey.voxelAccuracy, 0.97);
}

TEST(Interpolate, RealFerriteSections) {
  const auto path = grainmesh::testing::sharedDataFile("ferrite_ebsd.h5");
  if (path.empty()) GTEST_SKIP() << "shared data folder not present";
  auto full = openVolumeReader(path);
  MemoryVolume truth = MemoryVolume::readAll(*full);
  auto sparse = sparseView(truth, sparseKnownSlices(truth.header().dims.nz, 5));
  auto scoreOf = [&](InterpolateOptions options) {
    MemoryVolume out = runInterpolation(*sparse, options);
    return scoreAgainst(out, truth, sparse->header());
  };
  InterpolateOptions nearest;
  nearest.method = InterpolationMethod::kNearest;
  InterpolateOptions potts;
  potts.optical = OpticalMode::kGradient;
  const AccuracyScore a = scoreOf(nearest), b = scoreOf(potts);
  EXPECT_GT(a.voxelAccuracy, 0.8);
  EXPECT_GT(b.voxelAccuracy, 0.8);
}

// --- command line -----------------------------------------------------------

void writeVolume(const std::filesystem::path& path, MemoryVolume& volume) {
  auto writer = openVolumeWriter(path, volume.header());
  copyVolume(volume, *writer);
  writer->commit();
}

TEST(InterpolateCli, WritesAFullVolumeAndScoresIt) {
  grainmesh::testing::ScratchDir dir;
  testing::SynthCase synth = makeVoronoiCase({40, 32, 11});
  writeVolume(dir / "sparse.h5", synth.sparse);
  writeVolume(dir / "truth.h5", synth.truth);
  const auto run = grainmesh::testing::runCli(
      "--no-progress interpolate " + (dir / "sparse.h5").string() + " -o " + (dir / "out.h5").string() +
      " --truth " + (dir / "truth.h5").string() + " --threads 2 --report-json " + (dir / "report.json").string());
  ASSERT_EQ(run.exitCode, 0) << run.output;
  EXPECT_NE(run.output.find("voxel accuracy"), std::string::npos) << run.output;
  auto out = openVolumeReader(dir / "out.h5");
  EXPECT_TRUE(out->header().fullySegmented());
  EXPECT_TRUE(out->header().hasOptical);
  EXPECT_TRUE(std::filesystem::exists(dir / "report.json"));

  // --keep-every on the fully segmented truth, with a preview, into .vdb.
  const auto keep = grainmesh::testing::runCli(
      "--no-progress interpolate " + (dir / "truth.h5").string() + " -o " + (dir / "out.vdb").string() +
      " --keep-every 5 --method nearest --preview 3,5 --preview-dir " + dir.path().string());
  ASSERT_EQ(keep.exitCode, 0) << keep.output;
  EXPECT_NE(keep.output.find("voxel accuracy"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "out.vdb"));
  EXPECT_TRUE(std::filesystem::exists(dir / "slice_0003.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "slice_0005.png"));
}

TEST(InterpolateCli, BadOptionsExitWithTwoAndWriteNothing) {
  grainmesh::testing::ScratchDir dir;
  testing::SynthCase synth = makeVoronoiCase({24, 24, 6});
  writeVolume(dir / "sparse.h5", synth.sparse);
  const std::string base =
      "--no-progress interpolate " + (dir / "sparse.h5").string() + " -o " + (dir / "out.h5").string();
  for (const char* bad : {" --temperature -1", " --method magic", " --optical sideways", " --optical-weight 2",
                          " --init zero", " --preview 2"}) {
    const auto run = grainmesh::testing::runCli(base + bad);
    EXPECT_EQ(run.exitCode, 2) << bad << "\n" << run.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "out.h5")) << bad;
  }
}

TEST(InterpolateCli, BadDataExitsWithThreeAndWritesNothing) {
  grainmesh::testing::ScratchDir dir;
  // One known slice only.
  VolumeHeader header;
  header.dims = {6, 5, 4};
  header.knownSlices = {1};
  MemoryVolume single(header);
  std::fill(single.labels().begin() + 30, single.labels().begin() + 60, 3);
  writeVolume(dir / "single.h5", single);
  auto run = grainmesh::testing::runCli("--no-progress interpolate " + (dir / "single.h5").string() + " -o " +
                                        (dir / "out.h5").string());
  EXPECT_EQ(run.exitCode, 3) << run.output;
  EXPECT_NE(run.output.find("at least two"), std::string::npos) << run.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "out.h5"));

  // NaN and negative grey values are rejected by the reader.
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), -0.5f}) {
    testing::SynthCase synth = makeVoronoiCase({24, 24, 6});
    synth.sparse.optical()[3 * 24 * 24 + 17] = bad;
    writeVolume(dir / "grey.h5", synth.sparse);
    run = grainmesh::testing::runCli("--no-progress interpolate " + (dir / "grey.h5").string() + " -o " +
                                     (dir / "out.h5").string());
    EXPECT_EQ(run.exitCode, 3) << run.output;
    EXPECT_NE(run.output.find("grey value"), std::string::npos) << run.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "out.h5"));
  }

  // A grey volume of another shape than the labels.
  {
    testing::SynthCase synth = makeVoronoiCase({24, 24, 6});
    VolumeHeader labelsOnly = synth.sparse.header();
    labelsOnly.hasOptical = false;
    MemoryVolume labels(labelsOnly);
    labels.labels() = synth.sparse.labels();
    writeVolume(dir / "shape.h5", labels);
    const hid_t file = H5Fopen((dir / "shape.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    const hsize_t shape[3] = {6, 24, 23};
    const hid_t space = H5Screate_simple(3, shape, nullptr);
    const hid_t optical = H5Dcreate2(file, "/optical", H5T_IEEE_F32LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    std::vector<float> grey(6 * 24 * 23, 0.5f);
    H5Dwrite(optical, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, grey.data());
    H5Dclose(optical);
    H5Sclose(space);
    H5Fclose(file);
    run = grainmesh::testing::runCli("--no-progress interpolate " + (dir / "shape.h5").string() + " -o " +
                                     (dir / "out.h5").string());
    EXPECT_EQ(run.exitCode, 3) << run.output;
    EXPECT_NE(run.output.find("shape"), std::string::npos) << run.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "out.h5"));
  }
  // The missing input file.
  run = grainmesh::testing::runCli("--no-progress interpolate " + (dir / "missing.h5").string() + " -o " +
                                   (dir / "out.h5").string());
  EXPECT_EQ(run.exitCode, 3) << run.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "out.h5"));
}

}  // namespace
}  // namespace grainmesh
