#pragma once
// PNG previews of interpolated slices, for people to look at: side by side
// the lower known slice, the nearest-slice baseline, the result, the upper
// known slice, the ground truth (when given) and the grey image (when present).
// Labels are coloured by a hash, so neighbouring regions differ.
#include <array>
#include <cstdint>
#include <filesystem>

#include "grainmesh/io/volume_io.hpp"

namespace grainmesh {

struct PreviewOptions {
  int scale = 0;  // pixels per voxel; 0 = enough to make each panel at least 256 wide (max 8)
};

// RGB colour of a label (void black, unknown mid grey).
std::array<uint8_t, 3> labelColour(int32_t label);

// Writes the preview of slice `z`. `sparse` is the interpolation input (for
// the bracketing known slices), `result` the interpolated volume, `truth` may
// be null. Throws ConfigError for a slice outside the volume, ResourceError
// when the file cannot be written.
void writeInterpolationPreview(const std::filesystem::path& path, VolumeReader& sparse, VolumeReader& result,
                               VolumeReader* truth, int64_t z, const PreviewOptions& options = {});

}  // namespace grainmesh
