// HDF5 label volumes (docs/formats.md): /labels int32 (nz, ny, nx), optional
// /optical float32, spacing/origin attributes (z, y, x), /known_slices.
// Every slice is a hyperslab read or write, so nothing needs the dense volume.
#include "io/hdf5_volume.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <limits>
#include <optional>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "io/hdf5_handle.hpp"
#include "io/validate.hpp"

namespace grainmesh {
namespace detail {

std::recursive_mutex& hdf5Mutex() {
  static std::recursive_mutex mutex;
  return mutex;
}

void quietHdf5Errors() {
  static std::once_flag once;
  // After a failed write (disk full) HDF5 1.10 can crash closing the broken
  // dataset again at exit; the process is ending anyway, so skip its atexit.
  std::call_once(once, [] { H5dont_atexit(); });
  thread_local bool quiet = false;
  if (!quiet) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    quiet = true;
  }
}

}  // namespace detail

namespace {

using detail::H5Id;

// Memory space for one slice in the shape of its file selection, (1, ny, nx)
// then 1 for each further dimension: with a flat space HDF5 maps every
// element to its chunk one by one (an 800x213 slice: 11.2 ms instead of 2.4).
H5Id sliceMemorySpace(int rank, const Dims& dims) {
  std::vector<hsize_t> count(static_cast<size_t>(rank), 1);
  count[1] = static_cast<hsize_t>(dims.ny);
  count[2] = static_cast<hsize_t>(dims.nx);
  return H5Id(H5Screate_simple(rank, count.data(), nullptr));
}

bool linkExists(hid_t file, const std::string& path) {
  // H5Lexists needs every intermediate group to exist, so walk the path.
  std::string partial;
  size_t start = path.front() == '/' ? 1 : 0;
  while (start <= path.size()) {
    size_t end = path.find('/', start);
    if (end == std::string::npos) end = path.size();
    // append(), not "/" + substr(): gcc 12 warns falsely (-Wrestrict) on the latter.
    partial.push_back('/');
    partial.append(path, start, end - start);
    if (H5Lexists(file, partial.c_str(), H5P_DEFAULT) <= 0) return false;
    start = end + 1;
  }
  return true;
}

std::vector<hsize_t> datasetShape(hid_t dataset) {
  H5Id space(H5Dget_space(dataset));
  const int rank = H5Sget_simple_extent_ndims(space);
  std::vector<hsize_t> shape(std::max(rank, 0));
  if (rank > 0) H5Sget_simple_extent_dims(space, shape.data(), nullptr);
  return shape;
}

std::string shapeText(const std::vector<hsize_t>& shape) {
  std::string text = "(";
  for (size_t i = 0; i < shape.size(); ++i) text += (i ? ", " : "") + std::to_string(shape[i]);
  return text + ")";
}

// Reads a small 1-D numeric dataset or attribute of exactly `count` values as doubles.
std::optional<std::vector<double>> readDoubleAttribute(hid_t object, const char* name, size_t count,
                                                       const std::string& source) {
  if (H5Aexists(object, name) <= 0) return std::nullopt;
  H5Id attribute(H5Aopen(object, name, H5P_DEFAULT));
  H5Id space(H5Aget_space(attribute));
  const hssize_t points = H5Sget_simple_extent_npoints(space);
  H5Id type(H5Aget_type(attribute));
  const H5T_class_t typeClass = H5Tget_class(type);
  if (points != static_cast<hssize_t>(count) || (typeClass != H5T_FLOAT && typeClass != H5T_INTEGER)) {
    throw InputError(fmt::format("{}: attribute '{}' has {} values; expected {} numbers (z, y, x)", source,
                                 name, points, count));
  }
  std::vector<double> values(count);
  if (H5Aread(attribute, H5T_NATIVE_DOUBLE, values.data()) < 0) {
    throw InputError(fmt::format("{}: cannot read attribute '{}'", source, name));
  }
  return values;
}

std::vector<double> readDoubleDataset(hid_t file, const std::string& path, size_t count,
                                      const std::string& source) {
  H5Id dataset(H5Dopen2(file, path.c_str(), H5P_DEFAULT));
  if (!dataset.valid()) throw InputError(fmt::format("{}: cannot open dataset {}", source, path));
  H5Id space(H5Dget_space(dataset));
  if (H5Sget_simple_extent_npoints(space) != static_cast<hssize_t>(count)) {
    throw InputError(fmt::format("{}: dataset {} should hold {} values", source, path, count));
  }
  std::vector<double> values(count);
  if (H5Dread(dataset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0) {
    throw InputError(fmt::format("{}: cannot read dataset {}", source, path));
  }
  return values;
}

// Names of common third-party filters, for files that do not store one.
const char* knownFilterName(H5Z_filter_t id) {
  switch (id) {
    case 307: return "bzip2";
    case 32000: return "LZF";
    case 32001: return "Blosc";
    case 32004: return "LZ4";
    case 32008: return "bitshuffle";
    case 32015: return "Zstandard";
    default: return "no name recorded";
  }
}

// Whether any stored chunk went through filter `index` of the pipeline: an
// optional filter that was missing or failed when a chunk was written is
// skipped for that chunk (its bit in the chunk's filter mask is set).
bool filterApplied(hid_t dataset, unsigned index) {
  // HDF5 1.10 refuses H5S_ALL here: pass the whole dataspace.
  H5Id space(H5Dget_space(dataset));
  hsize_t chunks = 0;
  if (H5Dget_num_chunks(dataset, space, &chunks) < 0) return true;
  std::vector<hsize_t> offset(static_cast<size_t>(std::max(H5Sget_simple_extent_ndims(space), 0)));
  for (hsize_t i = 0; i < chunks; ++i) {
    unsigned mask = 0;
    haddr_t address = 0;
    hsize_t size = 0;
    if (H5Dget_chunk_info(dataset, space, i, offset.data(), &mask, &address, &size) < 0) return true;
    if (!(mask & (1u << index))) return true;
  }
  return false;
}

// A filter this HDF5 cannot decode fails only when a chunk is read, as an
// anonymous read error: name it when the dataset is opened instead.
void checkFilters(hid_t dataset, const std::string& path, const std::string& source) {
  H5Id creation(H5Dget_create_plist(dataset));
  const int filters = H5Pget_nfilters(creation);
  for (int i = 0; i < filters; ++i) {
    unsigned flags = 0, filterConfig = 0, decoders = 0;
    size_t values = 0;
    char name[256] = "";
    const H5Z_filter_t id = H5Pget_filter2(creation, static_cast<unsigned>(i), &flags, &values, nullptr,
                                           sizeof name, name, &filterConfig);
    if (id < 0) throw InputError(fmt::format("{}: cannot read the filter pipeline of dataset {}", source, path));
    if (H5Zfilter_avail(id) > 0 && H5Zget_filter_info(id, &decoders) >= 0 &&
        (decoders & H5Z_FILTER_CONFIG_DECODE_ENABLED)) {
      continue;
    }
    if ((flags & H5Z_FLAG_OPTIONAL) && !filterApplied(dataset, static_cast<unsigned>(i))) continue;
    throw InputError(fmt::format(
        "{}: dataset {} is compressed with HDF5 filter {} ({}), which this HDF5 library cannot decode; "
        "install the filter's plugin (see HDF5_PLUGIN_PATH) or store the dataset with deflate or uncompressed",
        source, path, id, name[0] ? name : knownFilterName(id)));
  }
}

H5Id openFileForReading(const std::filesystem::path& path) {
  detail::quietHdf5Errors();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw InputError(path.string() + ": no such file");
  if (!std::filesystem::is_regular_file(path, ec)) throw InputError(path.string() + ": not a regular file");
  const htri_t isHdf5 = H5Fis_hdf5(path.c_str());
  if (isHdf5 <= 0) {
    throw InputError(path.string() + ": not an HDF5 file, or unreadable (expected an HDF5 label volume)");
  }
  H5Id file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT));
  if (!file.valid()) {
    throw InputError(path.string() + ": cannot open the HDF5 file (truncated or damaged?)");
  }
  return file;
}

