#include "grainmesh/mesh/mesh_merge.hpp"

#include <stdexcept>
#include <unordered_map>

namespace grainmesh {

void appendMeshMergingIds(SurfaceMesh& mesh, const SurfaceMesh& piece) {
  if (mesh.vertexIds.size() != mesh.vertices.size() || piece.vertexIds.size() != piece.vertices.size()) {
    throw std::invalid_argument("appendMeshMergingIds: both meshes need one id per vertex");
  }
  std::unordered_map<uint64_t, int32_t> indexOfId;
  indexOfId.reserve(mesh.vertexIds.size());
  for (size_t v = 0; v < mesh.vertexIds.size(); ++v) indexOfId.emplace(mesh.vertexIds[v], static_cast<int32_t>(v));
  std::vector<int32_t> remap(piece.vertices.size());
  for (size_t v = 0; v < piece.vertices.size(); ++v) {
    auto [it, inserted] = indexOfId.emplace(piece.vertexIds[v], static_cast<int32_t>(mesh.vertices.size()));
    if (inserted) {
      mesh.vertices.push_back(piece.vertices[v]);
      mesh.vertexIds.push_back(piece.vertexIds[v]);
    }
    remap[v] = it->second;
  }
  for (const auto& triangle : piece.triangles) mesh.triangles.push_back({remap[triangle[0]], remap[triangle[1]], remap[triangle[2]]});
  mesh.triangleLabels.insert(mesh.triangleLabels.end(), piece.triangleLabels.begin(), piece.triangleLabels.end());
}

}  // namespace grainmesh
