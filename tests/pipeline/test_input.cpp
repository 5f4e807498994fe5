// The run's input as the [input] section names it: which files it reads, and
// the identity a resumed run compares to notice an edited input.
#include "grainmesh/pipeline/input.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <fstream>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/tiff_stack.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::ScratchDir;

Config configFor(const std::string& inputSection) {
  return Config::parse("version = 1\n[input]\n" + inputSection, "run.toml");
}

void writeSlice(const std::filesystem::path& path, int32_t label, int64_t size) {
  const std::vector<int32_t> labels(static_cast<size_t>(size * size), label);
  writeTiffLabels(path, labels, size, size, {});
}

// Relative paths are taken from the current folder; a run started elsewhere
// than its configuration is told so, and where the file is.
TEST(Input, AMissingRelativePathSaysWhereItWasLookedForAndWhereItIs) {
  ScratchDir dir;
  std::filesystem::create_directories(dir / "experiment");
  std::ofstream(dir / "experiment" / "in.h5") << "x";
  std::ofstream(dir / "experiment" / "run.toml") << "version = 1\n[input]\npath = \"in.h5\"\n";
  const Config config = Config::load(dir / "experiment" / "run.toml");
  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path(dir.path());
  std::string message;
  try {
    inputFiles(config);
  } catch (const InputError& error) {
    message = error.what();
  }
  std::filesystem::current_path(cwd);
  EXPECT_NE(message.find("input.path \"in.h5\" (" + (dir / "experiment" / "run.toml").string() + ":3)"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("no such file or folder in the current folder " + dir.path().string()), std::string::npos)
      << message;
  EXPECT_NE(message.find((dir / "experiment" / "in.h5").string() + " exists"), std::string::npos) << message;
  // From the configuration's folder the same path is found.
  std::filesystem::current_path(dir / "experiment");
  std::vector<std::filesystem::path> files;
  EXPECT_NO_THROW(files = inputFiles(config));
  std::filesystem::current_path(cwd);
  EXPECT_EQ(files, std::vector<std::filesystem::path>{"in.h5"});
}

// A grey guide named in the configuration must exist; by default a volume
// without one is read without it.
TEST(Input, ANamedGreyDatasetThatIsMissingIsAnError) {
  ScratchDir dir;
  testing::writeUniformVolume(dir / "v.h5", {6, 5, 4}, 0);
  const std::string path = "path = \"" + (dir / "v.h5").string() + "\"\n";
  EXPECT_FALSE(openInput(configFor(path))->header().hasOptical);
  try {
    openInput(configFor(path + "optical_dataset = \"/grey\"\n"));
    FAIL() << "accepted";
  } catch (const ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find("run.toml:4: input.optical_dataset = \"/grey\""), std::string::npos)
        << error.what();
    EXPECT_NE(std::string(error.what()).find("has no such dataset"), std::string::npos) << error.what();
  }
}

// The stack reader sees only numbers and paths: the keys are named here.
TEST(Input, BadTiffStackSettingsNameTheirKey) {
  ScratchDir dir;
  for (int z = 0; z < 3; ++z) writeSlice(dir / fmt::format("s_{}.tif", z), 1, 4);
  const std::string path = "path = \"" + dir.path().string() + "\"\n";
  auto messageOf = [&](const std::string& extra) {
    try {
      openInput(configFor(path + extra));
    } catch (const Error& error) {
      return std::string(error.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(messageOf("pixel_spacing = [1.0, -1.0]\n").find("run.toml:4: key 'input.pixel_spacing': holds -1"),
            std::string::npos);
  EXPECT_NE(messageOf("slice_spacing = 0.0\n").find("key 'input.slice_spacing': is 0"), std::string::npos);
  EXPECT_NE(messageOf("grey = \"" + (dir / "nothere").string() + "\"\n").find("input.grey = "), std::string::npos);
}

TEST(Input, FilesAreTheVolumeOrEveryLabelAndGreySlice) {
  ScratchDir dir;
  EXPECT_EQ(inputFiles(configFor("path = \"" + (dir / "v.h5").string() + "\"\n")),
            std::vector<std::filesystem::path>{dir / "v.h5"});
  std::filesystem::create_directories(dir / "labels");
  std::filesystem::create_directories(dir / "grey");
  for (int z : {0, 1}) {
    writeSlice(dir / "labels" / fmt::format("s{}.tif", z), z, 4);
    const std::vector<float> grey(16, 0.5f);
    writeTiffGrey(dir / "grey" / fmt::format("g{}.tif", z), grey, 4, 4, {});
  }
  const auto files = inputFiles(configFor("path = \"" + (dir / "labels").string() + "\"\ngrey = \"" +
                                          (dir / "grey").string() + "\"\n"));
  const std::vector<std::filesystem::path> expected{dir / "labels" / "s0.tif", dir / "labels" / "s1.tif",
                                                    dir / "grey" / "g0.tif", dir / "grey" / "g1.tif"};
  EXPECT_EQ(files, expected);
}

TEST(Input, IdentityChangesWhenASliceIsRewrittenOrAFileGoesMissing) {
  ScratchDir dir;
  std::filesystem::create_directories(dir / "labels");
  for (int z : {0, 1, 2}) writeSlice(dir / "labels" / fmt::format("s{}.tif", z), z, 4);
  const Config config = configFor("path = \"" + (dir / "labels").string() + "\"\n");
  const std::string first = inputIdentity(config);
  EXPECT_EQ(first.size(), 16u);
  EXPECT_EQ(inputIdentity(config), first);  // nothing changed
  // Another size: a corrected slice.
  writeSlice(dir / "labels" / "s1.tif", 7, 5);
  const std::string rewritten = inputIdentity(config);
  EXPECT_NE(rewritten, first);
  // The same bytes written again: only the modification time differs.
  const auto before = std::filesystem::last_write_time(dir / "labels" / "s1.tif");
  std::filesystem::last_write_time(dir / "labels" / "s1.tif", before + std::chrono::seconds(1));
  EXPECT_NE(inputIdentity(config), rewritten);
  // A volume file that is missing is not an error here (opening the input
  // reports it), but it is another identity.
  const Config volume = configFor("path = \"" + (dir / "v.h5").string() + "\"\n");
  const std::string missing = inputIdentity(volume);
  std::ofstream(dir / "v.h5") << "x";
  EXPECT_NE(inputIdentity(volume), missing);
}

}  // namespace
}  // namespace grainmesh
