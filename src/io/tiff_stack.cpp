// TIFF slice stacks (docs/formats.md, "Slice stacks (TIFF)"). Every file is
// opened for its header when the stack is opened and decoded again, one at a
// time, when its slice is read, so a stack never needs more than one slice
// (plus one scanline or tile of raw samples) in memory.
#include "grainmesh/io/tiff_stack.hpp"

#include <fmt/format.h>
#include <tiffio.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <mutex>
#include <optional>
#include <string>

#include "grainmesh/errors.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "io/validate.hpp"  // validateGeometry

namespace grainmesh {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------
// libtiff messages. libtiff >= 4.5 reports through per-handle handlers given
// to TIFFOpenExt, so each open file collects its own messages and concurrent
// readers share nothing. The process-wide handlers only catch messages
// libtiff reports without a handle; they go to a thread-local buffer instead
// of stderr.

thread_local std::string tlsUnattributedMessages;

void appendMessage(std::string& target, const char* module, const char* format, va_list args) {
  char text[1024];
  std::vsnprintf(text, sizeof text, format, args);
  if (!target.empty()) target += "; ";
  if (module && *module) {
    target += module;
    target += ": ";
  }
  target += text;
}

void unattributedHandler(const char* module, const char* format, va_list args) {
  appendMessage(tlsUnattributedMessages, module, format, args);
}

void installGlobalTiffHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    TIFFSetErrorHandler(unattributedHandler);
    TIFFSetWarningHandler(nullptr);  // warnings (unknown tags etc.) are harmless here
  });
}

struct TiffMessages {
  std::string errors;
  std::string warnings;
};

int captureError(TIFF*, void* user, const char* module, const char* format, va_list args) {
  appendMessage(static_cast<TiffMessages*>(user)->errors, module, format, args);
  return 1;  // handled: do not call the global handler
}

int captureWarning(TIFF*, void* user, const char* module, const char* format, va_list args) {
  appendMessage(static_cast<TiffMessages*>(user)->warnings, module, format, args);
  return 1;
}

// An open TIFF handle with its own message buffer.
class TiffHandle {
 public:
  TiffHandle(const fs::path& path, const char* mode)
      : messages_(std::make_unique<TiffMessages>()), path_(path.string()) {
    installGlobalTiffHandlers();
    tlsUnattributedMessages.clear();
    TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
    TIFFOpenOptionsSetErrorHandlerExtR(options, captureError, messages_.get());
    TIFFOpenOptionsSetWarningHandlerExtR(options, captureWarning, messages_.get());
    tiff_ = TIFFOpenExt(path.c_str(), mode, options);
    TIFFOpenOptionsFree(options);
  }
  ~TiffHandle() {
    if (tiff_) TIFFClose(tiff_);
  }
  TiffHandle(const TiffHandle&) = delete;
  TiffHandle& operator=(const TiffHandle&) = delete;

  TIFF* get() const { return tiff_; }
  explicit operator bool() const { return tiff_ != nullptr; }
  // Closes the file; returns false if libtiff reported an error meanwhile.
  bool close() {
    if (tiff_) TIFFClose(tiff_);
    tiff_ = nullptr;
    return messages_->errors.empty();
  }
  // What libtiff said, for messages; "no details" if nothing.
  std::string errors() const {
    std::string text = messages_->errors;
    if (!tlsUnattributedMessages.empty())
      text += (text.empty() ? "" : "; ") + tlsUnattributedMessages;
    // Our messages start with the file name already.
    const std::string repeated = path_ + ": ";
    for (size_t at = text.find(repeated); at != std::string::npos; at = text.find(repeated, at)) {
      text.erase(at, repeated.size());
    }
    return text.empty() ? std::string("libtiff gave no details") : text;
  }

 private:
  std::unique_ptr<TiffMessages> messages_;  // stable address for the handlers
  std::string path_;
  TIFF* tiff_ = nullptr;
};

// ---------------------------------------------------------------------------
// Reading

enum class TiffRole { kLabels, kGrey };

const char* roleName(TiffRole role) {
  return role == TiffRole::kLabels ? "label" : "grey";
}

// What the header says about the pixel data.
struct TiffLayout {
  uint32_t width = 0, height = 0;
  uint16_t bitsPerSample = 0;
  uint16_t sampleFormat = SAMPLEFORMAT_UINT;
  bool minIsWhite = false;
  bool tiled = false;
  uint32_t tileWidth = 0, tileLength = 0;
  bool operator==(const TiffLayout&) const = default;
};