// Where the geometry comes from: our attributes, or a DREAM.3D image geometry group.
struct Hdf5Layout {
  std::string labelsPath;
  std::string opticalPath;  // empty: none
  bool allowTrailingComponent = false;  // DREAM.3D arrays are (z, y, x, 1)
  std::string dream3dGeometryGroup;     // empty: read spacing/origin attributes
};

class Hdf5VolumeReader final : public VolumeReader {
 public:
  Hdf5VolumeReader(const std::filesystem::path& path, const Hdf5Layout& layout) : source_(path.string()) {
    detail::Hdf5Lock lock;
    file_ = openFileForReading(path);
    if (!linkExists(file_, layout.labelsPath)) {
      throw InputError(fmt::format("{}: no dataset {} (expected the label volume there)", source_,
                                   layout.labelsPath));
    }
    labels_ = H5Id(H5Dopen2(file_, layout.labelsPath.c_str(), H5P_DEFAULT));
    if (!labels_.valid()) throw InputError(fmt::format("{}: cannot open dataset {}", source_, layout.labelsPath));

    std::vector<hsize_t> shape = datasetShape(labels_);
    if (layout.allowTrailingComponent && shape.size() == 4 && shape[3] == 1) shape.pop_back();
    if (shape.size() != 3) {
      throw InputError(fmt::format("{}: dataset {} has shape {}; expected 3 dimensions (z, y, x){}", source_,
                                   layout.labelsPath, shapeText(datasetShape(labels_)),
                                   layout.allowTrailingComponent ? " or (z, y, x, 1)" : ""));
    }
    header_.dims = Dims{static_cast<int64_t>(shape[2]), static_cast<int64_t>(shape[1]),
                        static_cast<int64_t>(shape[0])};
    rank_ = static_cast<int>(datasetShape(labels_).size());

    H5Id type(H5Dget_type(labels_));
    if (H5Tget_class(type) != H5T_INTEGER) {
      throw InputError(fmt::format("{}: dataset {} holds non-integer values; expected int32 labels", source_,
                                   layout.labelsPath));
    }
    const size_t size = H5Tget_size(type);
    const bool isSigned = H5Tget_sign(type) == H5T_SGN_2;
    // Types that may hold values outside int32 are read wide and range-checked.
    wideRead_ = isSigned ? size > 4 : size > 2;
    // uint64 values above INT64_MAX would be clamped by an int64 read.
    unsignedWideRead_ = !isSigned && size > 4;
    checkFilters(labels_, layout.labelsPath, source_);

    if (layout.dream3dGeometryGroup.empty()) {
      if (auto spacing = readDoubleAttribute(labels_, "spacing", 3, source_)) {
        header_.spacing = {(*spacing)[2], (*spacing)[1], (*spacing)[0]};
      }
      if (auto origin = readDoubleAttribute(labels_, "origin", 3, source_)) {
        header_.origin = {(*origin)[2], (*origin)[1], (*origin)[0]};
      }
    } else {
      readDream3dGeometry(layout.dream3dGeometryGroup);
    }
    detail::validateGeometry(source_, header_);

    if (!layout.opticalPath.empty() && linkExists(file_, layout.opticalPath)) {
      optical_ = H5Id(H5Dopen2(file_, layout.opticalPath.c_str(), H5P_DEFAULT));
      std::vector<hsize_t> opticalShape = datasetShape(optical_);
      if (opticalShape != std::vector<hsize_t>(shape.begin(), shape.end())) {
        throw InputError(fmt::format("{}: optical dataset {} has shape {}; expected the labels' shape {}",
                                     source_, layout.opticalPath, shapeText(opticalShape), shapeText(shape)));
      }
      H5Id opticalType(H5Dget_type(optical_));
      if (H5Tget_class(opticalType) != H5T_FLOAT) {
        throw InputError(fmt::format("{}: optical dataset {} is not floating point; expected float32 in [0, 1]",
                                     source_, layout.opticalPath));
      }
      checkFilters(optical_, layout.opticalPath, source_);
      header_.hasOptical = true;
    }

    if (linkExists(file_, "/known_slices")) {
      H5Id known(H5Dopen2(file_, "/known_slices", H5P_DEFAULT));
      H5Id knownType(H5Dget_type(known));
      if (H5Tget_class(knownType) != H5T_INTEGER) {
        throw InputError(source_ + ": /known_slices must hold integer slice indices");
      }
      H5Id space(H5Dget_space(known));
      const hssize_t count = H5Sget_simple_extent_npoints(space);
      const size_t slices = static_cast<size_t>(std::max<hssize_t>(count, 0));
      // Read wide, so an index beyond int32 is reported as it is, not clamped.
      const bool unsignedKnown = H5Tget_sign(knownType) == H5T_SGN_NONE;
      std::vector<uint64_t> unsignedIndices(unsignedKnown ? slices : 0);
      std::vector<int64_t> signedIndices(unsignedKnown ? 0 : slices);
      if (count > 0 &&
          (unsignedKnown
               ? H5Dread(known, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, unsignedIndices.data())
               : H5Dread(known, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, signedIndices.data())) < 0) {
        throw InputError(source_ + ": cannot read /known_slices");
      }
      header_.knownSlices.resize(slices);
      for (size_t i = 0; i < slices; ++i) {
        const bool fits = unsignedKnown ? unsignedIndices[i] < static_cast<uint64_t>(header_.dims.nz)
                                        : signedIndices[i] >= 0 && signedIndices[i] < header_.dims.nz;
        if (!fits) {
          throw InputError(fmt::format("{}: known slice {} is outside the volume (expected 0..{})", source_,
                                       unsignedKnown ? fmt::format("{}", unsignedIndices[i])
                                                     : fmt::format("{}", signedIndices[i]),
                                       header_.dims.nz - 1));
        }
        header_.knownSlices[i] =
            static_cast<int32_t>(unsignedKnown ? static_cast<int64_t>(unsignedIndices[i]) : signedIndices[i]);
      }
      detail::normalizeKnownSlices(source_, header_.dims.nz, header_.knownSlices);
      checkUnlistedSlices();
    } else {
      // No list: a slice is known when it holds no -2 at all.
      std::vector<int32_t> slice(header_.dims.sliceVoxels());
      for (int64_t z = 0; z < header_.dims.nz; ++z) {
        readRawLabels(z, slice);
        if (detail::classifySlice(source_, z, slice, header_.dims.nx) == detail::SliceKind::kKnown) {
          header_.knownSlices.push_back(static_cast<int32_t>(z));
        }
      }
    }
  }

