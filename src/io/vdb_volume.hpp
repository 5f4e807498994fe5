#pragma once
// .vdb label volumes through LabelVolume (which alone includes OpenVDB).
#include <filesystem>
#include <memory>

#include "grainmesh/io/volume_io.hpp"

namespace grainmesh {

std::unique_ptr<VolumeReader> openVdbVolumeReader(const std::filesystem::path& path,
                                                  const VolumeReadOptions& options);
std::unique_ptr<VolumeWriter> openVdbVolumeWriter(const std::filesystem::path& path,
                                                  const VolumeHeader& header,
                                                  const VolumeWriteOptions& options);

}  // namespace grainmesh
