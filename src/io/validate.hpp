#pragma once
// Checks every reader applies, so bad input fails with one message naming the
// source, the slice and the offending value.
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh::detail {

// A path's extension in lower case (".PLY" -> ".ply"): how readers pick a format.
std::string lowercaseExtension(const std::filesystem::path& path);

// Sorts the known slice list and rejects duplicates or indices outside [0, nz).
void normalizeKnownSlices(const std::string& source, int64_t nz, std::vector<int32_t>& knownSlices);

// Spacing must be finite and positive, origin finite, dims positive.
void validateGeometry(const std::string& source, const VolumeHeader& header);

// Slice z of a volume of `header`: a known slice holds labels >= -1 only
// (-1 is void); an unknown slice is all kUnknownLabel.
void validateLabelSlice(const std::string& source, const VolumeHeader& header, int64_t z,
                        std::span<const int32_t> labels);

// Grey values must be finite and in [0, 1].
void validateGreySlice(const std::string& source, int64_t z, std::span<const float> grey, int64_t nx);

// How a slice without a known-slice list is classified: all unknown, all
// known, or mixed (an error).
enum class SliceKind { kKnown, kUnknown };
SliceKind classifySlice(const std::string& source, int64_t z, std::span<const int32_t> labels, int64_t nx);

struct MeshWriteChecks {
  bool finiteVertices = false;  // also reject non-finite coordinates
};

// What every mesh writer needs before it writes anything: one label pair per
// triangle, vertex indices in range and within int32, label0 < label1 with
// label0 >= -1. Throws Error("<what>: ...").
void checkMeshWritable(const SurfaceMesh& mesh, const std::string& what, const MeshWriteChecks& checks = {});

}  // namespace grainmesh::detail