  ~Hdf5VolumeReader() override {
    detail::Hdf5Lock lock;
    optical_.reset();
    labels_.reset();
    file_.reset();
  }

  const VolumeHeader& header() const override { return header_; }
  std::string source() const override { return source_; }

  void readLabels(int64_t z, std::span<int32_t> labels) override {
    checkSlice(z, labels.size());
    const bool known = header_.isKnown(z);
    if (!known) {
      std::fill(labels.begin(), labels.end(), kUnknownLabel);
      return;
    }
    detail::Hdf5Lock lock;
    readRawLabels(z, labels);
    detail::validateLabelSlice(source_, header_, z, labels);
  }

  void readOptical(int64_t z, std::span<float> grey) override {
    if (!header_.hasOptical) throw Error(source_ + ": no optical volume to read");
    checkSlice(z, grey.size());
    detail::Hdf5Lock lock;
    H5Id fileSpace = sliceSpace(optical_, z);
    H5Id memorySpace = memorySliceSpace();
    if (H5Dread(optical_, H5T_NATIVE_FLOAT, memorySpace, fileSpace, H5P_DEFAULT, grey.data()) < 0) {
      throw InputError(fmt::format("{}: cannot read optical slice {} (truncated or damaged file?)", source_, z));
    }
    detail::validateGreySlice(source_, z, grey, header_.dims.nx);
  }