// Rejects missing, unreadable and non-TIFF files with a clear message before
// libtiff sees them, then opens the file without memory mapping (a file
// shrinking under a mapping would raise SIGBUS instead of an error).
std::unique_ptr<TiffHandle> openForReading(const fs::path& path, TiffRole role) {
  std::error_code ec;
  const auto status = fs::status(path, ec);
  if (!fs::exists(status)) {
    throw InputError(
        fmt::format("{}: no such file (expected a {} TIFF image)", path.string(), roleName(role)));
  }
  if (!fs::is_regular_file(status)) {
    throw InputError(fmt::format("{}: not a regular file (expected a {} TIFF image)", path.string(),
                                 roleName(role)));
  }
  std::ifstream stream(path, std::ios::binary);
  if (!stream) {
    throw InputError(
        fmt::format("{}: cannot open the file ({})", path.string(), std::strerror(errno)));
  }
  unsigned char magic[4] = {0, 0, 0, 0};
  stream.read(reinterpret_cast<char*>(magic), 4);
  if (stream.gcount() < 4) {
    throw InputError(fmt::format("{}: only {} bytes long; expected a TIFF image (truncated file?)",
                                 path.string(), stream.gcount()));
  }
  const bool little =
      magic[0] == 'I' && magic[1] == 'I' && (magic[2] == 42 || magic[2] == 43) && magic[3] == 0;
  const bool big =
      magic[0] == 'M' && magic[1] == 'M' && magic[2] == 0 && (magic[3] == 42 || magic[3] == 43);
  if (!little && !big) {
    throw InputError(
        fmt::format("{}: not a TIFF file (starts with bytes {:02x} {:02x} {:02x} {:02x}; expected "
                    "'II*' or 'MM*')",
                    path.string(), magic[0], magic[1], magic[2], magic[3]));
  }
  stream.close();
  auto handle = std::make_unique<TiffHandle>(path, "rm");
  if (!*handle) {
    throw InputError(fmt::format("{}: cannot read the TIFF header ({}); truncated or damaged file?",
                                 path.string(), handle->errors()));
  }
  return handle;
}

std::string sampleText(uint16_t bits, uint16_t format) {
  const char* kind = format == SAMPLEFORMAT_UINT     ? "unsigned integer"
                     : format == SAMPLEFORMAT_INT    ? "signed integer"
                     : format == SAMPLEFORMAT_IEEEFP ? "float"
                                                     : "other-format";
  return fmt::format("{}-bit {}", bits, kind);
}

// Reads and checks the header of an opened file for its role.
TiffLayout inspectTiff(TiffHandle& handle, const fs::path& path, TiffRole role) {
  TIFF* tiff = handle.get();
  const std::string file = path.string();
  const tdir_t pages = TIFFNumberOfDirectories(tiff);
  if (pages > 1) {
    throw InputError(fmt::format(
        "{}: has {} pages; expected a single-page TIFF (one file per slice)", file, pages));
  }
  TiffLayout layout;
  uint16_t samplesPerPixel = 1, photometric = PHOTOMETRIC_MINISBLACK,
           compression = COMPRESSION_NONE;
  uint32_t depth = 1;
  if (!TIFFGetField(tiff, TIFFTAG_IMAGEWIDTH, &layout.width) ||
      !TIFFGetField(tiff, TIFFTAG_IMAGELENGTH, &layout.height) || layout.width == 0 ||
      layout.height == 0) {
    throw InputError(
        fmt::format("{}: no image size in the TIFF header; expected a non-empty image", file));
  }
  TIFFGetFieldDefaulted(tiff, TIFFTAG_BITSPERSAMPLE, &layout.bitsPerSample);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_SAMPLESPERPIXEL, &samplesPerPixel);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_SAMPLEFORMAT, &layout.sampleFormat);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_COMPRESSION, &compression);
  TIFFGetFieldDefaulted(tiff, TIFFTAG_IMAGEDEPTH, &depth);
  TIFFGetField(tiff, TIFFTAG_PHOTOMETRIC, &photometric);  // absent: treat as min-is-black
  layout.minIsWhite = photometric == PHOTOMETRIC_MINISWHITE;
  if (samplesPerPixel != 1) {
    throw InputError(
        fmt::format("{}: has {} samples per pixel; expected 1 (a single-channel {} image, not RGB)",
                    file, samplesPerPixel, roleName(role)));
  }
  if (depth != 1) {
    throw InputError(
        fmt::format("{}: is a {}-deep volume TIFF; expected one 2-D slice per file", file, depth));
  }
  if (!TIFFIsCODECConfigured(compression)) {
    throw InputError(fmt::format("{}: uses compression scheme {}, which this libtiff cannot decode",
                                 file, compression));
  }
  const uint16_t bits = layout.bitsPerSample, format = layout.sampleFormat;
  if (role == TiffRole::kLabels) {
    if (format != SAMPLEFORMAT_UINT || (bits != 8 && bits != 16 && bits != 32)) {
      throw InputError(
          fmt::format("{}: holds {} samples; expected 8, 16 or 32-bit unsigned integer labels",
                      file, sampleText(bits, format)));
    }
  } else {
    const bool integer = format == SAMPLEFORMAT_UINT && (bits == 8 || bits == 16);
    const bool floating = format == SAMPLEFORMAT_IEEEFP && bits == 32;
    if (!integer && !floating) {
      throw InputError(fmt::format(
          "{}: holds {} samples; expected 8/16-bit unsigned integer or 32-bit float grey "
          "values",
          file, sampleText(bits, format)));
    }
    if (photometric == PHOTOMETRIC_PALETTE) {
      throw InputError(
          fmt::format("{}: is a palette-colour image; expected a greyscale image", file));
    }
  }
  // A header claiming far more pixels than the file could hold (no codec
  // here packs more than about 2730:1) would make the reader allocate for
  // them: a damaged file, not a reason to run out of memory.
  if (compression == COMPRESSION_NONE || compression == COMPRESSION_PACKBITS || compression == COMPRESSION_LZW ||
      compression == COMPRESSION_DEFLATE || compression == COMPRESSION_ADOBE_DEFLATE) {
    constexpr double kMaxCodecRatio = 4096;
    std::error_code sizeError;
    const auto fileBytes = static_cast<double>(fs::file_size(path, sizeError));
    const double imageBytes = static_cast<double>(layout.width) * layout.height * (layout.bitsPerSample / 8.0);
    if (!sizeError && imageBytes > fileBytes * kMaxCodecRatio) {
      throw InputError(fmt::format("{}: the header claims a {} x {} image ({:.0f} bytes), far more than a {}-byte "
                                   "file can hold; the file is damaged",
                                   file, layout.width, layout.height, imageBytes, fileBytes));
    }
  }
  layout.tiled = TIFFIsTiled(tiff);
  if (layout.tiled) {
    if (!TIFFGetField(tiff, TIFFTAG_TILEWIDTH, &layout.tileWidth) ||
        !TIFFGetField(tiff, TIFFTAG_TILELENGTH, &layout.tileLength) || layout.tileWidth == 0 ||
        layout.tileLength == 0) {
      throw InputError(fmt::format("{}: tiled TIFF without a valid tile size", file));
    }
  }
  return layout;
}

