#pragma once
// The in-memory label volume: a sparse OpenVDB Int32Grid (uniform regions
// collapse into tiles) with the spacing in its transform, the known-slice mask
// as metadata, and an optional FloatGrid of grey values. OpenVDB stays behind
// this pimpl so only one translation unit pays for its headers.
#include <filesystem>
#include <memory>
#include <span>

#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh {

class VolumeReader;
class VolumeWriter;

// An axis-aligned box of voxels, min inclusive, max exclusive.
struct VoxelBox {
  int64_t x0 = 0, y0 = 0, z0 = 0;
  int64_t x1 = 0, y1 = 0, z1 = 0;
  int64_t voxels() const { return (x1 - x0) * (y1 - y0) * (z1 - z0); }
};

struct LabelVolumeStats {
  int64_t leafNodes = 0;    // 8^3 blocks stored voxel by voxel
  int64_t tiles = 0;        // uniform blocks stored as one value
  int64_t memoryBytes = 0;  // labels and grey grids together
};

class LabelVolume {
 public:
  // A volume of `header.dims` with every voxel unknown (kUnknownLabel).
  explicit LabelVolume(const VolumeHeader& header);
  ~LabelVolume();
  LabelVolume(LabelVolume&&) noexcept;
  LabelVolume& operator=(LabelVolume&&) noexcept;

  const VolumeHeader& header() const;

  void setLabelSlice(int64_t z, std::span<const int32_t> labels);
  void labelSlice(int64_t z, std::span<int32_t> labels) const;
  void setOpticalSlice(int64_t z, std::span<const float> grey);
  void opticalSlice(int64_t z, std::span<float> grey) const;

  // Label at a voxel; kVoidLabel outside the volume.
  int32_t label(int64_t x, int64_t y, int64_t z) const;
  // Dense copy of `box` (x fastest); voxels outside the volume read kVoidLabel.
  void copyLabels(const VoxelBox& box, std::span<int32_t> out) const;

  // Collapses uniform 8^3 leaves into tiles (lossless).
  void prune();
  LabelVolumeStats stats() const;

  static LabelVolume fromReader(VolumeReader& reader);
  void writeTo(VolumeWriter& writer) const;

  // Blosc-compressed .vdb with grids "labels" and (optionally) "optical".
  void saveVdb(const std::filesystem::path& path) const;
  static LabelVolume loadVdb(const std::filesystem::path& path);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  explicit LabelVolume(std::unique_ptr<Impl> impl);
};

}  // namespace grainmesh
