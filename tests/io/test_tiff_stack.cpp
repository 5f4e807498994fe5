#include <fmt/format.h>
#include <gtest/gtest.h>
#include <tiffio.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <thread>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/tiff_stack.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

namespace fs = std::filesystem;
using testing::ScratchDir;

// Deterministic labels of slice `index`: distinct per pixel and slice, below `limit`.
std::vector<int32_t> labelPattern(int64_t nx, int64_t ny, int32_t index, int64_t limit) {
  std::vector<int32_t> labels(nx * ny);
  for (int64_t i = 0; i < nx * ny; ++i)
    labels[i] = static_cast<int32_t>((i * 7919 + index * 104729) % limit);
  return labels;
}

std::vector<float> greyPattern(int64_t nx, int64_t ny, int32_t index) {
  std::vector<float> grey(nx * ny);
  for (int64_t i = 0; i < nx * ny; ++i)
    grey[i] = static_cast<float>((i * 37 + index * 11) % 101) / 100.0f;
  return grey;
}

// Expects `call` to throw E with a message containing every one of `parts`.
template <class E, class Call>
void expectError(Call&& call, std::initializer_list<std::string> parts) {
  try {
    call();
    ADD_FAILURE() << "no exception thrown";
  } catch (const E& error) {
    const std::string message = error.what();
    for (const std::string& part : parts)
      EXPECT_NE(message.find(part), std::string::npos) << message;
  } catch (const std::exception& error) {
    ADD_FAILURE() << "wrong exception type: " << error.what();
  }
}

// A TIFF written directly with libtiff, for layouts our writer refuses to produce.
struct RawTiff {
  uint32_t width = 4, height = 3;
  uint16_t bits = 8, sampleFormat = SAMPLEFORMAT_UINT, samplesPerPixel = 1;
  int pages = 1;
};