// Decodes the whole image block by block (a scanline, or a tile clipped to
// the image) and hands each to `consume(x0, y0, width, rows, bytes, rowStride)`.
template <class Consume>
void decodeBlocks(TiffHandle& handle, const TiffLayout& layout, const fs::path& path,
                  Consume&& consume) {
  TIFF* tiff = handle.get();
  if (!layout.tiled) {
    const tmsize_t rowBytes = TIFFScanlineSize(tiff);
    if (rowBytes <= 0)
      throw InputError(
          fmt::format("{}: invalid scanline size ({})", path.string(), handle.errors()));
    std::vector<unsigned char> row(static_cast<size_t>(rowBytes));
    for (uint32_t y = 0; y < layout.height; ++y) {
      if (TIFFReadScanline(tiff, row.data(), y, 0) < 0) {
        throw InputError(
            fmt::format("{}: cannot read row {} of {} ({}); truncated or damaged file?",
                        path.string(), y, layout.height, handle.errors()));
      }
      consume(uint32_t{0}, y, layout.width, uint32_t{1}, row.data(), static_cast<size_t>(rowBytes));
    }
    return;
  }
  const tmsize_t tileBytes = TIFFTileSize(tiff);
  if (tileBytes <= 0)
    throw InputError(fmt::format("{}: invalid tile size ({})", path.string(), handle.errors()));
  std::vector<unsigned char> tile(static_cast<size_t>(tileBytes));
  const size_t tileRowBytes = static_cast<size_t>(layout.tileWidth) * (layout.bitsPerSample / 8);
  for (uint32_t y0 = 0; y0 < layout.height; y0 += layout.tileLength) {
    for (uint32_t x0 = 0; x0 < layout.width; x0 += layout.tileWidth) {
      if (TIFFReadTile(tiff, tile.data(), x0, y0, 0, 0) < 0) {
        throw InputError(
            fmt::format("{}: cannot read the tile at pixel (x={}, y={}) ({}); truncated or damaged "
                        "file?",
                        path.string(), x0, y0, handle.errors()));
      }
      consume(x0, y0, std::min(layout.tileWidth, layout.width - x0),
              std::min(layout.tileLength, layout.height - y0), tile.data(), tileRowBytes);
    }
  }
}

template <class Sample, class Convert>
void convertBlocks(TiffHandle& handle, const TiffLayout& layout, const fs::path& path,
                   Convert&& convert) {
  decodeBlocks(handle, layout, path,
               [&](uint32_t x0, uint32_t y0, uint32_t width, uint32_t rows,
                   const unsigned char* bytes, size_t rowStride) {
                 for (uint32_t r = 0; r < rows; ++r) {
                   const unsigned char* row = bytes + r * rowStride;
                   for (uint32_t i = 0; i < width; ++i) {
                     Sample value;
                     std::memcpy(&value, row + i * sizeof(Sample), sizeof(Sample));
                     convert(x0 + i, y0 + r, value);
                   }
                 }
               });
}

void decodeLabels(TiffHandle& handle, const TiffLayout& layout, const fs::path& path,
                  std::span<int32_t> labels) {
  const size_t nx = layout.width;
  switch (layout.bitsPerSample) {
    case 8:
      convertBlocks<uint8_t>(handle, layout, path,
                             [&](uint32_t x, uint32_t y, uint8_t v) { labels[y * nx + x] = v; });
      break;
    case 16:
      convertBlocks<uint16_t>(handle, layout, path,
                              [&](uint32_t x, uint32_t y, uint16_t v) { labels[y * nx + x] = v; });
      break;
    default:
      convertBlocks<uint32_t>(handle, layout, path, [&](uint32_t x, uint32_t y, uint32_t v) {
        if (v > static_cast<uint32_t>(std::numeric_limits<int32_t>::max())) {
          throw InputError(fmt::format(
              "{}: label {} at pixel (x={}, y={}); expected at most 2147483647 (INT32_MAX)",
              path.string(), v, x, y));
        }
        labels[y * nx + x] = static_cast<int32_t>(v);
      });
      break;
  }
}

