#include "grainmesh/mesh/mesh_merge.hpp"

#include <stdexcept>
#include <vector>

namespace grainmesh {

MeshMerger::MeshMerger(SurfaceMesh& mesh) : mesh_(mesh) {
  if (mesh.vertexIds.size() != mesh.vertices.size()) {
    throw std::invalid_argument("MeshMerger: the mesh needs one id per vertex");
  }
  indexOfId_.reserve(mesh.vertexIds.size());
  for (size_t v = 0; v < mesh.vertexIds.size(); ++v) indexOfId_.emplace(mesh.vertexIds[v], static_cast<int32_t>(v));
}

MeshMerger::AddedVertex MeshMerger::addVertex(uint64_t id, const Vec3& position) {
  auto [it, isNew] = indexOfId_.try_emplace(id, static_cast<int32_t>(mesh_.vertices.size()));
  if (isNew) {
    mesh_.vertices.push_back(position);
    mesh_.vertexIds.push_back(id);
  }
  return {it->second, isNew};
}

void MeshMerger::append(const SurfaceMesh& piece) {
  if (piece.vertexIds.size() != piece.vertices.size()) {
    throw std::invalid_argument("appendMeshMergingIds: both meshes need one id per vertex");
  }
  std::vector<int32_t> remap(piece.vertices.size());
  for (size_t v = 0; v < piece.vertices.size(); ++v) remap[v] = addVertex(piece.vertexIds[v], piece.vertices[v]).index;
  for (const auto& triangle : piece.triangles) {
    mesh_.triangles.push_back({remap[triangle[0]], remap[triangle[1]], remap[triangle[2]]});
  }
  mesh_.triangleLabels.insert(mesh_.triangleLabels.end(), piece.triangleLabels.begin(), piece.triangleLabels.end());
}

void appendMeshMergingIds(SurfaceMesh& mesh, const SurfaceMesh& piece) {
  if (mesh.vertexIds.size() != mesh.vertices.size()) {
    throw std::invalid_argument("appendMeshMergingIds: both meshes need one id per vertex");
  }
  MeshMerger(mesh).append(piece);
}

}  // namespace grainmesh
