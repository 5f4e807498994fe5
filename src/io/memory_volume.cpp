#include "grainmesh/io/memory_volume.hpp"

#include <algorithm>

#include "grainmesh/errors.hpp"

namespace grainmesh {

MemoryVolume::MemoryVolume(VolumeHeader header)
    : header_(std::move(header)),
      labels_(static_cast<size_t>(header_.dims.voxels()), kUnknownLabel),
      optical_(header_.hasOptical ? static_cast<size_t>(header_.dims.voxels()) : 0, 0.0f) {}

MemoryVolume MemoryVolume::readAll(VolumeReader& reader) {
  MemoryVolume volume(reader.header());
  copyVolume(reader, volume);
  return volume;
}

void MemoryVolume::readLabels(int64_t z, std::span<int32_t> labels) {
  const int64_t n = header_.dims.sliceVoxels();
  if (z < 0 || z >= header_.dims.nz || static_cast<int64_t>(labels.size()) != n) throw Error("memory volume: bad slice");
  std::copy_n(labels_.begin() + z * n, n, labels.begin());
}

void MemoryVolume::readOptical(int64_t z, std::span<float> grey) {
  const int64_t n = header_.dims.sliceVoxels();
  if (!header_.hasOptical || z < 0 || z >= header_.dims.nz || static_cast<int64_t>(grey.size()) != n) {
    throw Error("memory volume: bad optical slice");
  }
  std::copy_n(optical_.begin() + z * n, n, grey.begin());
}

void MemoryVolume::writeLabels(int64_t z, std::span<const int32_t> labels) {
  const int64_t n = header_.dims.sliceVoxels();
  if (z < 0 || z >= header_.dims.nz || static_cast<int64_t>(labels.size()) != n) throw Error("memory volume: bad slice");
  std::copy(labels.begin(), labels.end(), labels_.begin() + z * n);
}

void MemoryVolume::writeOptical(int64_t z, std::span<const float> grey) {
  const int64_t n = header_.dims.sliceVoxels();
  if (!header_.hasOptical || z < 0 || z >= header_.dims.nz || static_cast<int64_t>(grey.size()) != n) {
    throw Error("memory volume: bad optical slice");
  }
  std::copy(grey.begin(), grey.end(), optical_.begin() + z * n);
}

}  // namespace grainmesh
