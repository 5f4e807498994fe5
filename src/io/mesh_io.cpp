#include "grainmesh/io/mesh_io.hpp"

#include <algorithm>
#include <cctype>
#include <string>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/draco_mesh.hpp"
#include "grainmesh/io/dream3d_mesh.hpp"
#include "grainmesh/io/ply_mesh.hpp"

namespace grainmesh {
namespace {

std::string lowerExtension(const std::filesystem::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

// The parts of STEM.drc beside it, in name order (the reader takes any order).
std::vector<std::filesystem::path> dracoPartsBeside(const std::filesystem::path& path) {
  std::vector<std::filesystem::path> parts;
  std::error_code error;
  const std::filesystem::path folder = path.parent_path().empty() ? "." : path.parent_path();
  for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
    const std::filesystem::path candidate = path.parent_path() / entry.path().filename();
    if (isDracoPartPath(path, candidate)) parts.push_back(candidate);
  }
  std::sort(parts.begin(), parts.end());
  return parts;
}

}  // namespace

SurfaceMesh readSurfaceMesh(const std::filesystem::path& path) {
  const std::string extension = lowerExtension(path);
  if (extension == ".ply") return readPlyMesh(path);
  if (extension == ".dream3d") return readDream3dSurfaceMesh(path);
  if (extension == ".drc") {
    std::error_code error;
    if (std::filesystem::exists(path, error)) return readDracoMesh(path);
    const std::vector<std::filesystem::path> parts = dracoPartsBeside(path);
    if (parts.empty()) {
      throw InputError(path.string() + ": no such file (nor parts " + path.stem().string() + ".part-K-of-N.drc)");
    }
    return readDracoMeshParts(parts);
  }
  throw InputError(path.string() + ": unknown mesh format '" + extension +
                   "' (expected .ply, .drc or .dream3d)");
}

}  // namespace grainmesh