template <class Sample>
void writeRawTiff(const fs::path& path, const RawTiff& spec, const std::vector<Sample>& pixels) {
  TIFF* tiff = TIFFOpen(path.c_str(), "w");
  ASSERT_NE(tiff, nullptr);
  for (int page = 0; page < spec.pages; ++page) {
    TIFFSetField(tiff, TIFFTAG_IMAGEWIDTH, spec.width);
    TIFFSetField(tiff, TIFFTAG_IMAGELENGTH, spec.height);
    TIFFSetField(tiff, TIFFTAG_BITSPERSAMPLE, spec.bits);
    TIFFSetField(tiff, TIFFTAG_SAMPLESPERPIXEL, spec.samplesPerPixel);
    TIFFSetField(tiff, TIFFTAG_SAMPLEFORMAT, spec.sampleFormat);
    TIFFSetField(tiff, TIFFTAG_PHOTOMETRIC,
                 spec.samplesPerPixel == 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
    TIFFSetField(tiff, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    TIFFSetField(tiff, TIFFTAG_ROWSPERSTRIP, spec.height);
    const size_t rowValues = size_t{spec.width} * spec.samplesPerPixel;
    ASSERT_EQ(pixels.size(), rowValues * spec.height);
    for (uint32_t y = 0; y < spec.height; ++y) {
      std::vector<Sample> row(pixels.begin() + y * rowValues, pixels.begin() + (y + 1) * rowValues);
      ASSERT_GE(TIFFWriteScanline(tiff, row.data(), y, 0), 0);
    }
    ASSERT_TRUE(TIFFWriteDirectory(tiff));
  }
  TIFFClose(tiff);
}

// An uncompressed 8-bit TIFF laid out with its directory before the pixels
// (as ImageJ writes them), so cutting the file short loses pixels, not the header.
void writeDirectoryFirstTiff(const fs::path& path, uint16_t width, uint16_t height) {
  std::vector<unsigned char> bytes = {'I', 'I', 42, 0, 8, 0, 0, 0};
  auto put16 = [&](uint32_t v) { bytes.push_back(v & 0xff), bytes.push_back((v >> 8) & 0xff); };
  auto put32 = [&](uint32_t v) { put16(v & 0xffff), put16(v >> 16); };
  const uint16_t entries = 9;
  const uint32_t dataOffset = 8 + 2 + entries * 12 + 4;
  auto entry = [&](uint16_t tag, uint16_t type, uint32_t value) {
    put16(tag), put16(type), put32(1);
    if (type == 3)
      put16(value), put16(0);
    else
      put32(value);
  };
  put16(entries);
  entry(256, 3, width);
  entry(257, 3, height);
  entry(258, 3, 8);
  entry(259, 3, 1);
  entry(262, 3, 1);
  entry(273, 4, dataOffset);
  entry(277, 3, 1);
  entry(278, 3, height);
  entry(279, 4, uint32_t{width} * height);
  put32(0);
  ASSERT_EQ(bytes.size(), dataOffset);
  for (uint32_t i = 0; i < uint32_t{width} * height; ++i)
    bytes.push_back(static_cast<unsigned char>(i % 251));
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

void writeText(const fs::path& path, const std::string& text) {
  std::ofstream(path) << text;
}

constexpr int64_t kNx = 23, kNy = 17;

TEST(TiffStack, RoundTripLabelsOfEveryBitDepthWithIrregularSlicesAndGrey) {
  for (int bits : {8, 16, 32}) {
    SCOPED_TRACE(bits);
    ScratchDir dir;
    const int64_t limit = bits == 8 ? 256 : bits == 16 ? 65536 : int64_t{1} << 31;
    TiffStackOptions options;
    for (int32_t index : {9, 3, 5}) {  // any order on input
      const fs::path file = dir / fmt::format("seg_{:04d}.tif", index);
      writeTiffLabels(file, labelPattern(kNx, kNy, index, limit), kNx, kNy,
                      TiffWriteOptions{.bitsPerSample = bits});
      options.labelFiles.push_back(file);
    }
    for (int32_t index = 3; index <= 9; ++index) {
      const fs::path file = dir / fmt::format("grey{}.tiff", index);
      writeTiffGrey(file, greyPattern(kNx, kNy, index), kNx, kNy,
                    TiffWriteOptions{.bitsPerSample = 32});
      options.greyFiles.push_back(file);
    }
    options.sliceSpacing = 2.5;
    options.pixelSpacingX = 0.25;
    options.pixelSpacingY = 0.5;
    options.origin = {10.0, 20.0, 30.0};

    auto reader = openTiffStackReader(options);
    const VolumeHeader& header = reader->header();
    EXPECT_EQ(header.dims, (Dims{kNx, kNy, 7}));
    EXPECT_EQ(header.spacing, (std::array<double, 3>{0.25, 0.5, 2.5}));
    EXPECT_EQ(header.origin, (std::array<double, 3>{10.0, 20.0, 30.0 + 3 * 2.5}));
    EXPECT_EQ(header.knownSlices, (std::vector<int32_t>{0, 2, 6}));
    EXPECT_TRUE(header.hasOptical);

    std::vector<int32_t> labels(kNx * kNy);
    std::vector<float> grey(kNx * kNy);
    for (int64_t z = 0; z < 7; ++z) {
      const int32_t index = static_cast<int32_t>(z + 3);
      reader->readLabels(z, labels);
      if (index == 3 || index == 5 || index == 9) {
        EXPECT_EQ(labels, labelPattern(kNx, kNy, index, limit)) << "z=" << z;
      } else {
        EXPECT_TRUE(std::all_of(labels.begin(), labels.end(),
                                [](int32_t l) { return l == kUnknownLabel; }));
      }
      reader->readOptical(z, grey);
      EXPECT_EQ(grey, greyPattern(kNx, kNy, index)) << "z=" << z;  // float: exact
    }
  }
}

TEST(TiffStack, RoundTripIntegerGreyIsNormalised) {
  for (int bits : {8, 16}) {
    SCOPED_TRACE(bits);
    ScratchDir dir;
    const std::vector<float> grey = greyPattern(kNx, kNy, 0);
    writeTiffLabels(dir / "l1.tif", labelPattern(kNx, kNy, 1, 100), kNx, kNy,
                    TiffWriteOptions{.bitsPerSample = 8});
    writeTiffGrey(dir / "g1.tif", grey, kNx, kNy, TiffWriteOptions{.bitsPerSample = bits});
    auto reader =
        openTiffStackReader({.labelFiles = {dir / "l1.tif"}, .greyFiles = {dir / "g1.tif"}});
    std::vector<float> back(kNx * kNy);
    reader->readOptical(0, back);
    const float step = bits == 8 ? 1.0f / 255 : 1.0f / 65535;
    for (size_t i = 0; i < grey.size(); ++i) {
      ASSERT_NEAR(back[i], grey[i], 0.5f * step + 1e-7f) << i;
      // Exactly a multiple of the quantisation step.
      ASSERT_NEAR(back[i] / step, std::round(back[i] / step), 1e-3) << i;
    }
    EXPECT_EQ(back[0], 0.0f);
  }
}

TEST(TiffStack, ReadsTiledAndUncompressedAndLzwImages) {
  ScratchDir dir;
  const std::vector<int32_t> labels = labelPattern(kNx, kNy, 4, 60000);
  const std::vector<float> grey = greyPattern(kNx, kNy, 4);
  writeTiffLabels(dir / "tiled_1.tif", labels, kNx, kNy, {.bitsPerSample = 16, .tileSize = 16});
  writeTiffLabels(dir / "plain_2.tif", labels, kNx, kNy,
                  {.bitsPerSample = 32, .compression = TiffCompression::kNone});
  writeTiffLabels(dir / "lzw_3.tif", labels, kNx, kNy,
                  {.bitsPerSample = 16, .compression = TiffCompression::kLzw, .tileSize = 32});
  for (int i = 1; i <= 3; ++i) {
    writeTiffGrey(dir / fmt::format("grey_{}.tif", i), grey, kNx, kNy,
                  {.bitsPerSample = 32, .tileSize = 16});
  }
  TiffStackOptions options;
  options.labelFiles = listTiffFiles(dir.path() / "*_?.tif");
  options.labelFiles.erase(
      std::remove_if(options.labelFiles.begin(), options.labelFiles.end(),
                     [](const fs::path& p) { return p.filename().string().starts_with("grey"); }),
      options.labelFiles.end());
  options.greyFiles = listTiffFiles(dir.path() / "grey_*");
  ASSERT_EQ(options.labelFiles.size(), 3u);
  auto reader = openTiffStackReader(options);
  ASSERT_EQ(reader->header().dims, (Dims{kNx, kNy, 3}));
  std::vector<int32_t> back(kNx * kNy);
  std::vector<float> backGrey(kNx * kNy);
  for (int64_t z = 0; z < 3; ++z) {
    reader->readLabels(z, back);
    EXPECT_EQ(back, labels) << z;
    reader->readOptical(z, backGrey);
    EXPECT_EQ(backGrey, grey) << z;
  }
}

TEST(TiffStack, SliceIndexFromFileNameOrExplicitList) {
  ScratchDir dir;
  // The last run of digits counts; the "2" in "run2" does not.
  const fs::path a = dir / "run2_slice07.tif", b = dir / "run2_slice10.tif";
  writeTiffLabels(a, labelPattern(kNx, kNy, 7, 200), kNx, kNy, {.bitsPerSample = 8});
  writeTiffLabels(b, labelPattern(kNx, kNy, 10, 200), kNx, kNy, {.bitsPerSample = 8});
  EXPECT_EQ(sliceIndexFromFileName(a), 7);

  auto fromNames = openTiffStackReader({.labelFiles = {b, a}, .sliceSpacing = 3.0});
  EXPECT_EQ(fromNames->header().dims.nz, 4);
  EXPECT_EQ(fromNames->header().knownSlices, (std::vector<int32_t>{0, 3}));
  EXPECT_DOUBLE_EQ(fromNames->header().origin[2], 21.0);

  // Explicit indices override the names: b is now below a.
  auto explicitList = openTiffStackReader({.labelFiles = {a, b}, .sliceIndices = {-1, -3}});
  EXPECT_EQ(explicitList->header().dims.nz, 3);
  EXPECT_EQ(explicitList->header().knownSlices, (std::vector<int32_t>{0, 2}));
  EXPECT_DOUBLE_EQ(explicitList->header().origin[2], -3.0);
  std::vector<int32_t> labels(kNx * kNy);
  explicitList->readLabels(0, labels);
  EXPECT_EQ(labels, labelPattern(kNx, kNy, 10, 200));
  explicitList->readLabels(2, labels);
  EXPECT_EQ(labels, labelPattern(kNx, kNy, 7, 200));
}

TEST(TiffStack, ReadsSlicesInAnyOrderAndFromSeveralThreads) {
  ScratchDir dir;
  TiffStackOptions options;
  for (int32_t index = 0; index < 6; ++index) {
    options.labelFiles.push_back(dir / fmt::format("s{}.tif", index));
    writeTiffLabels(options.labelFiles.back(), labelPattern(kNx, kNy, index, 1000), kNx, kNy, {});
  }
  auto reader = openTiffStackReader(options);
  std::vector<int32_t> labels(kNx * kNy);
  for (int64_t z : {5, 0, 3, 3, 1, 4, 2}) {
    reader->readLabels(z, labels);
    EXPECT_EQ(labels, labelPattern(kNx, kNy, static_cast<int32_t>(z), 1000)) << z;
  }
  // Each read opens its own file handle, so different slices may be read concurrently.
  std::vector<int> mismatches(2, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 2; ++t) {
    threads.emplace_back([&, t] {
      std::vector<int32_t> slice(kNx * kNy);
      for (int round = 0; round < 10; ++round) {
        const int64_t z = (round * 5 + t * 3) % 6;
        reader->readLabels(z, slice);
        if (slice != labelPattern(kNx, kNy, static_cast<int32_t>(z), 1000)) ++mismatches[t];
      }
    });
  }
  for (auto& thread : threads) thread.join();
  EXPECT_EQ(mismatches, (std::vector<int>{0, 0}));
}

TEST(TiffStack, ListsFolderAndPatternInNaturalOrder) {
  ScratchDir dir;
  const std::vector<int32_t> labels(4, 1);
  for (const char* name : {"s10.tif", "s2.TIF", "s1.tiff", "notes.txt", ".s3.tif", "t5.tif"}) {
    if (std::string(name).ends_with("txt")) {
      writeText(dir / name, "x");
    } else {
      writeTiffLabels(dir / name, labels, 2, 2, {.bitsPerSample = 8});
    }
  }
  std::vector<std::string> names;
  for (const fs::path& p : listTiffFiles(dir.path())) names.push_back(p.filename().string());
  EXPECT_EQ(names, (std::vector<std::string>{"s1.tiff", "s2.TIF", "s10.tif", "t5.tif"}));
  names.clear();
  for (const fs::path& p : listTiffFiles(dir.path() / "s*.tif"))
    names.push_back(p.filename().string());
  EXPECT_EQ(names, (std::vector<std::string>{
                       "s10.tif"}));  // the pattern is case-sensitive, hidden files skipped
  EXPECT_EQ(listTiffFiles(dir / "t5.tif"), (std::vector<fs::path>{dir / "t5.tif"}));

  expectError<InputError>([&] { listTiffFiles(dir.path() / "q*.tif"); },
                          {"q*.tif", "no files match"});
  expectError<InputError>([&] { listTiffFiles(dir / "missing"); }, {"missing", "no such"});
  fs::create_directory(dir / "empty");
  expectError<InputError>([&] { listTiffFiles(dir / "empty"); }, {"empty", "no .tif"});
}

// A matching entry that is not a file used to be skipped, so its slice was
// silently unknown and interpolated.
TEST(TiffStack, ListingRejectsBrokenLinksAndFoldersAmongTheSlices) {
  ScratchDir dir;
  const std::vector<int32_t> labels(4, 1);
  for (int i = 0; i < 10; ++i) {
    writeTiffLabels(dir / fmt::format("slice_{:03}.tif", i), labels, 2, 2, {.bitsPerSample = 8});
  }
  fs::remove(dir / "slice_005.tif");
  fs::create_symlink("/nonexistent", dir / "slice_005.tif");
  for (const fs::path& listed : {dir.path(), dir.path() / "slice_*.tif"}) {
    expectError<InputError>(
        [&] { listTiffFiles(listed); },
        {(dir / "slice_005.tif").string(), "broken symbolic link", "/nonexistent"});
  }
  // A link to a file is a slice like any other.
  fs::remove(dir / "slice_005.tif");
  writeTiffLabels(dir / "elsewhere.tiff.bak", labels, 2, 2, {.bitsPerSample = 8});
  fs::create_symlink(dir / "elsewhere.tiff.bak", dir / "slice_005.tif");
  EXPECT_EQ(listTiffFiles(dir.path()).size(), 10u);
  // Entries that are not slices stay ignored, broken or not.
  fs::create_symlink("/nonexistent", dir / "notes.txt");
  fs::create_symlink("/nonexistent", dir / ".slice_011.tif");
  EXPECT_EQ(listTiffFiles(dir.path()).size(), 10u);
  EXPECT_EQ(listTiffFiles(dir.path() / "slice_00?.tif").size(), 10u);

  fs::create_directory(dir / "slice_012.tif");
  expectError<InputError>([&] { listTiffFiles(dir.path()); },
                          {(dir / "slice_012.tif").string(), "not a regular file"});
  EXPECT_EQ(listTiffFiles(dir.path() / "slice_00?.tif").size(), 10u);
}

TEST(TiffStack, ConvertsToHdf5AndBack) {
  ScratchDir dir;
  TiffStackOptions options{
      .sliceSpacing = 4.0, .pixelSpacingX = 0.5, .pixelSpacingY = 0.5, .origin = {1, 2, 3}};
  for (int32_t index : {2, 4, 7}) {
    options.labelFiles.push_back(dir / fmt::format("lab{}.tif", index));
    writeTiffLabels(options.labelFiles.back(), labelPattern(kNx, kNy, index, 5000), kNx, kNy, {});
  }
  for (int32_t index = 2; index <= 7; ++index) {
    options.greyFiles.push_back(dir / fmt::format("grey{}.tif", index));
    writeTiffGrey(options.greyFiles.back(), greyPattern(kNx, kNy, index), kNx, kNy,
                  {.bitsPerSample = 32});
  }
  auto tiff = openTiffStackReader(options);
  const fs::path output = dir / "stack.h5";
  {
    auto writer = openVolumeWriter(output, tiff->header());
    const CopyStats stats = copyVolume(*tiff, *writer);
    EXPECT_EQ(stats.slices, 6);
    writer->commit();
  }
  auto hdf5 = openVolumeReader(output);
  EXPECT_EQ(hdf5->header().dims, tiff->header().dims);
  EXPECT_EQ(hdf5->header().spacing, tiff->header().spacing);
  EXPECT_EQ(hdf5->header().origin, (std::array<double, 3>{1, 2, 3 + 2 * 4.0}));
  EXPECT_EQ(hdf5->header().knownSlices, (std::vector<int32_t>{0, 2, 5}));
  ASSERT_TRUE(hdf5->header().hasOptical);
  MemoryVolume fromTiff = MemoryVolume::readAll(*tiff);
  MemoryVolume fromHdf5 = MemoryVolume::readAll(*hdf5);
  EXPECT_EQ(fromHdf5.labels(), fromTiff.labels());
  EXPECT_EQ(fromHdf5.optical(), fromTiff.optical());
}

TEST(TiffStack, RealVolumeSurvivesExportAsTiffStack) {
  const fs::path source = testing::sharedDataFile("brain_tissue_mri.h5");
  if (source.empty()) GTEST_SKIP() << "shared data folder absent";
  auto hdf5 = openVolumeReader(source);
  const VolumeHeader& header = hdf5->header();
  ASSERT_TRUE(header.fullySegmented());
  ScratchDir dir;
  TiffStackOptions options{.sliceSpacing = header.spacing[2],
                           .pixelSpacingX = header.spacing[0],
                           .pixelSpacingY = header.spacing[1],
                           .origin = header.origin};
  std::vector<int32_t> labels(header.dims.sliceVoxels());
  std::vector<float> grey(header.dims.sliceVoxels());
  for (int64_t z = 0; z < header.dims.nz; ++z) {
    hdf5->readLabels(z, labels);
    options.labelFiles.push_back(dir / fmt::format("labels_{:03d}.tif", z));
    writeTiffLabels(options.labelFiles.back(), labels, header.dims.nx, header.dims.ny,
                    {.bitsPerSample = 8, .compression = TiffCompression::kNone});
    hdf5->readOptical(z, grey);
    options.greyFiles.push_back(dir / fmt::format("grey_{:03d}.tif", z));
    writeTiffGrey(options.greyFiles.back(), grey, header.dims.nx, header.dims.ny,
                  {.bitsPerSample = 32, .compression = TiffCompression::kNone});
  }
  auto tiff = openTiffStackReader(options);
  EXPECT_EQ(tiff->header().dims, header.dims);
  EXPECT_EQ(tiff->header().spacing, header.spacing);
  EXPECT_EQ(tiff->header().origin, header.origin);
  EXPECT_EQ(tiff->header().knownSlices, header.knownSlices);
  MemoryVolume original = MemoryVolume::readAll(*hdf5);
  MemoryVolume roundTrip = MemoryVolume::readAll(*tiff);
  EXPECT_EQ(roundTrip.labels(), original.labels());
  EXPECT_EQ(roundTrip.optical(), original.optical());
}

// ---------------------------------------------------------------------------
// Bad input

class TiffStackBadInput : public ::testing::Test {
 protected:
  fs::path label(const std::string& name, int64_t nx = kNx, int64_t ny = kNy) {
    writeTiffLabels(dir_ / name, labelPattern(nx, ny, 1, 100), nx, ny, {.bitsPerSample = 8});
    return dir_ / name;
  }
  ScratchDir dir_;
};

TEST_F(TiffStackBadInput, MissingFile) {
  const fs::path good = label("s1.tif");
  expectError<InputError>(
      [&] {
        openTiffStackReader({.labelFiles = {good, dir_ / "s2.tif"}});
      },
      {"s2.tif", "no such file"});
}

TEST_F(TiffStackBadInput, NotATiff) {
  writeText(dir_ / "s1.tif", "this is not an image\n");
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {dir_ / "s1.tif"}}); },
                          {"s1.tif", "not a TIFF"});
  writeText(dir_ / "s2.tif", "II");
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {dir_ / "s2.tif"}}); },
                          {"s2.tif", "truncated"});
}

