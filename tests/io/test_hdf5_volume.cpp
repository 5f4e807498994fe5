// HDF5 and DREAM.3D label volumes: round trips, conventions, bad input.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <numeric>
#include <string>
#include <thread>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "hdf5_object_times.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::ScratchDir;

MemoryVolume makeVolume(Dims dims, bool optical, std::vector<int32_t> known) {
  VolumeHeader header;
  header.dims = dims;
  header.spacing = {0.5, 0.25, 3.0};
  header.origin = {1.0, -2.0, 10.0};
  header.hasOptical = optical;
  header.knownSlices = known;
  MemoryVolume volume(header);
  for (int64_t z = 0; z < dims.nz; ++z) {
    for (int64_t y = 0; y < dims.ny; ++y) {
      for (int64_t x = 0; x < dims.nx; ++x) {
        volume.label(x, y, z) = header.isKnown(z) ? static_cast<int32_t>((x / 2 + 3 * y + 7 * z) % 11) : kUnknownLabel;
        if (optical) volume.grey(x, y, z) = static_cast<float>((x + y + z) % 10) / 9.0f;
      }
    }
  }
  return volume;
}

// Writes `volume` to `path` through the HDF5 writer and commits it.
void writeVolumeFile(const std::filesystem::path& path, MemoryVolume& volume) {
  auto writer = openVolumeWriter(path, volume.header());
  copyVolume(volume, *writer);
  writer->commit();
}