 private:
  void checkSlice(int64_t z, size_t size) const {
    if (z < 0 || z >= header_.dims.nz || static_cast<int64_t>(size) != header_.dims.sliceVoxels()) {
      throw Error(fmt::format("{}: slice {} requested with a buffer of {} values", source_, z, size));
    }
  }

  H5Id sliceSpace(hid_t dataset, int64_t z) const {
    H5Id space(H5Dget_space(dataset));
    std::vector<hsize_t> start(rank_, 0), count(rank_, 1);
    start[0] = static_cast<hsize_t>(z);
    count[1] = static_cast<hsize_t>(header_.dims.ny);
    count[2] = static_cast<hsize_t>(header_.dims.nx);
    H5Sselect_hyperslab(space, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
    return space;
  }

  H5Id memorySliceSpace() const { return sliceMemorySpace(rank_, header_.dims); }

  void readRawLabels(int64_t z, std::span<int32_t> labels) {
    H5Id fileSpace = sliceSpace(labels_, z);
    H5Id memorySpace = memorySliceSpace();
    herr_t status;
    if (!wideRead_) {
      status = H5Dread(labels_, H5T_NATIVE_INT32, memorySpace, fileSpace, H5P_DEFAULT, labels.data());
    } else if (unsignedWideRead_) {
      unsignedWide_.resize(labels.size());
      status = H5Dread(labels_, H5T_NATIVE_UINT64, memorySpace, fileSpace, H5P_DEFAULT, unsignedWide_.data());
      for (size_t i = 0; status >= 0 && i < unsignedWide_.size(); ++i) {
        if (unsignedWide_[i] > static_cast<uint64_t>(std::numeric_limits<int32_t>::max())) {
          throw InputError(fmt::format("{}: label {} at voxel (x={}, y={}, z={}) does not fit in int32", source_,
                                       unsignedWide_[i], i % header_.dims.nx, i / header_.dims.nx, z));
        }
        labels[i] = static_cast<int32_t>(unsignedWide_[i]);
      }
    } else {
      wide_.resize(labels.size());
      status = H5Dread(labels_, H5T_NATIVE_INT64, memorySpace, fileSpace, H5P_DEFAULT, wide_.data());
      for (size_t i = 0; status >= 0 && i < wide_.size(); ++i) {
        if (wide_[i] > std::numeric_limits<int32_t>::max() || wide_[i] < std::numeric_limits<int32_t>::min()) {
          throw InputError(fmt::format("{}: label {} at voxel (x={}, y={}, z={}) does not fit in int32", source_,
                                       wide_[i], i % header_.dims.nx, i / header_.dims.nx, z));
        }
        labels[i] = static_cast<int32_t>(wide_[i]);
      }
    }
    if (status < 0) {
      throw InputError(fmt::format("{}: cannot read label slice {} (truncated or damaged file?)", source_, z));
    }
  }

  // Slices missing from /known_slices are never read again (they read as -2
  // and get interpolated), so labels in them would be lost silently: check
  // each once, one slice at a time.
  void checkUnlistedSlices() {
    if (header_.fullySegmented()) return;
    std::vector<int32_t> slice(header_.dims.sliceVoxels());
    for (int64_t z = 0; z < header_.dims.nz; ++z) {
      if (header_.isKnown(z)) continue;
      readRawLabels(z, slice);
      const auto labelled = std::find_if(slice.begin(), slice.end(), [](int32_t v) { return v != kUnknownLabel; });
      if (labelled == slice.end()) continue;
      const int64_t i = labelled - slice.begin();
      throw InputError(fmt::format(
          "{}: slice {} is not listed in /known_slices ({} of {} slices listed) but voxel (x={}, y={}) holds "
          "label {}; expected -2 (unknown) in every unlisted slice, or the slice listed in /known_slices",
          source_, z, header_.knownSlices.size(), header_.dims.nz, i % header_.dims.nx, i / header_.dims.nx,
          *labelled));
    }
  }

  void readDream3dGeometry(const std::string& group) {
    const std::string dimsPath = group + "/DIMENSIONS";
    if (!linkExists(file_, dimsPath)) {
      throw InputError(fmt::format("{}: no {} (expected a DREAM.3D image geometry)", source_, dimsPath));
    }
    const auto dimensions = readDoubleDataset(file_, dimsPath, 3, source_);  // x, y, z
    if (static_cast<int64_t>(dimensions[0]) != header_.dims.nx ||
        static_cast<int64_t>(dimensions[1]) != header_.dims.ny ||
        static_cast<int64_t>(dimensions[2]) != header_.dims.nz) {
      throw InputError(fmt::format("{}: geometry DIMENSIONS ({}, {}, {}) do not match the array ({}, {}, {})",
                                   source_, dimensions[0], dimensions[1], dimensions[2], header_.dims.nx,
                                   header_.dims.ny, header_.dims.nz));
    }
    for (const char* name : {"SPACING", "RESOLUTION"}) {
      if (linkExists(file_, group + "/" + name)) {
        const auto spacing = readDoubleDataset(file_, group + "/" + name, 3, source_);
        header_.spacing = {spacing[0], spacing[1], spacing[2]};
        break;
      }
    }
    if (linkExists(file_, group + "/ORIGIN")) {
      const auto origin = readDoubleDataset(file_, group + "/ORIGIN", 3, source_);
      header_.origin = {origin[0], origin[1], origin[2]};
    }
  }

  std::string source_;
  VolumeHeader header_;
  H5Id file_, labels_, optical_;
  int rank_ = 3;
  bool wideRead_ = false;
  bool unsignedWideRead_ = false;
  std::vector<uint64_t> unsignedWide_;
  std::vector<int64_t> wide_;
};

class Hdf5VolumeWriter final : public VolumeWriter {
 public:
  Hdf5VolumeWriter(const std::filesystem::path& path, const VolumeHeader& header,
                   const VolumeWriteOptions& options)
      : output_(path), header_(header) {
    detail::validateGeometry(path.string(), header_);
    detail::Hdf5Lock lock;
    // Strong close: closing the file also closes datasets a failed write left open.
    H5Id access(H5Pcreate(H5P_FILE_ACCESS));
    H5Pset_fclose_degree(access, H5F_CLOSE_STRONG);
    H5Id creation = detail::untimedCreation(H5P_FILE_CREATE);
    file_ = H5Id(H5Fcreate(output_.temporaryPath().c_str(), H5F_ACC_TRUNC, creation, access));
    if (!file_.valid()) fail("cannot create the file");

    const hsize_t shape[3] = {static_cast<hsize_t>(header_.dims.nz), static_cast<hsize_t>(header_.dims.ny),
                              static_cast<hsize_t>(header_.dims.nx)};
    // One chunk is a slice tile of at most 512x512: slice reads touch only their own chunks.
    const hsize_t chunk[3] = {1, std::min<hsize_t>(shape[1], 512), std::min<hsize_t>(shape[2], 512)};
    H5Id space(H5Screate_simple(3, shape, nullptr));
    H5Id properties = detail::untimedCreation(H5P_DATASET_CREATE);
    H5Pset_chunk(properties, 3, chunk);
    if (options.compressionLevel > 0) {
      H5Pset_shuffle(properties);
      H5Pset_deflate(properties, static_cast<unsigned>(std::min(options.compressionLevel, 9)));
    }
    const int32_t unknown = kUnknownLabel;
    H5Pset_fill_value(properties, H5T_NATIVE_INT32, &unknown);
    labels_ = H5Id(H5Dcreate2(file_, "/labels", H5T_STD_I32LE, space, H5P_DEFAULT, properties, H5P_DEFAULT));
    if (!labels_.valid()) fail("cannot create /labels");
    writeAttribute(labels_, "spacing", {header_.spacing[2], header_.spacing[1], header_.spacing[0]});
    writeAttribute(labels_, "origin", {header_.origin[2], header_.origin[1], header_.origin[0]});

    if (header_.hasOptical) {
      H5Id opticalProperties(H5Pcopy(properties));
      const float zero = 0.0f;
      H5Pset_fill_value(opticalProperties, H5T_NATIVE_FLOAT, &zero);
      optical_ = H5Id(
          H5Dcreate2(file_, "/optical", H5T_IEEE_F32LE, space, H5P_DEFAULT, opticalProperties, H5P_DEFAULT));
      if (!optical_.valid()) fail("cannot create /optical");
    }

    const hsize_t knownCount = header_.knownSlices.size();
    H5Id knownSpace(H5Screate_simple(1, &knownCount, nullptr));
    H5Id knownProperties = detail::untimedCreation(H5P_DATASET_CREATE);
    H5Id known(H5Dcreate2(file_, "/known_slices", H5T_STD_I32LE, knownSpace, H5P_DEFAULT, knownProperties,
                          H5P_DEFAULT));
    if (!known.valid() || (knownCount > 0 && H5Dwrite(known, H5T_NATIVE_INT32, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                                      header_.knownSlices.data()) < 0)) {
      fail("cannot write /known_slices");
    }
    labelsWritten_.assign(header_.dims.nz, false);
    opticalWritten_.assign(header_.hasOptical ? header_.dims.nz : 0, false);
  }

