#pragma once
// Joining separately extracted pieces of one volume's surface.
#include <cstdint>
#include <unordered_map>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

// Builds one mesh from pieces whose vertices carry the midpoint surface's
// deterministic ids: a vertex id seen before is reused, a new one appended.
// Keeps its id map between calls, so joining n pieces costs O(total size).
class MeshMerger {
 public:
  // Merges into `mesh`, which must have one id per vertex (its ids are indexed
  // once here). Throws std::invalid_argument otherwise.
  explicit MeshMerger(SurfaceMesh& mesh);
  // The vertex with `id`: its index, appended at `position` when new.
  struct AddedVertex {
    int32_t index;
    bool inserted;  // new (else the id was seen before)
  };
  AddedVertex addVertex(uint64_t id, const Vec3& position);
  // Appends every triangle of `piece` (which needs vertexIds), in order.
  void append(const SurfaceMesh& piece);
  SurfaceMesh& mesh() { return mesh_; }

 private:
  SurfaceMesh& mesh_;
  std::unordered_map<uint64_t, int32_t> indexOfId_;
};

// One-off form: merging the layer ranges [a, b) and [b, c) of
// extractMidpointSurface this way gives exactly the mesh of [a, c).
void appendMeshMergingIds(SurfaceMesh& mesh, const SurfaceMesh& piece);

}  // namespace grainmesh
