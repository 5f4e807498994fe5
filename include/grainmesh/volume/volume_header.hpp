#pragma once
// Geometry and metadata of a label volume, independent of its storage.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace grainmesh {

// Label values with a fixed meaning (docs/formats.md).
inline constexpr int32_t kVoidLabel = -1;     // outside the volume
inline constexpr int32_t kUnknownLabel = -2;  // unsegmented voxel of a sparse input

struct Dims {
  int64_t nx = 0, ny = 0, nz = 0;
  int64_t sliceVoxels() const { return nx * ny; }
  int64_t voxels() const { return nx * ny * nz; }
  bool operator==(const Dims&) const = default;
};

struct VolumeHeader {
  Dims dims;
  // World coordinates of voxel (x, y, z): origin + (x, y, z) * spacing, stored in
  // x, y, z order here (the HDF5 attributes are z, y, x).
  std::array<double, 3> spacing{1.0, 1.0, 1.0};
  std::array<double, 3> origin{0.0, 0.0, 0.0};
  // Segmented slices, ascending z indices. For a fully segmented volume this
  // lists every slice.
  std::vector<int32_t> knownSlices;
  bool hasOptical = false;

  bool isKnown(int64_t z) const;
  bool fullySegmented() const { return static_cast<int64_t>(knownSlices.size()) == dims.nz; }
};

}  // namespace grainmesh