void decodeGrey(TiffHandle& handle, const TiffLayout& layout, const fs::path& path,
                std::span<float> grey) {
  const size_t nx = layout.width;
  // Min-is-white images store 0 as white: flip so the guide stays bright where the image looks
  // bright.
  const bool flip = layout.minIsWhite;
  auto store = [&](uint32_t x, uint32_t y, float v) { grey[y * nx + x] = flip ? 1.0f - v : v; };
  if (layout.sampleFormat == SAMPLEFORMAT_IEEEFP) {
    convertBlocks<float>(handle, layout, path, [&](uint32_t x, uint32_t y, float v) {
      if (!std::isfinite(v) || v < 0.0f || v > 1.0f) {
        throw InputError(
            fmt::format("{}: grey value {} at pixel (x={}, y={}); expected a number in [0, 1]",
                        path.string(), v, x, y));
      }
      store(x, y, v);
    });
  } else if (layout.bitsPerSample == 8) {
    convertBlocks<uint8_t>(handle, layout, path,
                           [&](uint32_t x, uint32_t y, uint8_t v) { store(x, y, v / 255.0f); });
  } else {
    convertBlocks<uint16_t>(handle, layout, path,
                            [&](uint32_t x, uint32_t y, uint16_t v) { store(x, y, v / 65535.0f); });
  }
}

// ---------------------------------------------------------------------------
// The stack

// At most this many unknown slices between two segmented ones (docs/formats.md).
constexpr int64_t kMaxUnknownSlicesBetweenKnown = 10000;

struct SliceFile {
  fs::path path;
  int32_t index = 0;
  TiffLayout layout;
};

std::vector<SliceFile> resolveSliceFiles(const std::vector<fs::path>& files,
                                         const std::vector<int32_t>& indices, TiffRole role) {
  std::vector<SliceFile> slices;
  slices.reserve(files.size());
  for (size_t i = 0; i < files.size(); ++i) {
    slices.push_back(
        {files[i], indices.empty() ? sliceIndexFromFileName(files[i]) : indices[i], {}});
  }
  std::stable_sort(slices.begin(), slices.end(),
                   [](const SliceFile& a, const SliceFile& b) { return a.index < b.index; });
  for (size_t i = 1; i < slices.size(); ++i) {
    if (slices[i].index == slices[i - 1].index) {
      throw InputError(fmt::format(
          "{} and {}: both have slice index {}; expected one {} image per slice",
          slices[i - 1].path.string(), slices[i].path.string(), slices[i].index, roleName(role)));
    }
  }
  return slices;
}

void checkOption(const char* name, double value, bool positive) {
  if (!std::isfinite(value) || (positive && value <= 0)) {
    throw ConfigError(fmt::format("TIFF stack: {} is {}; expected a {} number", name, value,
                                  positive ? "positive" : "finite"));
  }
}