TEST_F(TiffStackBadInput, TruncatedFileFailsQuietlyWithTheFileName) {
  const fs::path file = label("s1.tif");
  fs::resize_file(file, fs::file_size(file) / 2);  // libtiff writes the directory last: it is lost
  ::testing::internal::CaptureStderr();
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {file}}); },
                          {"s1.tif", "truncated"});
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "");  // libtiff's own message is in ours, not on stderr
}

TEST_F(TiffStackBadInput, TruncatedPixelDataFailsWhenTheSliceIsRead) {
  const fs::path file = dir_ / "s4.tif";
  writeDirectoryFirstTiff(file, 32, 16);
  auto reader = openTiffStackReader({.labelFiles = {file}});
  std::vector<int32_t> labels(32 * 16);
  reader->readLabels(0, labels);
  EXPECT_EQ(labels[33], 33);
  fs::resize_file(file, fs::file_size(file) - 200);
  auto truncated = openTiffStackReader({.labelFiles = {file}});  // the header is intact
  ::testing::internal::CaptureStderr();
  expectError<InputError>([&] { truncated->readLabels(0, labels); }, {"s4.tif", "truncated"});
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
}

// A small file whose header claims a huge image once ran the reader out of
// memory (exit 4); it is a damaged file.
TEST_F(TiffStackBadInput, AHeaderClaimingFarMorePixelsThanTheFileHoldsIsRefused) {
  const fs::path file = dir_ / "s5.tif";
  writeDirectoryFirstTiff(file, 32, 16);
  std::fstream patch(file, std::ios::binary | std::ios::in | std::ios::out);
  const unsigned char huge[2] = {0x60, 0xea};  // 60000, little-endian
  for (std::streamoff valueAt : {18, 30}) {  // ImageWidth and ImageLength, the first two entries
    patch.seekp(valueAt);
    patch.write(reinterpret_cast<const char*>(huge), 2);
  }
  patch.close();
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {file}}); },
                          {"s5.tif", "60000 x 60000", "damaged"});
}