  void writeLabels(int64_t z, std::span<const int32_t> labels) override {
    checkSlice(z, labels.size());
    detail::Hdf5Lock lock;
    H5Id fileSpace = sliceSpace(labels_, z);
    H5Id memorySpace = memorySliceSpace();
    if (H5Dwrite(labels_, H5T_NATIVE_INT32, memorySpace, fileSpace, H5P_DEFAULT, labels.data()) < 0) {
      fail(fmt::format("cannot write label slice {}", z));
    }
    labelsWritten_[z] = true;
  }

  void writeOptical(int64_t z, std::span<const float> grey) override {
    if (!header_.hasOptical) throw Error(output_.finalPath().string() + ": header declares no optical volume");
    checkSlice(z, grey.size());
    detail::Hdf5Lock lock;
    H5Id fileSpace = sliceSpace(optical_, z);
    H5Id memorySpace = memorySliceSpace();
    if (H5Dwrite(optical_, H5T_NATIVE_FLOAT, memorySpace, fileSpace, H5P_DEFAULT, grey.data()) < 0) {
      fail(fmt::format("cannot write optical slice {}", z));
    }
    opticalWritten_[z] = true;
  }

  void commit() override {
    detail::Hdf5Lock lock;
    auto missing = std::find(labelsWritten_.begin(), labelsWritten_.end(), false);
    if (missing != labelsWritten_.end()) {
      throw Error(fmt::format("{}: label slice {} was never written", output_.finalPath().string(),
                              missing - labelsWritten_.begin()));
    }
    missing = std::find(opticalWritten_.begin(), opticalWritten_.end(), false);
    if (missing != opticalWritten_.end()) {
      throw Error(fmt::format("{}: optical slice {} was never written", output_.finalPath().string(),
                              missing - opticalWritten_.begin()));
    }
    bool ok = labels_.reset();
    ok = optical_.reset() && ok;
    ok = H5Fflush(file_, H5F_SCOPE_GLOBAL) >= 0 && ok;
    ok = file_.reset() && ok;
    if (!ok) fail("cannot finish the file");
    output_.commit();
  }