class TiffStackReader final : public VolumeReader {
 public:
  explicit TiffStackReader(const TiffStackOptions& options) {
    if (options.labelFiles.empty()) {
      throw InputError("TIFF stack: no label files given; expected at least one segmented slice");
    }
    if (!options.sliceIndices.empty() && options.sliceIndices.size() != options.labelFiles.size()) {
      throw ConfigError(fmt::format(
          "TIFF stack: {} slice indices for {} label files; expected one index per file",
          options.sliceIndices.size(), options.labelFiles.size()));
    }
    if (!options.greySliceIndices.empty() &&
        options.greySliceIndices.size() != options.greyFiles.size()) {
      throw ConfigError(
          fmt::format("TIFF stack: {} grey slice indices for {} grey files; expected one index per "
                      "file",
                      options.greySliceIndices.size(), options.greyFiles.size()));
    }
    checkOption("slice spacing", options.sliceSpacing, true);
    checkOption("pixel spacing x", options.pixelSpacingX, true);
    checkOption("pixel spacing y", options.pixelSpacingY, true);
    for (double value : options.origin) checkOption("origin", value, false);

    labels_ = resolveSliceFiles(options.labelFiles, options.sliceIndices, TiffRole::kLabels);
    grey_ = resolveSliceFiles(options.greyFiles, options.greySliceIndices, TiffRole::kGrey);
    source_ = fmt::format("TIFF stack {} ({} label files{})",
                          labels_.front().path.parent_path().string(), labels_.size(),
                          grey_.empty() ? "" : fmt::format(", {} grey files", grey_.size()));

    // Header check of every file; the first label file sets the slice size.
    const SliceFile* reference = nullptr;
    auto inspectAll = [&](std::vector<SliceFile>& slices, TiffRole role) {
      for (SliceFile& slice : slices) {
        auto handle = openForReading(slice.path, role);
        slice.layout = inspectTiff(*handle, slice.path, role);
        if (!reference) reference = &slice;
        if (slice.layout.width != reference->layout.width ||
            slice.layout.height != reference->layout.height) {
          throw InputError(fmt::format(
              "{}: {}x{} pixels, but {} is {}x{}; expected every slice (labels and grey) "
              "to have the same size",
              slice.path.string(), slice.layout.width, slice.layout.height,
              reference->path.string(), reference->layout.width, reference->layout.height));
        }
      }
    };
    inspectAll(labels_, TiffRole::kLabels);
    inspectAll(grey_, TiffRole::kGrey);

    int64_t minIndex = labels_.front().index, maxIndex = labels_.back().index;
    if (!grey_.empty()) {
      minIndex = std::min<int64_t>(minIndex, grey_.front().index);
      maxIndex = std::max<int64_t>(maxIndex, grey_.back().index);
    }
    const int64_t nz = maxIndex - minIndex + 1;
    if (nz > std::numeric_limits<int32_t>::max()) {
      throw InputError(
          fmt::format("{}: slice indices span {}..{}; expected a range of at most {} slices",
                      source_, minIndex, maxIndex, std::numeric_limits<int32_t>::max()));
    }
    // Serial sections are segmented every few slices: a gap of thousands is
    // a slice number misread from a name, and would make a huge volume of
    // unknown slices (hours of interpolation, gigabytes written).
    for (size_t i = 1; i < labels_.size(); ++i) {
      const int64_t gap = labels_[i].index - labels_[i - 1].index - 1;
      if (gap > kMaxUnknownSlicesBetweenKnown) {
        throw InputError(fmt::format(
            "{} and {}: slice indices {} and {} leave {} unknown slices between them; expected at most {} (check "
            "the slice numbers in the file names, or give input.slice_indices)",
            labels_[i - 1].path.string(), labels_[i].path.string(), labels_[i - 1].index, labels_[i].index, gap,
            kMaxUnknownSlicesBetweenKnown));
      }
    }
    firstIndex_ = minIndex;
    if (!grey_.empty()) {
      // Grey images are sorted and distinct, so the first gap is where index != minIndex +
      // position.
      for (int64_t i = 0; i < nz; ++i) {
        if (i >= static_cast<int64_t>(grey_.size()) || grey_[i].index != minIndex + i) {
          throw InputError(fmt::format(
              "{}: no grey image for slice index {} (slices span {}..{}); expected a grey "
              "image for every slice when grey images are given",
              source_, minIndex + i, minIndex, maxIndex));
        }
      }
    }

    header_.dims = Dims{reference->layout.width, reference->layout.height, nz};
    header_.spacing = {options.pixelSpacingX, options.pixelSpacingY, options.sliceSpacing};
    header_.origin = {options.origin[0], options.origin[1],
                      options.origin[2] + static_cast<double>(minIndex) * options.sliceSpacing};
    for (const SliceFile& slice : labels_)
      header_.knownSlices.push_back(static_cast<int32_t>(slice.index - minIndex));
    header_.hasOptical = !grey_.empty();
    detail::validateGeometry(source_, header_);
  }

  const VolumeHeader& header() const override { return header_; }
  std::string source() const override { return source_; }

  void readLabels(int64_t z, std::span<int32_t> labels) override {
    checkSlice(z, labels.size());
    const SliceFile* slice = find(labels_, z);
    if (!slice) {
      std::fill(labels.begin(), labels.end(), kUnknownLabel);
      return;
    }
    TiffLayout layout;
    auto handle = reopen(*slice, TiffRole::kLabels, layout);
    decodeLabels(*handle, layout, slice->path, labels);
  }

  void readOptical(int64_t z, std::span<float> grey) override {
    if (!header_.hasOptical) throw Error(source_ + ": no grey images to read");
    checkSlice(z, grey.size());
    const SliceFile* slice = find(grey_, z);  // present for every z (checked when opened)
    TiffLayout layout;
    auto handle = reopen(*slice, TiffRole::kGrey, layout);
    decodeGrey(*handle, layout, slice->path, grey);
  }

 private:
  void checkSlice(int64_t z, size_t size) const {
    if (z < 0 || z >= header_.dims.nz || static_cast<int64_t>(size) != header_.dims.sliceVoxels()) {
      throw Error(
          fmt::format("{}: slice {} requested with a buffer of {} values", source_, z, size));
    }
  }

  const SliceFile* find(const std::vector<SliceFile>& slices, int64_t z) const {
    const int64_t index = z + firstIndex_;
    auto it =
        std::lower_bound(slices.begin(), slices.end(), index,
                         [](const SliceFile& slice, int64_t value) { return slice.index < value; });
    return it != slices.end() && it->index == index ? &*it : nullptr;
  }

