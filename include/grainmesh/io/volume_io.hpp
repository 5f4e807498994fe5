#pragma once
// Streaming access to label volumes: every reader delivers one z slice at a
// time and every writer accepts one at a time, so converting or processing a
// stack never needs the dense volume in memory.
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh {

class VolumeReader {
 public:
  virtual ~VolumeReader() = default;
  virtual const VolumeHeader& header() const = 0;
  // Fills `labels` (nx*ny values, x fastest) with slice z. Unknown slices
  // read as kUnknownLabel. Slices may be read in any order.
  virtual void readLabels(int64_t z, std::span<int32_t> labels) = 0;
  // Fills `grey` with slice z of the optical guide; requires header().hasOptical.
  virtual void readOptical(int64_t z, std::span<float> grey) = 0;
  // Name for messages (file path or stack description).
  virtual std::string source() const = 0;
};

class VolumeWriter {
 public:
  virtual ~VolumeWriter() = default;  // an uncommitted writer removes its temporary file
  virtual void writeLabels(int64_t z, std::span<const int32_t> labels) = 0;
  virtual void writeOptical(int64_t z, std::span<const float> grey) = 0;
  // Finishes the file and renames it into place. Until then the final path
  // is untouched.
  virtual void commit() = 0;
};

enum class VolumeFormat { kAuto, kHdf5, kDream3d, kVdb, kTiffStack };

struct VolumeReadOptions {
  VolumeFormat format = VolumeFormat::kAuto;
  std::string labelsDataset = "/labels";  // HDF5
  std::string opticalDataset = "/optical";
  // DREAM.3D: path of the FeatureIds array, shape (z, y, x, 1).
  std::string dream3dFeatureIds = "/DataContainers/ImageDataContainer/CellData/FeatureIds";
  bool readOptical = true;  // ignore an optical dataset when false
};

struct VolumeWriteOptions {
  VolumeFormat format = VolumeFormat::kAuto;
  int compressionLevel = 1;  // HDF5 deflate level (1: nearly the size of 4 at half the time)
};

// Picks the reader from the file extension (.h5/.hdf5, .dream3d, .vdb).
std::unique_ptr<VolumeReader> openVolumeReader(const std::filesystem::path& path,
                                               const VolumeReadOptions& options = {});
std::unique_ptr<VolumeWriter> openVolumeWriter(const std::filesystem::path& path,
                                               const VolumeHeader& header,
                                               const VolumeWriteOptions& options = {});

VolumeFormat formatFromPath(const std::filesystem::path& path);

struct CopyStats {
  int64_t slices = 0;
  int64_t voxels = 0;
};
// Streams every slice of `reader` into `writer` (without committing).
CopyStats copyVolume(VolumeReader& reader, VolumeWriter& writer);

// Label statistics gathered by one streaming pass.
struct LabelSummary {
  int64_t distinctLabels = 0;  // labels >= 0
  int32_t minLabel = 0, maxLabel = 0;
  int64_t unknownVoxels = 0;
  int64_t voidVoxels = 0;
};
LabelSummary summarizeLabels(VolumeReader& reader);

}  // namespace grainmesh
