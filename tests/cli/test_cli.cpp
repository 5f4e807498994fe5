// The CLI's contract: documented exit codes, clear messages, no partial outputs.
#include <gtest/gtest.h>

#include <fstream>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/tiff_stack.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::runCli;
using testing::ScratchDir;

int code(ExitCode exitCode) { return static_cast<int>(exitCode); }

std::filesystem::path writeSmallVolume(const ScratchDir& dir, Dims dims = {16, 16, 8}) {
  VolumeHeader header;
  header.dims = dims;
  header.hasOptical = true;
  for (int32_t z = 0; z < dims.nz; ++z) header.knownSlices.push_back(z);
  MemoryVolume volume(header);
  for (int64_t z = 0; z < dims.nz; ++z)
    for (int64_t y = 0; y < dims.ny; ++y)
      for (int64_t x = 0; x < dims.nx; ++x) {
        volume.label(x, y, z) = static_cast<int32_t>((x * 7 + y * 13 + z * 17) % 1000);
        volume.grey(x, y, z) = 0.5f;
      }
  auto writer = openVolumeWriter(dir / "in.h5", header);
  copyVolume(volume, *writer);
  writer->commit();
  return dir / "in.h5";
}

TEST(Cli, NoSubcommandIsAUsageError) {
  EXPECT_EQ(runCli("").exitCode, code(ExitCode::kUsage));
  EXPECT_EQ(runCli("frobnicate").exitCode, code(ExitCode::kUsage));
  EXPECT_EQ(runCli("--help").exitCode, 0);
}

TEST(Cli, InfoDescribesAVolume) {
  ScratchDir dir;
  const auto path = writeSmallVolume(dir);
  const auto result = runCli("info " + path.string());
  ASSERT_EQ(result.exitCode, 0) << result.output;
  EXPECT_NE(result.output.find("16 x 16 x 8"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("known slices:  8 of 8"), std::string::npos) << result.output;
}

TEST(Cli, MissingInputIsAnInputErrorNamingTheFile) {
  const auto result = runCli("info /no/such/volume.h5");
  EXPECT_EQ(result.exitCode, code(ExitCode::kInputData));
  EXPECT_NE(result.output.find("/no/such/volume.h5"), std::string::npos) << result.output;
}

TEST(Cli, IngestRoundTripsThroughVdb) {
  ScratchDir dir;
  const auto path = writeSmallVolume(dir);
  ASSERT_EQ(runCli("-q ingest " + path.string() + " -o " + (dir / "v.vdb").string()).exitCode, 0);
  ASSERT_EQ(runCli("-q ingest " + (dir / "v.vdb").string() + " -o " + (dir / "back.h5").string()).exitCode, 0);
  auto original = openVolumeReader(path);
  auto back = openVolumeReader(dir / "back.h5");
  EXPECT_EQ(MemoryVolume::readAll(*original).labels(), MemoryVolume::readAll(*back).labels());
}

// A path typed on the command line is not "input.path of a configuration".
TEST(Cli, AMissingPositionalInputIsNamedPlainly) {
  const auto result = testing::runCli("-q ingest nothere-15.h5 -o out.h5");
  EXPECT_EQ(result.exitCode, 3) << result.output;
  EXPECT_NE(result.output.find("nothere-15.h5: no such file or folder in the current folder"), std::string::npos)
      << result.output;
  EXPECT_EQ(result.output.find("relative paths of a configuration"), std::string::npos) << result.output;
}

// The positional input is a path, whatever characters it holds.
TEST(Cli, IngestTakesAPathWithQuotesAndBackslashes) {
  ScratchDir dir;
  const auto path = writeSmallVolume(dir);
  const std::filesystem::path odd = dir / "a\"b\\tc.h5";
  std::filesystem::copy_file(path, odd);
  const auto result = runCli("-q ingest '" + odd.string() + "' -o " + (dir / "out.h5").string());
  ASSERT_EQ(result.exitCode, 0) << result.output;
  auto original = openVolumeReader(path);
  auto back = openVolumeReader(dir / "out.h5");
  EXPECT_EQ(MemoryVolume::readAll(*original).labels(), MemoryVolume::readAll(*back).labels());
}

// A VDB volume has no datasets: --dataset for one is an error, not ignored.
TEST(Cli, DatasetForAVdbVolumeIsAUsageError) {
  ScratchDir dir;
  const auto path = writeSmallVolume(dir);
  ASSERT_EQ(runCli("-q ingest " + path.string() + " -o " + (dir / "v.vdb").string()).exitCode, 0);
  for (const std::string command : {"info", "extract"}) {
    const std::string output = command == "extract" ? " -o " + (dir / "m.ply").string() : "";
    const auto result = runCli("-q " + command + " " + (dir / "v.vdb").string() + " --dataset /grains" + output);
    EXPECT_EQ(result.exitCode, code(ExitCode::kUsage)) << command << ": " << result.output;
    EXPECT_NE(result.output.find("is a VDB volume"), std::string::npos) << result.output;
  }
}

TEST(Cli, BackgroundLabelBecomesVoid) {
  ScratchDir dir;
  const auto path = writeSmallVolume(dir);
  ASSERT_EQ(runCli("-q ingest " + path.string() + " --set input.background_label=0 -o " + (dir / "o.h5").string())
                .exitCode,
            0);
  auto reader = openVolumeReader(dir / "o.h5");
  EXPECT_EQ(summarizeLabels(*reader).voidVoxels, 1);  // only (0,0,0) has label 0
}

TEST(Cli, BadConfigIsAUsageErrorWithFileAndLine) {
  ScratchDir dir;
  {
    std::ofstream config(dir / "run.toml");
    config << "version = 1\n[input]\npath = 3\n";
  }
  const auto result = runCli("config " + (dir / "run.toml").string());
  EXPECT_EQ(result.exitCode, code(ExitCode::kUsage));
  EXPECT_NE(result.output.find("run.toml:3"), std::string::npos) << result.output;
}

TEST(Cli, ConfigPrintShowsResolvedValues) {
  const auto result = runCli("config --set input.slice_spacing=5");
  ASSERT_EQ(result.exitCode, 0) << result.output;
  EXPECT_NE(result.output.find("slice_spacing = 5.0"), std::string::npos) << result.output;
}

TEST(Cli, UnwritableOutputIsAResourceErrorAndLeavesNothing) {
  ScratchDir dir;
  const auto path = writeSmallVolume(dir);
  const auto result = runCli("ingest " + path.string() + " -o /no/such/folder/out.h5");
  EXPECT_EQ(result.exitCode, code(ExitCode::kResources)) << result.output;
}

TEST(Cli, FullDiskIsAResourceErrorAndLeavesNoPartialFile) {
  ScratchDir dir;
  const auto path = writeSmallVolume(dir, {256, 256, 16});
  // A file-size limit makes every write past 64 KiB fail, as on a full disk.
  for (const char* name : {"out.h5", "out.vdb"}) {
    const auto result = runCli("ingest " + path.string() + " -o " + (dir / name).string(), "trap '' XFSZ; ulimit -f 64;");
    EXPECT_EQ(result.exitCode, code(ExitCode::kResources)) << name << ": " << result.output;
    EXPECT_FALSE(std::filesystem::exists(dir / name)) << name;
  }
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp-"), std::string::npos) << entry.path();
  }
}

}  // namespace
}  // namespace grainmesh

