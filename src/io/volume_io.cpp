#include "grainmesh/io/volume_io.hpp"

#include <algorithm>
#include <unordered_set>

#include "grainmesh/errors.hpp"
#include "io/hdf5_volume.hpp"
#include "io/validate.hpp"
#include "io/vdb_volume.hpp"

namespace grainmesh {

bool VolumeHeader::isKnown(int64_t z) const {
  return std::binary_search(knownSlices.begin(), knownSlices.end(), static_cast<int32_t>(z));
}

VolumeFormat formatFromPath(const std::filesystem::path& path) {
  const std::string ext = detail::lowercaseExtension(path);
  if (ext == ".h5" || ext == ".hdf5" || ext == ".hdf") return VolumeFormat::kHdf5;
  if (ext == ".dream3d") return VolumeFormat::kDream3d;
  if (ext == ".vdb") return VolumeFormat::kVdb;
  if (ext == ".tif" || ext == ".tiff") return VolumeFormat::kTiffStack;
  return VolumeFormat::kAuto;
}

std::unique_ptr<VolumeReader> openVolumeReader(const std::filesystem::path& path,
                                               const VolumeReadOptions& options) {
  VolumeFormat format = options.format == VolumeFormat::kAuto ? formatFromPath(path) : options.format;
  switch (format) {
    case VolumeFormat::kHdf5:
      return openHdf5VolumeReader(path, options);
    case VolumeFormat::kDream3d:
      return openDream3dVolumeReader(path, options);
    case VolumeFormat::kVdb:
      return openVdbVolumeReader(path, options);
    case VolumeFormat::kTiffStack:
      throw ConfigError(path.string() + ": a TIFF stack is read from a folder or list of slices " +
                        "(see [input] in docs/configuration.md), not from one file");
    case VolumeFormat::kAuto:
      break;
  }
  throw ConfigError(path.string() + ": unknown volume format (expected .h5, .hdf5, .dream3d or .vdb)");
}

std::unique_ptr<VolumeWriter> openVolumeWriter(const std::filesystem::path& path,
                                               const VolumeHeader& header,
                                               const VolumeWriteOptions& options) {
  VolumeFormat format = options.format == VolumeFormat::kAuto ? formatFromPath(path) : options.format;
  switch (format) {
    case VolumeFormat::kHdf5:
      return openHdf5VolumeWriter(path, header, options);
    case VolumeFormat::kVdb:
      return openVdbVolumeWriter(path, header, options);
    default:
      break;
  }
  throw ConfigError(path.string() + ": cannot write this format (expected .h5, .hdf5 or .vdb)");
}

CopyStats copyVolume(VolumeReader& reader, VolumeWriter& writer) {
  const VolumeHeader& header = reader.header();
  std::vector<int32_t> labels(header.dims.sliceVoxels());
  std::vector<float> grey(header.hasOptical ? header.dims.sliceVoxels() : 0);
  CopyStats stats;
  for (int64_t z = 0; z < header.dims.nz; ++z) {
    reader.readLabels(z, labels);
    writer.writeLabels(z, labels);
    if (header.hasOptical) {
      reader.readOptical(z, grey);
      writer.writeOptical(z, grey);
    }
    ++stats.slices;
    stats.voxels += header.dims.sliceVoxels();
  }
  return stats;
}

LabelSummary summarizeLabels(VolumeReader& reader) {
  const VolumeHeader& header = reader.header();
  std::vector<int32_t> labels(header.dims.sliceVoxels());
  std::unordered_set<int32_t> distinct;
  LabelSummary summary;
  bool any = false;
  for (int64_t z = 0; z < header.dims.nz; ++z) {
    reader.readLabels(z, labels);
    for (int32_t label : labels) {
      if (label == kUnknownLabel) {
        ++summary.unknownVoxels;
      } else if (label == kVoidLabel) {
        ++summary.voidVoxels;
      } else {
        distinct.insert(label);
        summary.minLabel = any ? std::min(summary.minLabel, label) : label;
        summary.maxLabel = any ? std::max(summary.maxLabel, label) : label;
        any = true;
      }
    }
  }
  summary.distinctLabels = static_cast<int64_t>(distinct.size());
  return summary;
}

}  // namespace grainmesh
