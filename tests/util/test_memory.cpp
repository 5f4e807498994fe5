#include "grainmesh/util/memory.hpp"

#include <gtest/gtest.h>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

TEST(ParseBytes, UnitsAndPlainCounts) {
  EXPECT_EQ(parseBytes("2GiB"), int64_t{2} << 30);
  EXPECT_EQ(parseBytes("512 MiB"), int64_t{512} << 20);
  EXPECT_EQ(parseBytes("1.5g"), int64_t{3} << 29);
  EXPECT_EQ(parseBytes("1000"), 1000);
  EXPECT_EQ(parseBytes("2GB"), 2000000000);
  EXPECT_EQ(parseBytes("1e3 kb"), 1000000);
}

// Sizes that once overflowed to a negative budget, or were read oddly.
TEST(ParseBytes, TooLargeOrMalformedSizesAreConfigErrors) {
  for (const char* text : {"1e30", "9223372036854775807", "9e99", "5 EiB"}) {
    EXPECT_THROW(parseBytes(text), ConfigError) << text;
  }
  EXPECT_THROW(
      {
        try {
          parseBytes("1e30");
        } catch (const ConfigError& error) {
          EXPECT_NE(std::string(error.what()).find("too large"), std::string::npos) << error.what();
          throw;
        }
      },
      ConfigError);
  for (const char* text : {"lots", "0x100000000", "2 G i B", "-1GiB", "nan", "inf", "", "GiB", "1..5GiB"}) {
    EXPECT_THROW(parseBytes(text), ConfigError) << text;
  }
}

}  // namespace
}  // namespace grainmesh