TEST_F(TiffStackBadInput, FileChangedAfterOpening) {
  const fs::path file = label("s1.tif");
  auto reader = openTiffStackReader({.labelFiles = {file}});
  fs::resize_file(file, 100);
  std::vector<int32_t> labels(kNx * kNy);
  expectError<InputError>([&] { reader->readLabels(0, labels); }, {"s1.tif"});
  label("s1.tif", kNx + 1, kNy);
  expectError<InputError>([&] { reader->readLabels(0, labels); }, {"s1.tif", "24x17", "23x17"});
}

TEST_F(TiffStackBadInput, SlicesOfDifferentSizes) {
  const fs::path a = label("s1.tif"), b = label("s2.tif", kNx, kNy + 1);
  expectError<InputError>(
      [&] {
        openTiffStackReader({.labelFiles = {a, b}});
      },
      {"s1.tif", "s2.tif", "23x17", "23x18"});
  // Grey images must match the labels too.
  writeTiffGrey(dir_ / "g1.tif", std::vector<float>(4, 0.5f), 2, 2, {});
  expectError<InputError>(
      [&] { openTiffStackReader({.labelFiles = {a}, .greyFiles = {dir_ / "g1.tif"}}); },
      {"g1.tif", "2x2", "s1.tif"});
}

TEST_F(TiffStackBadInput, DuplicateSliceIndices) {
  const fs::path a = label("a_01.tif"), b = label("b_1.tif");
  expectError<InputError>(
      [&] {
        openTiffStackReader({.labelFiles = {a, b}});
      },
      {"a_01.tif", "b_1.tif", "index 1"});
  const fs::path c = label("c_2.tif");
  expectError<InputError>(
      [&] {
        openTiffStackReader({.labelFiles = {a, c}, .sliceIndices = {5, 5}});
      },
      {"a_01.tif", "c_2.tif", "index 5"});
}

