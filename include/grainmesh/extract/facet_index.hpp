#pragma once
// The facet index of the out-of-core pipeline (paper section 5): one
// streaming pass over a label volume that finds every pair of touching
// regions (two labels in one domain cube, the void padding included), with
// the extent of the cubes where they touch and how many there are. It tells
// the per-facet stage which cube layers each facet needs and when, walking up
// the volume, a facet is complete.
#include <array>
#include <cstdint>
#include <vector>

#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/util/progress.hpp"

namespace grainmesh {

struct FacetIndexEntry {
  std::array<int32_t, 2> labels{};  // label0 < label1 (void = -1)
  int64_t cubes = 0;                // domain cubes holding both labels
  // Min corners (voxel index, -1..n-1 per axis) of those cubes: inclusive box.
  // Cube z = c lies in extraction layer c + 1 (midpoint_surface.hpp).
  std::array<int64_t, 3> cubeMin{}, cubeMax{};
  int64_t firstLayer() const { return cubeMin[2] + 1; }
  int64_t lastLayer() const { return cubeMax[2] + 1; }
};

struct FacetIndexOptions {
  int64_t slicesPerRead = 16;  // slices read per parallel batch
};

struct FacetIndex {
  std::vector<FacetIndexEntry> entries;  // sorted by label pair; position = facet id
  int64_t mixedCubes = 0;                // cubes with more than one label
  double seconds = 0;
  // Facet id of a label pair, -1 when the pair does not touch.
  int64_t find(int32_t label0, int32_t label1) const;
};

// Throws InputError for labels below -1 (interpolate first).
FacetIndex buildFacetIndex(VolumeReader& volume, const FacetIndexOptions& options = {},
                           ProgressSink& progress = nullProgress());

}  // namespace grainmesh
