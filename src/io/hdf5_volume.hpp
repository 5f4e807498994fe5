#pragma once
// HDF5 label volumes per docs/formats.md, and DREAM.3D's FeatureIds arrays.
#include <filesystem>
#include <memory>

#include "grainmesh/io/volume_io.hpp"

namespace grainmesh {

std::unique_ptr<VolumeReader> openHdf5VolumeReader(const std::filesystem::path& path,
                                                   const VolumeReadOptions& options);
std::unique_ptr<VolumeReader> openDream3dVolumeReader(const std::filesystem::path& path,
                                                      const VolumeReadOptions& options);
std::unique_ptr<VolumeWriter> openHdf5VolumeWriter(const std::filesystem::path& path,
                                                   const VolumeHeader& header,
                                                   const VolumeWriteOptions& options);

}  // namespace grainmesh
