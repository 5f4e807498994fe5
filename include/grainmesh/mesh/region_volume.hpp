#pragma once
// Volumes enclosed by a multi-region surface, per region.
#include <cstdint>
#include <map>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

// Signed volume of each region's shell, oriented outward from the region (a
// triangle counts + for label0, - for label1, by the divergence theorem). For
// a correctly wound closed surface every region >= 0 gets a positive volume
// (in world units); the void (-1) gets minus the volume of everything else.
std::map<int32_t, double> regionVolumes(const SurfaceMesh& mesh);

}  // namespace grainmesh