  ~Hdf5VolumeWriter() override {
    detail::Hdf5Lock lock;
    labels_.reset();
    optical_.reset();
    file_.reset();
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw ResourceError(fmt::format("{}: {} (disk full or not writable?)", output_.finalPath().string(), what));
  }

  void checkSlice(int64_t z, size_t size) const {
    if (z < 0 || z >= header_.dims.nz || static_cast<int64_t>(size) != header_.dims.sliceVoxels()) {
      throw Error(fmt::format("{}: slice {} written with {} values", output_.finalPath().string(), z, size));
    }
  }

  H5Id sliceSpace(hid_t dataset, int64_t z) const {
    H5Id space(H5Dget_space(dataset));
    const hsize_t start[3] = {static_cast<hsize_t>(z), 0, 0};
    const hsize_t count[3] = {1, static_cast<hsize_t>(header_.dims.ny), static_cast<hsize_t>(header_.dims.nx)};
    H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr);
    return space;
  }
  H5Id memorySliceSpace() const { return sliceMemorySpace(3, header_.dims); }

  void writeAttribute(hid_t object, const char* name, std::vector<double> values) {
    const hsize_t count = values.size();
    H5Id space(H5Screate_simple(1, &count, nullptr));
    H5Id attribute(H5Acreate2(object, name, H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT));
    if (!attribute.valid() || H5Awrite(attribute, H5T_NATIVE_DOUBLE, values.data()) < 0) {
      fail(std::string("cannot write attribute ") + name);
    }
  }

