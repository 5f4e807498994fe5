#include "grainmesh/io/mesh_io.hpp"

#include <fmt/format.h>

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

void checkSurfaceMeshExtension(const std::filesystem::path& path, const std::string& what) {
  const std::string extension = detail::lowercaseExtension(path);
  if (extension == ".ply" || extension == ".drc" || extension == ".dream3d") return;
  throw ConfigError(fmt::format("{} {}: unknown mesh format '{}' (expected .ply, .drc or .dream3d)", what,
                                path.string(), extension));
}

void writeSurfaceMesh(const std::filesystem::path& path, const SurfaceMesh& mesh,
                      const SurfaceMeshWriteOptions& options) {
  checkSurfaceMeshExtension(path, "output");
  const std::string extension = detail::lowercaseExtension(path);
  if (extension == ".ply") {
    writePlyMesh(path, mesh,
                 {.encoding = options.ascii ? PlyEncoding::kAscii : PlyEncoding::kBinaryLittleEndian,
                  .precision = options.floatPly ? PlyVertexPrecision::kFloat : PlyVertexPrecision::kDouble});
  } else if (extension == ".drc") {
    writeDracoMesh(path, mesh, {.positionQuantizationBits = 0});
  } else {
    writeDream3dSurfaceMesh(path, mesh, Dream3dMeshWriteOptions{});
  }
}

}  // namespace grainmesh
