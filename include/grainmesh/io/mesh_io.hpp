#pragma once
// Reads and writes a boundary mesh in any of the formats grainmesh writes, by
// extension: what `verify`, `simplify`, `extract` and `glue` take, so a
// delivered surface.drc or surface.dream3d can be checked as it is.
#include <filesystem>
#include <string>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

// .ply (readPlyMesh), .drc (readDracoMesh; when STEM.drc is missing, its parts
// STEM.part-K-of-N.drc beside it, all together), .dream3d (the DREAM.3D
// triangle geometry). Throws InputError naming the file for a missing file or
// another extension, and whatever the format's reader throws.
SurfaceMesh readSurfaceMesh(const std::filesystem::path& path);

// Throws ConfigError unless `path` ends in .ply, .drc or .dream3d (any case);
// `what` names the option for the message.
void checkSurfaceMeshExtension(const std::filesystem::path& path, const std::string& what);

struct SurfaceMeshWriteOptions {
  bool ascii = false;       // PLY only
  bool floatPly = false;    // PLY only: float instead of double coordinates
};

// Writes `mesh` atomically in the format its extension names: binary PLY
// (double coordinates unless floatPly), unquantised Draco (float32, exact
// for grainmesh's float32 positions) or DREAM.3D with its XDMF sidecar.
void writeSurfaceMesh(const std::filesystem::path& path, const SurfaceMesh& mesh,
                      const SurfaceMeshWriteOptions& options = {});

}  // namespace grainmesh