// Two names 1e8 apart once made ingest start writing a 1e8-slice volume.
TEST_F(TiffStackBadInput, AHugeGapBetweenSliceNumbersIsRefused) {
  const fs::path a = label("s_0.tif"), b = label("s_10002.tif");
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {a, b}}); },
                          {"s_0.tif", "s_10002.tif", "10001 unknown slices", "at most 10000"});
  EXPECT_NO_THROW(openTiffStackReader({.labelFiles = {a, b}, .sliceIndices = {0, 10001}}));
}

TEST_F(TiffStackBadInput, FileNameWithoutDigits) {
  const fs::path file = label("slice.tif");
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {file}}); },
                          {"slice.tif", "no digits"});
  EXPECT_NO_THROW(openTiffStackReader({.labelFiles = {file}, .sliceIndices = {0}}));
  const fs::path huge = label("s99999999999.tif");
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {huge}}); },
                          {"s99999999999.tif", "exceeds"});
}

TEST_F(TiffStackBadInput, WrongSampleFormatOrBitDepth) {
  // Float image as labels.
  writeTiffGrey(dir_ / "f1.tif", std::vector<float>(12, 0.5f), 4, 3, {.bitsPerSample = 32});
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {dir_ / "f1.tif"}}); },
                          {"f1.tif", "32-bit float", "unsigned integer labels"});
  // Signed labels.
  writeRawTiff<int16_t>(dir_ / "i2.tif", {.bits = 16, .sampleFormat = SAMPLEFORMAT_INT},
                        std::vector<int16_t>(12, 1));
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {dir_ / "i2.tif"}}); },
                          {"i2.tif", "16-bit signed integer"});
  // RGB.
  writeRawTiff<uint8_t>(dir_ / "rgb3.tif", {.samplesPerPixel = 3}, std::vector<uint8_t>(36, 1));
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {dir_ / "rgb3.tif"}}); },
                          {"rgb3.tif", "3 samples per pixel"});
  // 32-bit unsigned grey is not a grey format.
  writeRawTiff<uint8_t>(dir_ / "l4.tif", {}, std::vector<uint8_t>(12, 1));
  writeRawTiff<uint32_t>(dir_ / "g4.tif", {.bits = 32}, std::vector<uint32_t>(12, 1));
  expectError<InputError>(
      [&] {
        openTiffStackReader({.labelFiles = {dir_ / "l4.tif"}, .greyFiles = {dir_ / "g4.tif"}});
      },
      {"g4.tif", "32-bit unsigned integer", "grey"});
}