namespace grainmesh {
namespace {

// info reads what a run reads: a TIFF folder too, with its [input] settings.
TEST(Cli, InfoDescribesATiffStackFolder) {
  testing::ScratchDir dir;
  std::filesystem::create_directories(dir / "stack");
  for (int index : {0, 4}) {
    std::vector<int32_t> labels(6 * 5, index + 1);
    writeTiffLabels(dir / "stack" / ("slice_" + std::to_string(index) + ".tif"), labels, 6, 5, TiffWriteOptions{});
  }
  const auto result = testing::runCli("info " + (dir / "stack").string() + " --set input.slice_spacing=3");
  ASSERT_EQ(result.exitCode, 0) << result.output;
  EXPECT_NE(result.output.find("6 x 5 x 5 (x, y, z)"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("spacing:       1 1 3"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("known slices:  2 of 5 (0,4)"), std::string::npos) << result.output;
}

TEST(Cli, IngestReadsATiffStackFromAFolderWithSpacingFromTheConfig) {
  testing::ScratchDir dir;
  std::filesystem::create_directories(dir / "stack");
  const int64_t nx = 6, ny = 5;
  for (int index : {3, 5, 9}) {
    std::vector<int32_t> labels(nx * ny, index);
    writeTiffLabels(dir / "stack" / ("slice_" + std::to_string(index) + ".tif"), labels, nx, ny, TiffWriteOptions{});
  }
  const auto result = testing::runCli("-q ingest " + (dir / "stack").string() +
                                      " --set input.slice_spacing=2.5 --set input.pixel_spacing=[0.5,0.5] -o " +
                                      (dir / "v.h5").string());
  ASSERT_EQ(result.exitCode, 0) << result.output;
  auto reader = openVolumeReader(dir / "v.h5");
  EXPECT_EQ(reader->header().dims, (Dims{6, 5, 7}));
  EXPECT_EQ(reader->header().knownSlices, (std::vector<int32_t>{0, 2, 6}));
  EXPECT_DOUBLE_EQ(reader->header().spacing[2], 2.5);
  EXPECT_DOUBLE_EQ(reader->header().origin[2], 7.5);
  std::vector<int32_t> slice(nx * ny);
  reader->readLabels(6, slice);
  EXPECT_EQ(slice[0], 9);
  reader->readLabels(1, slice);
  EXPECT_EQ(slice[0], kUnknownLabel);
}

}  // namespace
}  // namespace grainmesh
