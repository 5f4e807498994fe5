// Configuration: schema checks, overrides, resolved output, docs in step.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "grainmesh/errors.hpp"
#include "grainmesh/pipeline/config.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

std::string errorOf(const std::string& text) {
  try {
    Config::parse(text, "run.toml");
  } catch (const ConfigError& error) {
    return error.what();
  }
  return "";
}

TEST(Config, DefaultsCoverEveryKey) {
  Config config;
  EXPECT_EQ(config.getInt("version"), 1);
  EXPECT_EQ(config.getString("input.format"), "auto");
  EXPECT_EQ(config.origin("input.format"), "default");
}

TEST(Config, FileValuesOverrideDefaultsAndRecordTheirLine) {
  Config config = Config::parse("version = 1\n[input]\nslice_spacing = 5\npath = \"a.h5\"\n", "run.toml");
  EXPECT_DOUBLE_EQ(config.getFloat("input.slice_spacing"), 5.0);  // integer accepted as a number
  EXPECT_EQ(config.getString("input.path"), "a.h5");
  EXPECT_EQ(config.origin("input.path"), "run.toml:4");
}

TEST(Config, UnknownKeyNamesFileLineAndSuggests) {
  const std::string message = errorOf("version = 1\n[input]\n\nslice_spacnig = 2.0\n");
  EXPECT_NE(message.find("run.toml:4"), std::string::npos) << message;
  EXPECT_NE(message.find("input.slice_spacnig"), std::string::npos) << message;
  EXPECT_NE(message.find("slice_spacing"), std::string::npos) << message;
}

TEST(Config, UnknownSectionIsAnError) {
  EXPECT_NE(errorOf("version = 1\n[inptu]\npath = \"x\"\n").find("unknown section [inptu] (did you mean [input]?)"),
            std::string::npos);
  EXPECT_NE(errorOf("version = 1\n[[input]]\npath = \"x\"\n").find("[[input]] is an array of tables"),
            std::string::npos);
}

// A line break in --set would let a second assignment through unseen.
TEST(Config, SetTakesOneValue) {
  Config config;
  try {
    config.set("interpolate.seed=1\nversion=2");
    FAIL() << "accepted";
  } catch (const ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find("line break"), std::string::npos) << error.what();
  }
  EXPECT_EQ(config.getInt("version"), 1);
}

TEST(Config, WrongTypeNamesKeyAndExpectedType) {
  const std::string message = errorOf("version = 1\n[input]\nslice_spacing = \"five\"\n");
  EXPECT_NE(message.find("run.toml:3"), std::string::npos) << message;
  EXPECT_NE(message.find("must be a number"), std::string::npos) << message;
  // A string key's default shows the expected form.
  const std::string size = errorOf("version = 1\n[resources]\nmemory_limit = 512\n");
  EXPECT_NE(size.find("run.toml:3: key 'resources.memory_limit' must be a string (default: \"auto\")"),
            std::string::npos)
      << size;
}

// TOML's nan and inf pass every comparison; ids and slice numbers stay int32.
TEST(Config, NonFiniteNumbersAndValuesBeyondInt32AreErrors) {
  const std::string nan = errorOf("version = 1\n[interpolate]\ntemperature = nan\n");
  EXPECT_NE(nan.find("run.toml:3: key 'interpolate.temperature' is nan; expected a finite number"), std::string::npos)
      << nan;
  EXPECT_NE(errorOf("version = 1\n[simplify]\nmin_triangle_quality = nan\n").find("finite"), std::string::npos);
  EXPECT_NE(errorOf("version = 1\n[input]\nslice_spacing = inf\n").find("finite"), std::string::npos);
  EXPECT_NE(errorOf("version = 1\n[input]\norigin = [0.0, -inf, 0.0]\n").find("finite"), std::string::npos);
  const std::string index = errorOf("version = 1\n[input]\nslice_indices = [0, 1, 4294967296]\n");
  EXPECT_NE(index.find("is 4294967296; expected a value between 0 and 2147483647"), std::string::npos) << index;
  EXPECT_NE(errorOf("version = 1\n[input]\nbackground_label = 4294967296\n").find("between -1 and 2147483647"),
            std::string::npos);
}

TEST(Config, OutOfRangeAndBadChoiceAreErrors) {
  EXPECT_NE(errorOf("version = 1\n[resources]\nthreads = -3\n").find("between 0 and 4096"), std::string::npos);
  EXPECT_NE(errorOf("version = 1\n[input]\nformat = \"png\"\n").find("expected one of"), std::string::npos);
  EXPECT_NE(errorOf("version = 2\n").find("expected a value of 1 (the only one this build reads)"), std::string::npos);
}

TEST(Config, MissingVersionAndSyntaxErrors) {
  EXPECT_NE(errorOf("[input]\npath = \"x\"\n").find("version"), std::string::npos);
  const std::string message = errorOf("version = 1\n[input\n");
  EXPECT_NE(message.find("run.toml:2"), std::string::npos) << message;
}

TEST(Config, SetOverridesWithTypedOrBareValues) {
  Config config;
  config.set("input.slice_spacing=2.5");
  config.set("input.format=vdb");  // bare word -> string
  config.set("input.pixel_spacing=[0.5, 0.25]");
  EXPECT_DOUBLE_EQ(config.getFloat("input.slice_spacing"), 2.5);
  EXPECT_EQ(config.getString("input.format"), "vdb");
  EXPECT_EQ(config.getFloatArray("input.pixel_spacing"), (std::vector<double>{0.5, 0.25}));
  EXPECT_EQ(config.origin("input.format"), "--set input.format");
  EXPECT_THROW(config.set("input.nope=1"), ConfigError);
  EXPECT_THROW(config.set("input.slice_spacing=abc"), ConfigError);
  EXPECT_THROW(config.set("novalue"), ConfigError);
}

TEST(Config, ResolvedTomlParsesBackToTheSameValues) {
  Config config;
  config.set("input.path=\"stack/*.tif\"");
  config.set("input.slice_indices=[3, 5, 9]");
  Config again = Config::parse(config.toToml(), "resolved.toml");
  EXPECT_EQ(again.getString("input.path"), "stack/*.tif");
  EXPECT_EQ(again.getIntArray("input.slice_indices"), (std::vector<int64_t>{3, 5, 9}));
  EXPECT_EQ(again.toToml(), config.toToml());
}

TEST(Config, EveryExampleConfigLoads) {
  const std::filesystem::path folder = std::filesystem::path(GRAINMESH_SOURCE_DIR) / "config";
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    if (entry.path().extension() != ".toml") continue;
    EXPECT_NO_THROW(Config::load(entry.path())) << entry.path();
    ++count;
  }
  EXPECT_GT(count, 0);
}

TEST(Config, EveryKeyIsDocumented) {
  std::ifstream stream(std::filesystem::path(GRAINMESH_SOURCE_DIR) / "docs" / "configuration.md");
  std::stringstream text;
  text << stream.rdbuf();
  for (const ConfigKey& key : Config::schema()) {
    std::string needle = "`";
    needle.append(key.path()).append("`");
    EXPECT_NE(text.str().find(needle), std::string::npos) << key.path() << " missing from docs";
  }
}

}  // namespace
}  // namespace grainmesh