TEST_F(TiffStackBadInput, ExtraPages) {
  writeRawTiff<uint8_t>(dir_ / "p1.tif", {.pages = 3}, std::vector<uint8_t>(12, 1));
  expectError<InputError>([&] { openTiffStackReader({.labelFiles = {dir_ / "p1.tif"}}); },
                          {"p1.tif", "3 pages", "single-page"});
}

TEST_F(TiffStackBadInput, LabelAboveInt32Max) {
  std::vector<uint32_t> pixels(12, 5);
  pixels[1 * 4 + 2] = 4294967295u;
  writeRawTiff<uint32_t>(dir_ / "big1.tif", {.bits = 32}, pixels);
  auto reader = openTiffStackReader({.labelFiles = {dir_ / "big1.tif"}});
  std::vector<int32_t> labels(12);
  expectError<InputError>([&] { reader->readLabels(0, labels); },
                          {"big1.tif", "4294967295", "x=2, y=1", "INT32_MAX"});
}

TEST_F(TiffStackBadInput, NanOrNegativeGrey) {
  writeRawTiff<uint8_t>(dir_ / "l1.tif", {}, std::vector<uint8_t>(12, 1));
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), -0.25f, 1.5f}) {
    std::vector<float> grey(12, 0.5f);
    grey[7] = bad;
    writeRawTiff<float>(dir_ / "g1.tif", {.bits = 32, .sampleFormat = SAMPLEFORMAT_IEEEFP}, grey);
    auto reader =
        openTiffStackReader({.labelFiles = {dir_ / "l1.tif"}, .greyFiles = {dir_ / "g1.tif"}});
    std::vector<float> back(12);
    expectError<InputError>([&] { reader->readOptical(0, back); },
                            {"g1.tif", "x=3, y=1", "[0, 1]"});
  }
}

