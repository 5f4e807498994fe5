#pragma once
// The facet table written beside an extracted mesh: one CSV row per facet,
// `facet,label0,label1,triangles,min_x,min_y,min_z,max_x,max_y,max_z`
// (facet ids as in analyzeTopology, bounding box in world coordinates).
#include <filesystem>

#include "grainmesh/mesh/topology.hpp"

namespace grainmesh {

// MESH.ply -> MESH.facets.csv (same folder).
std::filesystem::path defaultFacetTablePath(const std::filesystem::path& meshPath);

// Writes atomically; ResourceError when the file cannot be written.
void writeFacetTable(const std::filesystem::path& path, const MeshTopology& topology);

}  // namespace grainmesh