  // Opens a file again for its pixels; it must still look as it did when the stack was opened.
  // Reads touch no member state, so different slices may be read concurrently.
  std::unique_ptr<TiffHandle> reopen(const SliceFile& slice, TiffRole role,
                                     TiffLayout& layout) const {
    auto handle = openForReading(slice.path, role);
    layout = inspectTiff(*handle, slice.path, role);
    if (layout.width != slice.layout.width || layout.height != slice.layout.height) {
      throw InputError(fmt::format(
          "{}: now {}x{} pixels; expected {}x{} as when the stack was opened", slice.path.string(),
          layout.width, layout.height, slice.layout.width, slice.layout.height));
    }
    // Sample type or strip/tile layout may differ harmlessly: decode by the current header.
    return handle;
  }

  std::string source_;
  VolumeHeader header_;
  std::vector<SliceFile> labels_, grey_;  // sorted by slice index
  int64_t firstIndex_ = 0;
};

// ---------------------------------------------------------------------------
// Writing

template <class Sample, class SampleAt>
void writeTiffImage(const fs::path& path, int64_t nx, int64_t ny, uint16_t sampleFormat,
                    const TiffWriteOptions& options, SampleAt&& sampleAt) {
  const std::string file = path.string();
  if (options.tileSize != 0 && (options.tileSize < 16 || options.tileSize % 16 != 0)) {
    throw ConfigError(
        fmt::format("{}: TIFF tile size {}; expected 0 (strips) or a positive multiple of 16", file,
                    options.tileSize));
  }
  AtomicOutputPath output(path);
  const uint64_t rawBytes = static_cast<uint64_t>(nx) * static_cast<uint64_t>(ny) * sizeof(Sample);
  // Classic TIFF offsets are 32-bit: switch to BigTIFF well before that limit.
  TiffHandle handle(output.temporaryPath(), rawBytes > (uint64_t{1} << 31) ? "w8" : "w");
  auto fail = [&](const std::string& what) {
    throw ResourceError(
        fmt::format("{}: {} ({}); disk full or not writable?", file, what, handle.errors()));
  };
  if (!handle) fail("cannot create the TIFF file");
  TIFF* tiff = handle.get();
  const uint32_t width = static_cast<uint32_t>(nx), height = static_cast<uint32_t>(ny);
  TIFFSetField(tiff, TIFFTAG_IMAGEWIDTH, width);
  TIFFSetField(tiff, TIFFTAG_IMAGELENGTH, height);
  TIFFSetField(tiff, TIFFTAG_BITSPERSAMPLE, static_cast<uint16_t>(8 * sizeof(Sample)));
  TIFFSetField(tiff, TIFFTAG_SAMPLESPERPIXEL, uint16_t{1});
  TIFFSetField(tiff, TIFFTAG_SAMPLEFORMAT, sampleFormat);
  TIFFSetField(tiff, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
  TIFFSetField(tiff, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  if (options.compression != TiffCompression::kNone) {
    TIFFSetField(tiff, TIFFTAG_COMPRESSION,
                 options.compression == TiffCompression::kDeflate ? COMPRESSION_ADOBE_DEFLATE
                                                                  : COMPRESSION_LZW);
    TIFFSetField(
        tiff, TIFFTAG_PREDICTOR,
        sampleFormat == SAMPLEFORMAT_IEEEFP ? PREDICTOR_FLOATINGPOINT : PREDICTOR_HORIZONTAL);
  } else {
    TIFFSetField(tiff, TIFFTAG_COMPRESSION, COMPRESSION_NONE);
  }

  const size_t rowLength = static_cast<size_t>(nx);
  if (options.tileSize == 0) {
    TIFFSetField(tiff, TIFFTAG_ROWSPERSTRIP, TIFFDefaultStripSize(tiff, 0));
    std::vector<Sample> row(rowLength);
    for (uint32_t y = 0; y < height; ++y) {
      for (size_t x = 0; x < rowLength; ++x) row[x] = sampleAt(y * rowLength + x);
      if (TIFFWriteScanline(tiff, row.data(), y, 0) < 0)
        fail(fmt::format("cannot write row {}", y));
    }
  } else {
    const uint32_t tileSize = static_cast<uint32_t>(options.tileSize);
    TIFFSetField(tiff, TIFFTAG_TILEWIDTH, tileSize);
    TIFFSetField(tiff, TIFFTAG_TILELENGTH, tileSize);
    std::vector<Sample> tile(static_cast<size_t>(tileSize) * tileSize);
    for (uint32_t y0 = 0; y0 < height; y0 += tileSize) {
      for (uint32_t x0 = 0; x0 < width; x0 += tileSize) {
        std::fill(tile.begin(), tile.end(), Sample{});
        for (uint32_t r = 0; r < tileSize && y0 + r < height; ++r) {
          for (uint32_t i = 0; i < tileSize && x0 + i < width; ++i) {
            tile[r * tileSize + i] = sampleAt((y0 + r) * rowLength + x0 + i);
          }
        }
        if (TIFFWriteTile(tiff, tile.data(), x0, y0, 0, 0) < 0) {
          fail(fmt::format("cannot write the tile at pixel (x={}, y={})", x0, y0));
        }
      }
    }
  }
  // TIFFClose cannot report failure: flush first (writes the directory) and check.
  if (!TIFFFlush(tiff)) fail("cannot finish the TIFF file");
  if (!handle.close()) fail("cannot finish the TIFF file");
  output.commit();
}

void checkImageSize(const fs::path& path, size_t values, int64_t nx, int64_t ny) {
  if (nx <= 0 || ny <= 0 || nx > std::numeric_limits<uint32_t>::max() ||
      ny > std::numeric_limits<uint32_t>::max()) {
    throw Error(fmt::format("{}: cannot write a {}x{} TIFF image", path.string(), nx, ny));
  }
  if (static_cast<uint64_t>(values) != static_cast<uint64_t>(nx) * static_cast<uint64_t>(ny)) {
    throw Error(
        fmt::format("{}: {} values given for a {}x{} image", path.string(), values, nx, ny));
  }
}

// Natural order: runs of digits compare by value, so slice_2 sorts before slice_10.
bool naturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool digitA = std::isdigit(static_cast<unsigned char>(a[i]));
    const bool digitB = std::isdigit(static_cast<unsigned char>(b[j]));
    if (digitA && digitB) {
      size_t endA = i, endB = j;
      while (endA < a.size() && std::isdigit(static_cast<unsigned char>(a[endA]))) ++endA;
      while (endB < b.size() && std::isdigit(static_cast<unsigned char>(b[endB]))) ++endB;
      size_t startA = i, startB = j;  // skip leading zeros, then longer means larger
      while (startA + 1 < endA && a[startA] == '0') ++startA;
      while (startB + 1 < endB && b[startB] == '0') ++startB;
      const std::string_view numberA(a.data() + startA, endA - startA),
          numberB(b.data() + startB, endB - startB);
      if (numberA.size() != numberB.size()) return numberA.size() < numberB.size();
      if (numberA != numberB) return numberA < numberB;
      i = endA;
      j = endB;
      continue;
    }
    if (a[i] != b[j]) return a[i] < b[j];
    ++i;
    ++j;
  }
  if ((i < a.size()) != (j < b.size())) return j < b.size();
  return a < b;  // equal by value (e.g. "01" vs "1"): fall back to plain order
}

