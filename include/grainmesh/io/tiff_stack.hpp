#pragma once
// TIFF slice stacks (docs/formats.md, "Slice stacks (TIFF)"): one single-page
// TIFF per segmented slice (8/16/32-bit unsigned labels), optional grey images
// (8/16-bit unsigned or 32-bit float), slice indices from the file names or an
// explicit list. The reader streams: it checks every file's header up front and
// decodes one file per readLabels/readOptical call.
#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <vector>

#include "grainmesh/io/volume_io.hpp"

namespace grainmesh {

struct TiffStackOptions {
  // One file per segmented slice. Any order; z comes from the slice index.
  std::vector<std::filesystem::path> labelFiles{};
  // Slice index of each label file (same length as labelFiles). Empty: the
  // last run of digits in each file name ("slice_0042.tif" -> 42).
  std::vector<int32_t> sliceIndices{};
  // Optional grey images (the optical guide), one per slice, segmented or not.
  // When given, every slice of the volume's z range needs one.
  std::vector<std::filesystem::path> greyFiles{};
  std::vector<int32_t> greySliceIndices{};  // same rule as sliceIndices
  // World units per slice index step and per pixel.
  double sliceSpacing = 1.0;
  double pixelSpacingX = 1.0, pixelSpacingY = 1.0;
  // World position (x, y, z) of pixel (0, 0) of slice index 0. The volume
  // starts at the smallest slice index, so its origin z is
  // origin[2] + minIndex * sliceSpacing.
  std::array<double, 3> origin{0.0, 0.0, 0.0};
};

// Volume z = sliceIndex - smallest index among label and grey files. Slices
// without a label file read as kUnknownLabel; knownSlices lists the labelled
// ones. Throws InputError for unreadable or invalid files, ConfigError for
// inconsistent options (index list of the wrong length, bad spacing).
std::unique_ptr<VolumeReader> openTiffStackReader(const TiffStackOptions& options);

// The .tif/.tiff files of a folder, or the files matching a pattern whose
// file name part holds '*' (any run of characters) or '?' (one character),
// e.g. "seg/slice_*.tif". A plain file path lists itself. Sorted in natural
// order (digit runs compare as numbers: slice_2 before slice_10). Throws
// InputError when the folder is missing, nothing matches, or a matching entry
// is not a regular file (a broken symbolic link, a folder).
std::vector<std::filesystem::path> listTiffFiles(const std::filesystem::path& folderOrGlob);

// Slice index taken from a file name: its last run of digits (extension
// excluded). Throws InputError if there is none or it exceeds INT32_MAX.
int32_t sliceIndexFromFileName(const std::filesystem::path& file);

enum class TiffCompression { kNone, kDeflate, kLzw };

struct TiffWriteOptions {
  // Labels: 8, 16 or 32 (unsigned integer). Grey: 8 or 16 (unsigned integer,
  // value * 255 or * 65535, rounded) or 32 (float).
  int bitsPerSample = 16;
  TiffCompression compression = TiffCompression::kDeflate;
  // 0: horizontal strips; otherwise square tiles of this size (a multiple of 16).
  int tileSize = 0;
};

// Writes one single-page label image (nx*ny values, x fastest) atomically.
// Labels must lie in [0, 2^bits - 1] (InputError otherwise: TIFF labels are
// unsigned, so void -1 and unknown -2 cannot be stored).
void writeTiffLabels(const std::filesystem::path& path, std::span<const int32_t> labels, int64_t nx,
                     int64_t ny, const TiffWriteOptions& options);

// Writes one single-page grey image; values must be finite and in [0, 1].
void writeTiffGrey(const std::filesystem::path& path, std::span<const float> grey, int64_t nx,
                   int64_t ny, const TiffWriteOptions& options);

}  // namespace grainmesh