TEST_F(TiffStackBadInput, MissingGreySlice) {
  const fs::path a = label("s1.tif"), b = label("s4.tif");
  std::vector<fs::path> grey;
  for (int index : {1, 2, 4}) {
    grey.push_back(dir_ / fmt::format("g{}.tif", index));
    writeTiffGrey(grey.back(), std::vector<float>(kNx * kNy, 0.5f), kNx, kNy, {});
  }
  expectError<InputError>(
      [&] {
        openTiffStackReader({.labelFiles = {a, b}, .greyFiles = grey});
      },
      {"slice index 3", "grey"});
}

TEST_F(TiffStackBadInput, OptionsOfTheWrongShape) {
  expectError<InputError>([&] { openTiffStackReader({}); }, {"no label files"});
  const fs::path a = label("s1.tif"), b = label("s2.tif");
  expectError<ConfigError>(
      [&] {
        openTiffStackReader({.labelFiles = {a, b}, .sliceIndices = {1}});
      },
      {"1 slice indices for 2 label files"});
  expectError<ConfigError>(
      [&] {
        openTiffStackReader({.labelFiles = {a}, .greyFiles = {a}, .greySliceIndices = {1, 2}});
      },
      {"2 grey slice indices for 1 grey files"});
  expectError<ConfigError>([&] { openTiffStackReader({.labelFiles = {a}, .sliceSpacing = 0.0}); },
                           {"slice spacing"});
}

TEST_F(TiffStackBadInput, WriterRejectsValuesThatDoNotFitAndLeavesNoFile) {
  std::vector<int32_t> labels(12, 3);
  labels[5] = 256;
  expectError<InputError>(
      [&] { writeTiffLabels(dir_ / "o.tif", labels, 4, 3, {.bitsPerSample = 8}); },
      {"o.tif", "256", "x=1, y=1", "8-bit"});
  labels[5] = kVoidLabel;
  expectError<InputError>(
      [&] { writeTiffLabels(dir_ / "o.tif", labels, 4, 3, {.bitsPerSample = 32}); },
      {"o.tif", "-1"});
  expectError<ConfigError>(
      [&] { writeTiffLabels(dir_ / "o.tif", labels, 4, 3, {.bitsPerSample = 12}); }, {"12-bit"});
  std::vector<float> grey(12, 0.5f);
  grey[2] = std::numeric_limits<float>::quiet_NaN();
  expectError<InputError>([&] { writeTiffGrey(dir_ / "o.tif", grey, 4, 3, {}); },
                          {"o.tif", "x=2, y=0"});
  EXPECT_TRUE(fs::is_empty(dir_.path()));
}

}  // namespace
}  // namespace grainmesh