  AtomicOutputPath output_;
  VolumeHeader header_;
  H5Id file_, labels_, optical_;
  std::vector<bool> labelsWritten_, opticalWritten_;
};

}  // namespace

std::unique_ptr<VolumeReader> openHdf5VolumeReader(const std::filesystem::path& path,
                                                   const VolumeReadOptions& options) {
  Hdf5Layout layout;
  layout.labelsPath = options.labelsDataset;
  layout.opticalPath = options.readOptical ? options.opticalDataset : "";
  return std::make_unique<Hdf5VolumeReader>(path, layout);
}

std::unique_ptr<VolumeReader> openDream3dVolumeReader(const std::filesystem::path& path,
                                                      const VolumeReadOptions& options) {
  // FeatureIds lives at <container>/<attribute matrix>/FeatureIds; the image
  // geometry at <container>/_SIMPL_GEOMETRY.
  const std::filesystem::path arrayPath(options.dream3dFeatureIds);
  Hdf5Layout layout;
  layout.labelsPath = options.dream3dFeatureIds;
  layout.allowTrailingComponent = true;
  layout.dream3dGeometryGroup = arrayPath.parent_path().parent_path().string() + "/_SIMPL_GEOMETRY";
  return std::make_unique<Hdf5VolumeReader>(path, layout);
}

std::unique_ptr<VolumeWriter> openHdf5VolumeWriter(const std::filesystem::path& path,
                                                   const VolumeHeader& header,
                                                   const VolumeWriteOptions& options) {
  return std::make_unique<Hdf5VolumeWriter>(path, header, options);
}

}  // namespace grainmesh
