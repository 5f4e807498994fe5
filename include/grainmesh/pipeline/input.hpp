#pragma once
// Opens the run's input as the [input] section of the configuration says:
// HDF5, DREAM.3D, VDB or a TIFF slice stack, with an optional label mapped to void.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/pipeline/config.hpp"

namespace grainmesh {

std::unique_ptr<VolumeReader> openInput(const Config& config);

// The files openInput reads: the volume file, or the label and grey slice
// files of a TIFF stack. Throws what openInput would for a missing input.
std::vector<std::filesystem::path> inputFiles(const Config& config);

// A digest of inputFiles' paths, sizes and modification times (nanoseconds):
// a resumed run compares it with the work folder's to notice an input that
// was edited or replaced since, which would otherwise mix the old input's
// finished units into the new run. A file it cannot stat counts as "unreadable".
std::string inputIdentity(const Config& config);
// The same of files already listed by inputFiles.
std::string inputIdentity(const std::vector<std::filesystem::path>& files);

// Wraps `inner` so that `backgroundLabel` reads as the void region (-1).
std::unique_ptr<VolumeReader> mapBackgroundToVoid(std::unique_ptr<VolumeReader> inner, int32_t backgroundLabel);

}  // namespace grainmesh
