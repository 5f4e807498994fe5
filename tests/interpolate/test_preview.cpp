#include "grainmesh/interpolate/preview.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include "grainmesh/errors.hpp"
#include "grainmesh/interpolate/interpolate.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

uint32_t bigEndian(const std::string& bytes, size_t at) {
  uint32_t value = 0;
  for (size_t i = 0; i < 4; ++i) value = (value << 8) | static_cast<unsigned char>(bytes[at + i]);
  return value;
}

TEST(InterpolatePreview, WritesPanelsSideBySide) {
  VolumeHeader header;
  header.dims = {40, 30, 6};
  header.knownSlices = {0, 5};
  header.hasOptical = true;
  MemoryVolume sparse(header);
  for (int64_t z : {0, 5}) {
    for (int64_t i = 0; i < 1200; ++i) sparse.labels()[z * 1200 + i] = (i % 40) < 10 + 2 * z ? 1 : 2;
  }
  MemoryVolume result(interpolatedHeader(header));
  interpolate(sparse, result, {});
  grainmesh::testing::ScratchDir dir;
  writeInterpolationPreview(dir / "p.png", sparse, result, &result, 2);
  std::ifstream file(dir / "p.png", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 33u);
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  // Six panels (lower, nearest, result, upper, truth, grey) of 40 x 30 voxels
  // at 7 pixels per voxel, 4-pixel separators.
  EXPECT_EQ(bigEndian(bytes, 16), 6u * 280u + 5u * 4u);
  EXPECT_EQ(bigEndian(bytes, 20), 210u);
  EXPECT_THROW(writeInterpolationPreview(dir / "q.png", sparse, result, nullptr, 6), ConfigError);
  EXPECT_FALSE(std::filesystem::exists(dir / "q.png"));
}

TEST(InterpolatePreview, LabelColoursAreStableAndDistinct) {
  EXPECT_EQ(labelColour(kVoidLabel), (std::array<uint8_t, 3>{0, 0, 0}));
  EXPECT_EQ(labelColour(12), labelColour(12));
  EXPECT_NE(labelColour(12), labelColour(13));
}

}  // namespace
}  // namespace grainmesh
