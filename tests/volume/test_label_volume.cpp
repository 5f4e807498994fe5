// LabelVolume: the sparse OpenVDB store and its .vdb files.
#include <gtest/gtest.h>

#include <fstream>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/volume/label_volume.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::ScratchDir;

MemoryVolume twoRegions(Dims dims, bool optical) {
  VolumeHeader header;
  header.dims = dims;
  header.spacing = {0.4, 0.4, 5.0};
  header.origin = {0.0, 1.0, -3.0};
  header.hasOptical = optical;
  for (int32_t z = 0; z < dims.nz; z += 2) header.knownSlices.push_back(z);
  MemoryVolume volume(header);
  for (int64_t z = 0; z < dims.nz; ++z)
    for (int64_t y = 0; y < dims.ny; ++y)
      for (int64_t x = 0; x < dims.nx; ++x) {
        volume.label(x, y, z) = header.isKnown(z) ? (x < dims.nx / 2 ? 3 : 9) : kUnknownLabel;
        if (optical) volume.grey(x, y, z) = x == dims.nx / 2 ? 0.1f : 0.9f;
      }
  return volume;
}

TEST(LabelVolume, StartsUnknownAndReadsVoidOutside) {
  VolumeHeader header;
  header.dims = {4, 4, 4};
  LabelVolume volume(header);
  EXPECT_EQ(volume.label(0, 0, 0), kUnknownLabel);
  EXPECT_EQ(volume.label(-1, 0, 0), kVoidLabel);
  EXPECT_EQ(volume.label(0, 4, 0), kVoidLabel);
}

TEST(LabelVolume, UniformRegionsCollapseIntoTiles) {
  VolumeHeader header;
  header.dims = {64, 64, 64};
  header.knownSlices.resize(64);
  for (int32_t z = 0; z < 64; ++z) header.knownSlices[z] = z;
  LabelVolume uniform(header);
  std::vector<int32_t> slice(64 * 64, 5);
  for (int64_t y = 0; y < 64; ++y) slice[y * 64 + 63] = 6;  // one column of leaves differs
  for (int64_t z = 0; z < 64; ++z) uniform.setLabelSlice(z, slice);
  uniform.prune();
  // 8^3 leaves: 512 in all; only the 64 touching x = 63 keep per-voxel storage.
  EXPECT_EQ(uniform.stats().leafNodes, 64);
  EXPECT_EQ(uniform.label(10, 20, 30), 5);
  EXPECT_EQ(uniform.label(63, 20, 30), 6);
}

TEST(LabelVolume, CopyLabelsPadsWithVoid) {
  MemoryVolume dense = twoRegions({4, 3, 2}, false);
  LabelVolume volume = LabelVolume::fromReader(dense);
  std::vector<int32_t> block(6 * 5 * 1);
  volume.copyLabels(VoxelBox{-1, -1, 0, 5, 4, 1}, block);
  EXPECT_EQ(block[0], kVoidLabel);
  EXPECT_EQ(block[1 * 6 + 1], 3);   // voxel (0,0,0)
  EXPECT_EQ(block[1 * 6 + 4], 9);   // voxel (3,0,0)
  EXPECT_EQ(block[4 * 6 + 5], kVoidLabel);
}

TEST(VdbVolume, RoundTripKeepsEverything) {
  ScratchDir dir;
  MemoryVolume dense = twoRegions({20, 12, 9}, true);
  auto writer = openVolumeWriter(dir / "v.vdb", dense.header());
  copyVolume(dense, *writer);
  writer->commit();
  auto reader = openVolumeReader(dir / "v.vdb");
  const VolumeHeader& header = reader->header();
  EXPECT_EQ(header.dims, dense.header().dims);
  EXPECT_EQ(header.spacing, dense.header().spacing);
  EXPECT_EQ(header.origin, dense.header().origin);
  EXPECT_EQ(header.knownSlices, dense.header().knownSlices);
  EXPECT_TRUE(header.hasOptical);
  MemoryVolume copy = MemoryVolume::readAll(*reader);
  EXPECT_EQ(copy.labels(), dense.labels());
  EXPECT_EQ(copy.optical(), dense.optical());
}

TEST(VdbVolume, HdfToVdbToHdfIsLossless) {
  ScratchDir dir;
  MemoryVolume dense = twoRegions({17, 9, 5}, true);
  auto h5 = openVolumeWriter(dir / "a.h5", dense.header());
  copyVolume(dense, *h5);
  h5->commit();
  auto fromH5 = openVolumeReader(dir / "a.h5");
  auto vdb = openVolumeWriter(dir / "b.vdb", fromH5->header());
  copyVolume(*fromH5, *vdb);
  vdb->commit();
  auto fromVdb = openVolumeReader(dir / "b.vdb");
  auto back = openVolumeWriter(dir / "c.h5", fromVdb->header());
  copyVolume(*fromVdb, *back);
  back->commit();
  auto final = openVolumeReader(dir / "c.h5");
  MemoryVolume copy = MemoryVolume::readAll(*final);
  EXPECT_EQ(copy.labels(), dense.labels());
  EXPECT_EQ(copy.optical(), dense.optical());
  EXPECT_EQ(final->header().knownSlices, dense.header().knownSlices);
  EXPECT_EQ(final->header().spacing, dense.header().spacing);
}

TEST(VdbVolume, TruncatedOrForeignFileIsAnInputError) {
  ScratchDir dir;
  MemoryVolume dense = twoRegions({32, 32, 16}, true);
  auto writer = openVolumeWriter(dir / "v.vdb", dense.header());
  copyVolume(dense, *writer);
  writer->commit();
  std::filesystem::resize_file(dir / "v.vdb", std::filesystem::file_size(dir / "v.vdb") / 3);
  EXPECT_THROW(openVolumeReader(dir / "v.vdb"), InputError);
  {
    std::ofstream text(dir / "w.vdb");
    text << "not a vdb";
  }
  EXPECT_THROW(openVolumeReader(dir / "w.vdb"), InputError);
  EXPECT_THROW(openVolumeReader(dir / "missing.vdb"), InputError);
}

}  // namespace
}  // namespace grainmesh