// Writes a raw HDF5 file with a labels dataset of an arbitrary type, for bad-input tests.
void writeRawLabels(const std::filesystem::path& path, hid_t fileType, hid_t memoryType, const void* data,
                    std::vector<hsize_t> shape) {
  hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  hid_t space = H5Screate_simple(static_cast<int>(shape.size()), shape.data(), nullptr);
  hid_t dataset = H5Dcreate2(file, "/labels", fileType, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Dwrite(dataset, memoryType, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  H5Dclose(dataset);
  H5Sclose(space);
  H5Fclose(file);
}

void expectSameVolume(MemoryVolume& expected, VolumeReader& actual) {
  const VolumeHeader& a = expected.header();
  const VolumeHeader& b = actual.header();
  ASSERT_EQ(a.dims, b.dims);
  EXPECT_EQ(a.spacing, b.spacing);
  EXPECT_EQ(a.origin, b.origin);
  EXPECT_EQ(a.knownSlices, b.knownSlices);
  ASSERT_EQ(a.hasOptical, b.hasOptical);
  MemoryVolume copy = MemoryVolume::readAll(actual);
  EXPECT_EQ(expected.labels(), copy.labels());
  EXPECT_EQ(expected.optical(), copy.optical());
}

TEST(Hdf5Volume, RoundTripKeepsLabelsGreySpacingAndKnownSlices) {
  ScratchDir dir;
  MemoryVolume volume = makeVolume({7, 5, 9}, true, {0, 4, 8});
  writeVolumeFile(dir / "v.h5", volume);
  auto reader = openVolumeReader(dir / "v.h5");
  expectSameVolume(volume, *reader);
}

// No object times: an interpolated volume written twice gives the same bytes.
TEST(Hdf5Volume, FileCarriesNoObjectTimes) {
  ScratchDir dir;
  MemoryVolume volume = makeVolume({8, 6, 4}, true, {0, 3});
  writeVolumeFile(dir / "v.h5", volume);
  EXPECT_EQ(testing::countTimedHdf5Objects(dir / "v.h5"), 0);
}

TEST(Hdf5Volume, StoresAttributesInZyxOrderPerConventions) {
  ScratchDir dir;
  MemoryVolume volume = makeVolume({4, 3, 2}, false, {0, 1});
  writeVolumeFile(dir / "v.h5", volume);
  hid_t file = H5Fopen((dir / "v.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  hid_t dataset = H5Dopen2(file, "/labels", H5P_DEFAULT);
  hid_t space = H5Dget_space(dataset);
  hsize_t shape[3];
  ASSERT_EQ(H5Sget_simple_extent_dims(space, shape, nullptr), 3);
  EXPECT_EQ(shape[0], 2u);  // z
  EXPECT_EQ(shape[1], 3u);  // y
  EXPECT_EQ(shape[2], 4u);  // x
  hid_t attribute = H5Aopen(dataset, "spacing", H5P_DEFAULT);
  double spacing[3];
  H5Aread(attribute, H5T_NATIVE_DOUBLE, spacing);
  EXPECT_EQ(spacing[0], 3.0);   // sz
  EXPECT_EQ(spacing[2], 0.5);   // sx
  hid_t type = H5Dget_type(dataset);
  EXPECT_TRUE(H5Tequal(type, H5T_STD_I32LE) > 0);
  int32_t first[4];
  hsize_t start[3] = {0, 1, 0}, count[3] = {1, 1, 4};
  H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr);
  hsize_t memoryCount = 4;
  hid_t memory = H5Screate_simple(1, &memoryCount, nullptr);
  H5Dread(dataset, H5T_NATIVE_INT32, memory, space, H5P_DEFAULT, first);
  for (int x = 0; x < 4; ++x) EXPECT_EQ(first[x], volume.label(x, 1, 0));  // x varies fastest
  H5Sclose(memory);
  H5Tclose(type);
  H5Aclose(attribute);
  H5Sclose(space);
  H5Dclose(dataset);
  H5Fclose(file);
}

TEST(Hdf5Volume, WithoutKnownSliceListAllMinusTwoSlicesAreUnknown) {
  ScratchDir dir;
  std::vector<int32_t> data(2 * 3 * 4, 5);
  std::fill(data.begin() + 12, data.end(), kUnknownLabel);  // slice 1 unknown
  writeRawLabels(dir / "v.h5", H5T_STD_I32LE, H5T_NATIVE_INT32, data.data(), {2, 3, 4});
  auto reader = openVolumeReader(dir / "v.h5");
  EXPECT_EQ(reader->header().knownSlices, std::vector<int32_t>{0});
  EXPECT_EQ(reader->header().spacing, (std::array<double, 3>{1.0, 1.0, 1.0}));
  EXPECT_FALSE(reader->header().hasOptical);
}

TEST(Hdf5Volume, AcceptsNarrowIntegerTypes) {
  ScratchDir dir;
  std::vector<uint16_t> data(2 * 2 * 2, 65535);
  writeRawLabels(dir / "v.h5", H5T_STD_U16LE, H5T_NATIVE_UINT16, data.data(), {2, 2, 2});
  auto reader = openVolumeReader(dir / "v.h5");
  std::vector<int32_t> slice(4);
  reader->readLabels(0, slice);
  EXPECT_EQ(slice[0], 65535);
}

TEST(Hdf5VolumeBadInput, MissingFileNamesThePath) {
  try {
    openVolumeReader("/nonexistent/volume.h5");
    FAIL();
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("/nonexistent/volume.h5"), std::string::npos);
  }
}

TEST(Hdf5VolumeBadInput, FloatLabelsAreRejected) {
  ScratchDir dir;
  std::vector<float> data(8, 1.0f);
  writeRawLabels(dir / "v.h5", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, data.data(), {2, 2, 2});
  EXPECT_THROW(openVolumeReader(dir / "v.h5"), InputError);
}

TEST(Hdf5VolumeBadInput, WrongRankIsRejected) {
  ScratchDir dir;
  std::vector<int32_t> data(4, 1);
  writeRawLabels(dir / "v.h5", H5T_STD_I32LE, H5T_NATIVE_INT32, data.data(), {2, 2});
  EXPECT_THROW(openVolumeReader(dir / "v.h5"), InputError);
}

TEST(Hdf5VolumeBadInput, LabelsBelowMinusTwoAreRejected) {
  ScratchDir dir;
  std::vector<int32_t> data(8, 1);
  data[5] = -7;
  writeRawLabels(dir / "v.h5", H5T_STD_I32LE, H5T_NATIVE_INT32, data.data(), {2, 2, 2});
  auto reader = openVolumeReader(dir / "v.h5");
  std::vector<int32_t> slice(4);
  reader->readLabels(0, slice);
  try {
    reader->readLabels(1, slice);
    FAIL();
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("-7"), std::string::npos);
    EXPECT_NE(std::string(error.what()).find("z=1"), std::string::npos);
  }
}

TEST(Hdf5VolumeBadInput, LabelsAboveInt32MaxAreRejected) {
  ScratchDir dir;
  std::vector<int64_t> data(8, 1);
  data[2] = int64_t{std::numeric_limits<int32_t>::max()} + 1;
  writeRawLabels(dir / "v.h5", H5T_STD_I64LE, H5T_NATIVE_INT64, data.data(), {2, 2, 2});
  // The open-time scan (no /known_slices) already reads every slice.
  EXPECT_THROW(openVolumeReader(dir / "v.h5"), InputError);
}

TEST(Hdf5VolumeBadInput, PartlySegmentedSliceIsRejected) {
  ScratchDir dir;
  std::vector<int32_t> data(8, 1);
  data[1] = kUnknownLabel;
  writeRawLabels(dir / "v.h5", H5T_STD_I32LE, H5T_NATIVE_INT32, data.data(), {2, 2, 2});
  EXPECT_THROW(openVolumeReader(dir / "v.h5"), InputError);
}

TEST(Hdf5VolumeBadInput, NanOrNegativeGreyIsRejected) {
  for (float bad : {std::nanf(""), -0.5f, 1.5f}) {
    ScratchDir dir;
    MemoryVolume volume = makeVolume({3, 3, 2}, true, {0, 1});
    volume.grey(1, 1, 1) = bad;
    // Write through the raw API: our writer would happily store it.
    writeVolumeFile(dir / "v.h5", volume);
    auto reader = openVolumeReader(dir / "v.h5");
    std::vector<float> grey(9);
    reader->readOptical(0, grey);
    EXPECT_THROW(reader->readOptical(1, grey), InputError) << bad;
  }
}

TEST(Hdf5VolumeBadInput, OpticalOfAnotherShapeIsRejected) {
  ScratchDir dir;
  std::vector<int32_t> labels(8, 1);
  writeRawLabels(dir / "v.h5", H5T_STD_I32LE, H5T_NATIVE_INT32, labels.data(), {2, 2, 2});
  hid_t file = H5Fopen((dir / "v.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  hsize_t shape[3] = {2, 2, 3};
  hid_t space = H5Screate_simple(3, shape, nullptr);
  hid_t dataset = H5Dcreate2(file, "/optical", H5T_IEEE_F32LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Dclose(dataset);
  H5Sclose(space);
  H5Fclose(file);
  EXPECT_THROW(openVolumeReader(dir / "v.h5"), InputError);
}

TEST(Hdf5VolumeBadInput, TruncatedFileIsRejected) {
  ScratchDir dir;
  MemoryVolume volume = makeVolume({64, 64, 8}, true, {0, 1, 2, 3, 4, 5, 6, 7});
  writeVolumeFile(dir / "v.h5", volume);
  std::filesystem::resize_file(dir / "v.h5", std::filesystem::file_size(dir / "v.h5") / 2);
  EXPECT_THROW(
      {
        auto reader = openVolumeReader(dir / "v.h5");
        MemoryVolume::readAll(*reader);
      },
      InputError);
}

// Debian's libhdf5 is thread-safe, so whether HDF5 prints its error stack is
// set per thread: a failure in a worker thread (a disk-full write in the
// run's volume writer) printed some 40 lines of HDF5 internals to stderr.
TEST(Hdf5VolumeBadInput, FailureInAnotherThreadPrintsNothingFromHdf5) {
  ScratchDir dir;
  MemoryVolume volume = makeVolume({64, 64, 8}, true, {0, 1, 2, 3, 4, 5, 6, 7});
  writeVolumeFile(dir / "v.h5", volume);  // HDF5 used on this thread first
  std::filesystem::resize_file(dir / "v.h5", std::filesystem::file_size(dir / "v.h5") / 2);
  std::string error;
  ::testing::internal::CaptureStderr();
  std::thread reading([&] {
    try {
      auto reader = openVolumeReader(dir / "v.h5");
      MemoryVolume::readAll(*reader);
    } catch (const InputError& e) {
      error = e.what();
    }
  });
  reading.join();
  const std::string printed = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(error.find("v.h5"), std::string::npos) << error;
  EXPECT_EQ(printed, "");
}

TEST(Hdf5VolumeBadInput, NotAnHdf5File) {
  ScratchDir dir;
  {
    std::ofstream text(dir / "v.h5");
    text << "hello";
  }
  EXPECT_THROW(openVolumeReader(dir / "v.h5"), InputError);
}

// Adds /known_slices of `count` values, stored as `fileType`, to a file.
void addKnownSlices(const std::filesystem::path& path, hid_t fileType, hid_t memoryType, const void* data,
                    size_t count) {
  hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  const hsize_t size = count;
  hid_t space = H5Screate_simple(1, &size, nullptr);
  hid_t dataset = H5Dcreate2(file, "/known_slices", fileType, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Dwrite(dataset, memoryType, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  H5Dclose(dataset);
  H5Sclose(space);
  H5Fclose(file);
}

// Wide values are named as they are, not as HDF5's conversion clamps them.
TEST(Hdf5VolumeBadInput, WideValuesAreReportedUnclamped) {
  auto messageOf = [](const std::filesystem::path& path) {
    try {
      openVolumeReader(path);
    } catch (const InputError& error) {
      return std::string(error.what());
    }
    return std::string("accepted");
  };
  ScratchDir dir;
  std::vector<uint64_t> labels(8, 1);
  labels[3] = (uint64_t{1} << 63) + 5;
  writeRawLabels(dir / "u.h5", H5T_STD_U64LE, H5T_NATIVE_UINT64, labels.data(), {2, 2, 2});
  const std::string label = messageOf(dir / "u.h5");
  EXPECT_NE(label.find("label 9223372036854775813 at voxel (x=1, y=1, z=0)"), std::string::npos) << label;

  std::vector<int32_t> full(8, 1);
  writeRawLabels(dir / "k.h5", H5T_STD_I32LE, H5T_NATIVE_INT32, full.data(), {2, 2, 2});
  const std::vector<uint64_t> known{0, (uint64_t{1} << 32) + 3};
  addKnownSlices(dir / "k.h5", H5T_STD_U64LE, H5T_NATIVE_UINT64, known.data(), known.size());
  const std::string slice = messageOf(dir / "k.h5");
  EXPECT_NE(slice.find("known slice 4294967299 is outside the volume"), std::string::npos) << slice;
}

TEST(Hdf5VolumeBadInput, DuplicateOrOutOfRangeKnownSlices) {
  for (std::vector<int32_t> known : {std::vector<int32_t>{0, 0}, std::vector<int32_t>{0, 5}}) {
    ScratchDir dir;
    std::vector<int32_t> labels(8, 1);
    writeRawLabels(dir / "v.h5", H5T_STD_I32LE, H5T_NATIVE_INT32, labels.data(), {2, 2, 2});
    addKnownSlices(dir / "v.h5", H5T_STD_I32LE, H5T_NATIVE_INT32, known.data(), known.size());
    EXPECT_THROW(openVolumeReader(dir / "v.h5"), InputError);
  }
}

// Replaces a file's /known_slices by `known`.
void replaceKnownSlices(const std::filesystem::path& path, const std::vector<int32_t>& known) {
  hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  ASSERT_GE(H5Ldelete(file, "/known_slices", H5P_DEFAULT), 0);
  const hsize_t count = known.size();
  hid_t space = H5Screate_simple(1, &count, nullptr);
  hid_t dataset = H5Dcreate2(file, "/known_slices", H5T_STD_I32LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(dataset, 0);
  if (!known.empty()) {
    ASSERT_GE(H5Dwrite(dataset, H5T_NATIVE_INT32, H5S_ALL, H5S_ALL, H5P_DEFAULT, known.data()), 0);
  }
  H5Dclose(dataset);
  H5Sclose(space);
  H5Fclose(file);
}

void expectOpenFails(const std::filesystem::path& path, std::initializer_list<std::string> parts) {
  try {
    openVolumeReader(path);
    ADD_FAILURE() << "no error opening " << path;
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    for (const std::string& part : parts) EXPECT_NE(message.find(part), std::string::npos) << message;
  }
}

// Unlisted slices read as -2 without being read, so labels in them were
// replaced by interpolated ones without a word.
TEST(Hdf5VolumeBadInput, LabelsInSlicesMissingFromKnownSlicesAreRejected) {
  ScratchDir dir;
  std::vector<int32_t> all(10);
  std::iota(all.begin(), all.end(), 0);
  MemoryVolume volume = makeVolume({4, 3, 10}, false, all);
  writeVolumeFile(dir / "v.h5", volume);
  replaceKnownSlices(dir / "v.h5", {0, 9});
  expectOpenFails(dir / "v.h5", {"slice 1 is not listed in /known_slices (2 of 10 slices listed)",
                                 fmt::format("voxel (x=0, y=0) holds label {}", volume.label(0, 0, 1)),
                                 "expected -2 (unknown)"});
  // An empty list names the labelled slice, not "0 known slices".
  replaceKnownSlices(dir / "v.h5", {});
  expectOpenFails(dir / "v.h5", {"slice 0 is not listed in /known_slices (0 of 10 slices listed)"});
  // A label deep inside a slice that is otherwise -2.
  MemoryVolume sparse = makeVolume({4, 3, 10}, false, {0, 9});
  sparse.label(3, 2, 6) = 4;
  writeVolumeFile(dir / "s.h5", sparse);
  expectOpenFails(dir / "s.h5", {"slice 6 is not listed", "voxel (x=3, y=2) holds label 4"});
  sparse.label(3, 2, 6) = kUnknownLabel;
  writeVolumeFile(dir / "s.h5", sparse);
  auto reader = openVolumeReader(dir / "s.h5");
  expectSameVolume(sparse, *reader);
}

// A stand-in for a compression filter that a reading HDF5 may lack.
constexpr H5Z_filter_t kTestFilterId = 400;  // 256..511: reserved for testing
size_t xorFilter(unsigned, size_t, const unsigned[], size_t bytes, size_t*, void** buffer) {
  auto* data = static_cast<unsigned char*>(*buffer);
  for (size_t i = 0; i < bytes; ++i) data[i] ^= 0x5a;
  return bytes;
}
const H5Z_class2_t kTestFilter = {H5Z_CLASS_T_VERS, kTestFilterId, 1, 1, "grainmesh-test-xor", nullptr, nullptr,
                                  xorFilter};

// /labels (2, 3, 4) int32, one chunk per slice, through `filter`; false if HDF5 refuses it.
bool writeFilteredLabels(const std::filesystem::path& path, H5Z_filter_t filter, unsigned flags,
                         const std::vector<int32_t>& data) {
  const hsize_t shape[3] = {2, 3, 4}, chunk[3] = {1, 3, 4};
  hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  hid_t space = H5Screate_simple(3, shape, nullptr);
  hid_t properties = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(properties, 3, chunk);
  bool ok = H5Pset_filter(properties, filter, flags, 0, nullptr) >= 0;
  hid_t dataset = ok ? H5Dcreate2(file, "/labels", H5T_STD_I32LE, space, H5P_DEFAULT, properties, H5P_DEFAULT) : -1;
  ok = dataset >= 0 && H5Dwrite(dataset, H5T_NATIVE_INT32, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) >= 0;
  if (dataset >= 0) H5Dclose(dataset);
  H5Pclose(properties);
  H5Sclose(space);
  H5Fclose(file);
  H5Eclear2(H5E_DEFAULT);
  return ok;
}

// Reading through a missing filter failed as "cannot read label slice 0
// (truncated or damaged file?)".
TEST(Hdf5VolumeBadInput, UnavailableFilterIsNamedWhenOpening) {
  std::vector<int32_t> data(24);
  std::iota(data.begin(), data.end(), 0);
  for (unsigned flags : {0u, unsigned{H5Z_FLAG_OPTIONAL}}) {  // h5py marks LZF, Blosc etc. optional
    ScratchDir dir;
    ASSERT_GE(H5Zregister(&kTestFilter), 0);
    ASSERT_TRUE(writeFilteredLabels(dir / "v.h5", kTestFilterId, flags, data));
    {
      auto reader = openVolumeReader(dir / "v.h5");  // with the filter, the file reads
      EXPECT_EQ(MemoryVolume::readAll(*reader).labels(), data);
    }
    ASSERT_GE(H5Zunregister(kTestFilterId), 0);
    expectOpenFails(dir / "v.h5", {"dataset /labels is compressed with HDF5 filter 400 (grainmesh-test-xor)",
                                   "cannot decode"});
  }
}

// An optional filter HDF5 did not have when writing was skipped for every
// chunk (filter mask), so the file reads without it.
TEST(Hdf5Volume, OptionalFilterSkippedWhenWritingStillReads) {
  ScratchDir dir;
  std::vector<int32_t> data(24, 3);
  if (H5Zfilter_avail(32000) > 0) GTEST_SKIP() << "an LZF plugin is installed: the file would be compressed";
  // HDF5 1.10 accepts an unregistered optional filter (LZF's id) and skips it.
  ASSERT_TRUE(writeFilteredLabels(dir / "v.h5", 32000, H5Z_FLAG_OPTIONAL, data));
  auto reader = openVolumeReader(dir / "v.h5");
  EXPECT_EQ(MemoryVolume::readAll(*reader).labels(), data);
}

TEST(Hdf5Writer, UncommittedWriterLeavesNoFile) {
  ScratchDir dir;
  MemoryVolume volume = makeVolume({4, 4, 4}, false, {0, 1, 2, 3});
  {
    auto writer = openVolumeWriter(dir / "v.h5", volume.header());
    std::vector<int32_t> slice(16, 1);
    writer->writeLabels(0, slice);
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "v.h5"));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(Hdf5Writer, CommitWithMissingSlicesFailsAndLeavesNoFile) {
  ScratchDir dir;
  MemoryVolume volume = makeVolume({4, 4, 4}, false, {0, 1, 2, 3});
  {
    auto writer = openVolumeWriter(dir / "v.h5", volume.header());
    std::vector<int32_t> slice(16, 1);
    writer->writeLabels(0, slice);
    EXPECT_THROW(writer->commit(), Error);
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "v.h5"));
}

TEST(Hdf5Writer, ReplacesAnExistingFileOnlyOnCommit) {
  ScratchDir dir;
  MemoryVolume first = makeVolume({4, 4, 2}, false, {0, 1});
  writeVolumeFile(dir / "v.h5", first);
  const auto sizeBefore = std::filesystem::file_size(dir / "v.h5");
  {
    MemoryVolume second = makeVolume({40, 40, 2}, false, {0, 1});
    auto failing = openVolumeWriter(dir / "v.h5", second.header());
    std::vector<int32_t> slice(1600, 2);
    failing->writeLabels(0, slice);
  }  // abandoned
  EXPECT_EQ(std::filesystem::file_size(dir / "v.h5"), sizeBefore);
  auto reader = openVolumeReader(dir / "v.h5");
  EXPECT_EQ(reader->header().dims, (Dims{4, 4, 2}));
}

// DREAM.3D: FeatureIds (z, y, x, 1) with the image geometry beside it.
void writeDream3d(const std::filesystem::path& path, const std::vector<int32_t>& ids, Dims dims,
                  std::array<float, 3> spacing, std::array<float, 3> origin) {
  hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  hid_t properties = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(properties, 1);
  hsize_t shape[4] = {static_cast<hsize_t>(dims.nz), static_cast<hsize_t>(dims.ny), static_cast<hsize_t>(dims.nx), 1};
  hid_t space = H5Screate_simple(4, shape, nullptr);
  hid_t dataset = H5Dcreate2(file, "/DataContainers/ImageDataContainer/CellData/FeatureIds", H5T_STD_I32LE, space,
                             properties, H5P_DEFAULT, H5P_DEFAULT);
  H5Dwrite(dataset, H5T_NATIVE_INT32, H5S_ALL, H5S_ALL, H5P_DEFAULT, ids.data());
  H5Dclose(dataset);
  H5Sclose(space);
  auto writeVector = [&](const char* name, hid_t type, hid_t memoryType, const void* data) {
    hsize_t three = 3;
    hid_t vectorSpace = H5Screate_simple(1, &three, nullptr);
    const std::string fullName = std::string("/DataContainers/ImageDataContainer/_SIMPL_GEOMETRY/") + name;
    hid_t vector = H5Dcreate2(file, fullName.c_str(), type, vectorSpace, properties, H5P_DEFAULT, H5P_DEFAULT);
    H5Dwrite(vector, memoryType, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
    H5Dclose(vector);
    H5Sclose(vectorSpace);
  };
  const int64_t dimensions[3] = {dims.nx, dims.ny, dims.nz};
  writeVector("DIMENSIONS", H5T_STD_I64LE, H5T_NATIVE_INT64, dimensions);
  writeVector("SPACING", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, spacing.data());
  writeVector("ORIGIN", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, origin.data());
  H5Pclose(properties);
  H5Fclose(file);
}

TEST(Dream3dVolume, ReadsFeatureIdsAndGeometry) {
  ScratchDir dir;
  const Dims dims{5, 4, 3};
  std::vector<int32_t> ids(dims.voxels());
  std::iota(ids.begin(), ids.end(), 0);
  writeDream3d(dir / "grains.dream3d", ids, dims, {0.5f, 0.5f, 2.0f}, {1.0f, 2.0f, 3.0f});
  auto reader = openVolumeReader(dir / "grains.dream3d");
  EXPECT_EQ(reader->header().dims, dims);
  EXPECT_EQ(reader->header().spacing, (std::array<double, 3>{0.5, 0.5, 2.0}));
  EXPECT_EQ(reader->header().origin, (std::array<double, 3>{1.0, 2.0, 3.0}));
  EXPECT_EQ(reader->header().knownSlices.size(), 3u);
  MemoryVolume copy = MemoryVolume::readAll(*reader);
  EXPECT_EQ(copy.labels(), ids);
}

TEST(Dream3dVolume, ConfigurableArrayPathAndClearErrorWhenMissing) {
  ScratchDir dir;
  const Dims dims{2, 2, 2};
  writeDream3d(dir / "g.dream3d", std::vector<int32_t>(8, 1), dims, {1, 1, 1}, {0, 0, 0});
  VolumeReadOptions options;
  options.dream3dFeatureIds = "/DataContainers/Other/CellData/FeatureIds";
  try {
    openVolumeReader(dir / "g.dream3d", options);
    FAIL();
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("/DataContainers/Other/CellData/FeatureIds"), std::string::npos);
  }
}

TEST(SharedData, FerriteSectionsFollowTheConventions) {
  const auto path = testing::sharedDataFile("ferrite_ebsd.h5");
  if (path.empty()) GTEST_SKIP() << "../shared/data not present";
  auto reader = openVolumeReader(path);
  EXPECT_EQ(reader->header().dims, (Dims{35, 40, 59}));
  EXPECT_TRUE(reader->header().hasOptical);
  EXPECT_TRUE(reader->header().fullySegmented());
  EXPECT_NEAR(reader->header().spacing[2], 0.12, 1e-12);
  const LabelSummary summary = summarizeLabels(*reader);
  EXPECT_EQ(summary.distinctLabels, 99);
}

}  // namespace
}  // namespace grainmesh
