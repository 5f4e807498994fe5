#include "grainmesh/io/mesh_io.hpp"

#include <string>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/draco_mesh.hpp"
#include "grainmesh/io/dream3d_mesh.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "io/validate.hpp"

namespace grainmesh {

SurfaceMesh readSurfaceMesh(const std::filesystem::path& path) {
  const std::string extension = detail::lowercaseExtension(path);
  if (extension == ".ply") return readPlyMesh(path);
  if (extension == ".dream3d") return readDream3dSurfaceMesh(path);
  if (extension == ".drc") {
    std::error_code error;
    if (std::filesystem::exists(path, error)) return readDracoMesh(path);
    const std::vector<std::filesystem::path> parts = existingDracoParts(path);
    if (parts.empty()) {
      throw InputError(path.string() + ": no such file (nor parts " + path.stem().string() + ".part-K-of-N.drc)");
    }
    return readDracoMeshParts(parts);
  }
  throw InputError(path.string() + ": unknown mesh format '" + extension +
                   "' (expected .ply, .drc or .dream3d)");
}

}  // namespace grainmesh
