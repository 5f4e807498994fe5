#pragma once
// Joining separately extracted pieces of one volume's surface.
#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

// Appends `piece` to `mesh`: vertices whose id already occurs in `mesh` are
// reused, new ones appended in `piece`'s order, triangles appended in order.
// Both meshes need vertexIds (throws std::invalid_argument otherwise). Merging
// the layer ranges [a, b) and [b, c) of extractMidpointSurface this way gives
// exactly the mesh of [a, c).
void appendMeshMergingIds(SurfaceMesh& mesh, const SurfaceMesh& piece);

}  // namespace grainmesh
