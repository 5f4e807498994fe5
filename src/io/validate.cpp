#include "io/validate.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "grainmesh/errors.hpp"

namespace grainmesh::detail {

std::string lowercaseExtension(const std::filesystem::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

void normalizeKnownSlices(const std::string& source, int64_t nz, std::vector<int32_t>& knownSlices) {
  std::sort(knownSlices.begin(), knownSlices.end());
  for (size_t i = 0; i < knownSlices.size(); ++i) {
    if (knownSlices[i] < 0 || knownSlices[i] >= nz) {
      throw InputError(fmt::format("{}: known slice {} is outside the volume (expected 0..{})", source,
                                   knownSlices[i], nz - 1));
    }
    if (i > 0 && knownSlices[i] == knownSlices[i - 1]) {
      throw InputError(fmt::format("{}: known slice {} is listed twice", source, knownSlices[i]));
    }
  }
}

void validateGeometry(const std::string& source, const VolumeHeader& header) {
  if (header.dims.nx <= 0 || header.dims.ny <= 0 || header.dims.nz <= 0) {
    throw InputError(fmt::format("{}: empty volume ({}x{}x{}); expected at least one voxel", source,
                                 header.dims.nx, header.dims.ny, header.dims.nz));
  }
  static const char* axis = "xyz";
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(header.spacing[i]) || header.spacing[i] <= 0) {
      throw InputError(fmt::format("{}: spacing along {} is {}; expected a positive number", source,
                                   axis[i], header.spacing[i]));
    }
    if (!std::isfinite(header.origin[i])) {
      throw InputError(fmt::format("{}: origin along {} is {}; expected a finite number", source,
                                   axis[i], header.origin[i]));
    }
  }
}

void validateLabelSlice(const std::string& source, const VolumeHeader& header, int64_t z,
                        std::span<const int32_t> labels) {
  const bool known = header.isKnown(z);
  const int64_t nx = header.dims.nx;
  for (size_t i = 0; i < labels.size(); ++i) {
    const int32_t label = labels[i];
    const bool bad = known ? label < kVoidLabel : label != kUnknownLabel;
    if (!bad) continue;
    const int64_t x = static_cast<int64_t>(i) % nx, y = static_cast<int64_t>(i) / nx;
    if (known && label == kUnknownLabel) {
      throw InputError(fmt::format(
          "{}: slice {} is listed as segmented but voxel (x={}, y={}) is -2 (unknown)", source, z, x, y));
    }
    if (known) {
      throw InputError(fmt::format(
          "{}: label {} at voxel (x={}, y={}, z={}); expected -1 (void), -2 (unknown) or a region id >= 0",
          source, label, x, y, z));
    }
    throw InputError(fmt::format(
        "{}: slice {} is not a known slice but voxel (x={}, y={}) holds label {}; expected -2 (unknown)",
        source, z, x, y, label));
  }
}

void validateGreySlice(const std::string& source, int64_t z, std::span<const float> grey, int64_t nx) {
  for (size_t i = 0; i < grey.size(); ++i) {
    const float value = grey[i];
    if (std::isfinite(value) && value >= 0.0f && value <= 1.0f) continue;
    const int64_t x = static_cast<int64_t>(i) % nx, y = static_cast<int64_t>(i) / nx;
    throw InputError(fmt::format("{}: grey value {} at voxel (x={}, y={}, z={}); expected a number in [0, 1]",
                                 source, value, x, y, z));
  }
}

SliceKind classifySlice(const std::string& source, int64_t z, std::span<const int32_t> labels, int64_t nx) {
  const auto unknown = std::count(labels.begin(), labels.end(), kUnknownLabel);
  if (unknown == 0) return SliceKind::kKnown;
  if (unknown == static_cast<std::ptrdiff_t>(labels.size())) return SliceKind::kUnknown;
  const auto first = std::find(labels.begin(), labels.end(), kUnknownLabel) - labels.begin();
  throw InputError(fmt::format(
      "{}: slice {} is partly segmented (voxel x={}, y={} is -2 among {} labelled voxels); "
      "a slice is either fully segmented or all -2",
      source, z, first % nx, first / nx, static_cast<int64_t>(labels.size()) - unknown));
}

void checkMeshWritable(const SurfaceMesh& mesh, const std::string& what, const MeshWriteChecks& checks) {
  if (mesh.triangleLabels.size() != mesh.triangles.size()) {
    throw Error(fmt::format("{}: {} triangles but {} label pairs", what, mesh.triangles.size(),
                            mesh.triangleLabels.size()));
  }
  if (mesh.vertices.size() > static_cast<size_t>(std::numeric_limits<int32_t>::max()) ||
      mesh.triangles.size() > static_cast<size_t>(std::numeric_limits<int32_t>::max() / 3)) {
    throw Error(fmt::format("{}: {} vertices / {} triangles exceed the int32 range", what, mesh.vertices.size(),
                            mesh.triangles.size()));
  }
  if (checks.finiteVertices) {
    for (size_t v = 0; v < mesh.vertices.size(); ++v) {
      for (double c : mesh.vertices[v]) {
        if (!std::isfinite(c)) throw Error(fmt::format("{}: vertex {} has a non-finite coordinate", what, v));
      }
    }
  }
  const auto vertexCount = static_cast<int64_t>(mesh.vertices.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int32_t v : mesh.triangles[t]) {
      if (v < 0 || v >= vertexCount) {
        throw Error(fmt::format("{}: triangle {} has vertex index {} outside [0, {})", what, t, v, vertexCount));
      }
    }
    const auto& labels = mesh.triangleLabels[t];
    if (!(labels[0] < labels[1]) || labels[0] < kVoidLabel) {
      throw Error(fmt::format("{}: triangle {} has labels ({}, {}), expected -1 <= label0 < label1", what, t,
                              labels[0], labels[1]));
    }
  }
}

}  // namespace grainmesh::detail