bool wildcardMatch(std::string_view pattern, std::string_view name) {
  // Iterative matcher with backtracking to the last '*'.
  size_t p = 0, n = 0, star = std::string_view::npos, starMatch = 0;
  while (n < name.size()) {
    if (p < pattern.size() && (pattern[p] == '?' || pattern[p] == name[n])) {
      ++p;
      ++n;
    } else if (p < pattern.size() && pattern[p] == '*') {
      star = p++;
      starMatch = n;
    } else if (star != std::string_view::npos) {
      p = star + 1;
      n = ++starMatch;
    } else {
      return false;
    }
  }
  while (p < pattern.size() && pattern[p] == '*') ++p;
  return p == pattern.size();
}

bool hasTiffExtension(const fs::path& path) {
  const std::string ext = detail::lowercaseExtension(path);
  return ext == ".tif" || ext == ".tiff";
}

}  // namespace

int32_t sliceIndexFromFileName(const fs::path& file) {
  const std::string stem = file.stem().string();
  size_t end = stem.size();
  while (end > 0 && !std::isdigit(static_cast<unsigned char>(stem[end - 1]))) --end;
  size_t begin = end;
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(stem[begin - 1]))) --begin;
  if (begin == end) {
    throw InputError(
        fmt::format("{}: no digits in the file name; expected a slice number in it "
                    "(e.g. slice_0042.tif) or an explicit list of slice indices",
                    file.string()));
  }
  int64_t value = 0;
  for (size_t i = begin; i < end; ++i) {
    value = value * 10 + (stem[i] - '0');
    if (value > std::numeric_limits<int32_t>::max()) {
      throw InputError(fmt::format("{}: slice number {} in the file name exceeds {}", file.string(),
                                   stem.substr(begin, end - begin),
                                   std::numeric_limits<int32_t>::max()));
    }
  }
  return static_cast<int32_t>(value);
}

std::unique_ptr<VolumeReader> openTiffStackReader(const TiffStackOptions& options) {
  return std::make_unique<TiffStackReader>(options);
}

