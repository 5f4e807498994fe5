// The slice cache: the same labels as its source, each slice read once while
// it stays within the capacity, least recently read first out.
#include <gtest/gtest.h>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/slice_cache.hpp"

namespace grainmesh {
namespace {

// Counts the slices read from the memory volume beneath.
class CountingReader final : public VolumeReader {
 public:
  explicit CountingReader(MemoryVolume& volume) : volume_(volume) {}
  const VolumeHeader& header() const override { return volume_.header(); }
  std::string source() const override { return "counting reader"; }
  void readLabels(int64_t z, std::span<int32_t> labels) override {
    ++reads;
    volume_.readLabels(z, labels);
  }
  void readOptical(int64_t z, std::span<float> grey) override { volume_.readOptical(z, grey); }
  int reads = 0;

 private:
  MemoryVolume& volume_;
};

MemoryVolume numberedVolume() {
  VolumeHeader header;
  header.dims = {5, 4, 6};
  MemoryVolume volume(header);
  for (int64_t z = 0; z < 6; ++z)
    for (int64_t y = 0; y < 4; ++y)
      for (int64_t x = 0; x < 5; ++x) volume.label(x, y, z) = static_cast<int32_t>(100 * z + 10 * y + x);
  return volume;
}

TEST(SliceCache, ReturnsTheSourceSlicesAndReadsEachOnceWithinCapacity) {
  MemoryVolume volume = numberedVolume();
  CountingReader counting(volume);
  SliceCacheReader cache(counting, 3);
  std::vector<int32_t> slice(20), expected(20);
  for (int64_t z : {0, 1, 2, 1, 0, 2, 2}) {
    cache.readLabels(z, slice);
    volume.readLabels(z, expected);
    EXPECT_EQ(slice, expected) << "slice " << z;
  }
  EXPECT_EQ(counting.reads, 3);
  EXPECT_EQ(cache.stats().hits, 4);
  EXPECT_EQ(cache.stats().misses, 3);
}

TEST(SliceCache, DropsTheLeastRecentlyReadSliceWhenFull) {
  MemoryVolume volume = numberedVolume();
  CountingReader counting(volume);
  SliceCacheReader cache(counting, 2);
  std::vector<int32_t> slice(20);
  cache.readLabels(0, slice);
  cache.readLabels(1, slice);
  cache.readLabels(0, slice);  // 1 is now the least recent
  cache.readLabels(2, slice);  // drops 1
  EXPECT_EQ(counting.reads, 3);
  cache.readLabels(0, slice);
  EXPECT_EQ(counting.reads, 3);
  cache.readLabels(1, slice);
  EXPECT_EQ(counting.reads, 4);
  EXPECT_EQ(slice[7], 100 + 10 + 2);
}

TEST(SliceCache, RejectsAZeroCapacityAndAWrongBuffer) {
  MemoryVolume volume = numberedVolume();
  EXPECT_THROW(SliceCacheReader(volume, 0), ConfigError);
  SliceCacheReader cache(volume, 1);
  std::vector<int32_t> tooSmall(19);
  EXPECT_THROW(cache.readLabels(0, tooSmall), ConfigError);
}

}  // namespace
}  // namespace grainmesh
