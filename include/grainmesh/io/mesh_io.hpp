#pragma once
// Reads a boundary mesh in any of the formats grainmesh writes, by extension:
// what `verify` and `simplify` take, so a delivered surface.drc or
// surface.dream3d can be checked as it is.
#include <filesystem>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

// .ply (readPlyMesh), .drc (readDracoMesh; when STEM.drc is missing, its parts
// STEM.part-K-of-N.drc beside it, all together), .dream3d (the DREAM.3D
// triangle geometry). Throws InputError naming the file for a missing file or
// another extension, and whatever the format's reader throws.
SurfaceMesh readSurfaceMesh(const std::filesystem::path& path);

}  // namespace grainmesh