std::vector<fs::path> listTiffFiles(const fs::path& folderOrGlob) {
  const std::string name = folderOrGlob.filename().string();
  const bool pattern = name.find_first_of("*?") != std::string::npos;
  std::error_code ec;
  std::vector<fs::path> files;
  if (!pattern && fs::is_regular_file(folderOrGlob, ec)) return {folderOrGlob};

  const fs::path folder =
      pattern ? (folderOrGlob.has_parent_path() ? folderOrGlob.parent_path() : fs::path("."))
              : folderOrGlob;
  if (folder.string().find_first_of("*?") != std::string::npos) {
    throw ConfigError(
        fmt::format("{}: wildcards are allowed only in the file name, not in folder names",
                    folderOrGlob.string()));
  }
  if (!fs::is_directory(folder, ec)) {
    throw InputError(
        fmt::format("{}: no such {}", folder.string(), pattern ? "folder" : "file or folder"));
  }
  fs::directory_iterator it(folder, ec);
  if (ec)
    throw InputError(fmt::format("{}: cannot list the folder ({})", folder.string(), ec.message()));
  for (; it != fs::directory_iterator(); it.increment(ec)) {
    if (ec)
      throw InputError(
          fmt::format("{}: cannot list the folder ({})", folder.string(), ec.message()));
    const std::string entry = it->path().filename().string();
    // Hidden files (editor backups, macOS "._" forks, our own temporary outputs) are never slices.
    if (entry.front() == '.' && !(pattern && name.front() == '.')) continue;
    if (!(pattern ? wildcardMatch(name, entry) : hasTiffExtension(entry))) continue;
    // Skipping a matching entry would make its slice unknown, to be interpolated.
    std::error_code typeError;
    const fs::file_status status = it->status(typeError);  // follows symbolic links
    if (fs::is_regular_file(status)) {
      files.push_back(it->path());
    } else if (std::error_code linkError; it->is_symlink(linkError) && !fs::exists(status)) {
      throw InputError(fmt::format("{}: broken symbolic link (to {}); expected a TIFF slice image",
                                   it->path().string(),
                                   fs::read_symlink(it->path(), linkError).string()));
    } else if (typeError && !fs::exists(status)) {
      throw InputError(fmt::format("{}: cannot read the entry ({}); expected a TIFF slice image",
                                   it->path().string(), typeError.message()));
    } else {
      throw InputError(fmt::format("{}: not a regular file; expected a TIFF slice image",
                                   it->path().string()));
    }
  }
  if (files.empty()) {
    throw InputError(
        pattern ? fmt::format("{}: no files match this pattern", folderOrGlob.string())
                : fmt::format("{}: no .tif or .tiff files in this folder", folder.string()));
  }
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return naturalLess(a.filename().string(), b.filename().string());
  });
  return files;
}

void writeTiffLabels(const fs::path& path, std::span<const int32_t> labels, int64_t nx, int64_t ny,
                     const TiffWriteOptions& options) {
  checkImageSize(path, labels.size(), nx, ny);
  const int bits = options.bitsPerSample;
  if (bits != 8 && bits != 16 && bits != 32) {
    throw ConfigError(
        fmt::format("{}: {}-bit TIFF labels requested; expected 8, 16 or 32", path.string(), bits));
  }
  const int64_t maxLabel =
      bits == 32 ? std::numeric_limits<int32_t>::max() : (int64_t{1} << bits) - 1;
  for (size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0 || labels[i] > maxLabel) {
      throw InputError(fmt::format(
          "{}: label {} at pixel (x={}, y={}) does not fit a {}-bit unsigned TIFF "
          "(expected 0..{}{})",
          path.string(), labels[i], static_cast<int64_t>(i) % nx, static_cast<int64_t>(i) / nx,
          bits, maxLabel,
          labels[i] < 0 ? "; void and unknown voxels cannot be stored" : "; use more bits"));
    }
  }
  switch (bits) {
    case 8:
      writeTiffImage<uint8_t>(path, nx, ny, SAMPLEFORMAT_UINT, options,
                              [&](size_t i) { return static_cast<uint8_t>(labels[i]); });
      break;
    case 16:
      writeTiffImage<uint16_t>(path, nx, ny, SAMPLEFORMAT_UINT, options,
                               [&](size_t i) { return static_cast<uint16_t>(labels[i]); });
      break;
    default:
      writeTiffImage<uint32_t>(path, nx, ny, SAMPLEFORMAT_UINT, options,
                               [&](size_t i) { return static_cast<uint32_t>(labels[i]); });
      break;
  }
}

void writeTiffGrey(const fs::path& path, std::span<const float> grey, int64_t nx, int64_t ny,
                   const TiffWriteOptions& options) {
  checkImageSize(path, grey.size(), nx, ny);
  const int bits = options.bitsPerSample;
  if (bits != 8 && bits != 16 && bits != 32) {
    throw ConfigError(
        fmt::format("{}: {}-bit TIFF grey values requested; expected 8, 16 (integer) or 32 (float)",
                    path.string(), bits));
  }
  for (size_t i = 0; i < grey.size(); ++i) {
    if (std::isfinite(grey[i]) && grey[i] >= 0.0f && grey[i] <= 1.0f) continue;
    throw InputError(fmt::format(
        "{}: grey value {} at pixel (x={}, y={}); expected a number in [0, 1]", path.string(),
        grey[i], static_cast<int64_t>(i) % nx, static_cast<int64_t>(i) / nx));
  }
  switch (bits) {
    case 8:
      writeTiffImage<uint8_t>(path, nx, ny, SAMPLEFORMAT_UINT, options, [&](size_t i) {
        return static_cast<uint8_t>(std::lround(grey[i] * 255.0f));
      });
      break;
    case 16:
      writeTiffImage<uint16_t>(path, nx, ny, SAMPLEFORMAT_UINT, options, [&](size_t i) {
        return static_cast<uint16_t>(std::lround(grey[i] * 65535.0f));
      });
      break;
    default:
      writeTiffImage<float>(path, nx, ny, SAMPLEFORMAT_IEEEFP, options,
                            [&](size_t i) { return grey[i]; });
      break;
  }
}

}  // namespace grainmesh
