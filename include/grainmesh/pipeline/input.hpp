#pragma once
// Opens the run's input as the [input] section of the configuration says:
// HDF5, DREAM.3D, VDB or a TIFF slice stack, with an optional label mapped to void.
#include <memory>

#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/pipeline/config.hpp"

namespace grainmesh {

std::unique_ptr<VolumeReader> openInput(const Config& config);

// Wraps `inner` so that `backgroundLabel` reads as the void region (-1).
std::unique_ptr<VolumeReader> mapBackgroundToVoid(std::unique_ptr<VolumeReader> inner, int32_t backgroundLabel);

}  // namespace grainmesh
