#pragma once
// Confinement of a facet simplified alone (the per-facet stage of the
// out-of-core pipeline, paper section 5): a triangle of facet a|b may only
// lie in domain tetrahedra whose labels are all a or b. Two facets confined so
// can meet only on domain elements carrying a single label, which the
// interior-element test already forbids, so facets simplified independently
// never cross even though neither sees the other. (Simplifying the glued
// surface needs no confinement: there the self-intersection test sees all.)
#include <array>
#include <cstdint>

#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/simplify/collision.hpp"

namespace grainmesh {

// True when the closed triangle (a, b, c) meets a closed domain tetrahedron
// with a label other than allowed[0] and allowed[1], or reaches beyond the
// loaded part of the domain. Exact (mesh/predicates.hpp) after a bounding-box
// filter.
bool triangleMeetsForeignTetrahedron(const DomainLabels& domain, const Vec3& a, const Vec3& b, const Vec3& c,
                                     const std::array<int32_t, 2>& allowed);

// True when the point p lies in a closed domain tetrahedron with a label
// other than allowed[0] and allowed[1], or beyond the loaded domain. Every
// triangle with such a corner meets that tetrahedron wherever its other
// corners go, so the confinement refuses any change to it: the simplifier
// locks these triangles up front instead of trying (exact).
bool pointInForeignTetrahedron(const DomainLabels& domain, const Vec3& p, const std::array<int32_t, 2>& allowed);

}  // namespace grainmesh
