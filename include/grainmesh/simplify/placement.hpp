#pragma once
// Where a collapsed edge's vertex goes (paper section 5.1): the point
// minimising the summed squared distances to the planes of the triangles
// around both ends (the quadric of Garland & Heckbert, built from scratch for
// every collapse, never accumulated), or one of the ends, by the kinds of the
// edge and its ends.
#include <array>
#include <cstdint>

#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/simplify/topology_test.hpp"

namespace grainmesh {

// Sum over planes n.x = d (unit n) of (n.x - d)^2 = x'Ax - 2b'x + c.
struct PlaneQuadric {
  std::array<double, 6> a{};  // xx, xy, xz, yy, yz, zz
  Vec3 b{};
  double c = 0;
  int planes = 0;

  void addPlane(const Vec3& unitNormal, double offset);
  // The plane of a triangle; skipped (false) when it has no normal.
  bool addTriangle(const Vec3& p0, const Vec3& p1, const Vec3& p2);
  double evaluate(const Vec3& x) const;
};

// The minimiser nearest to `reference`: along eigen-directions of A whose
// eigenvalue is below relativeThreshold times the largest the quadric is
// (nearly) flat, and the point stays at the reference. A flat neighbourhood
// so keeps the reference's projection on the plane, a crease the projection
// on the crease line, a corner the corner. No planes: the reference.
Vec3 minimizeQuadric(const PlaneQuadric& quadric, const Vec3& reference, double relativeThreshold = 1e-3);

enum class Placement : uint8_t {
  kNever,       // the edge may not collapse
  kOptimal,     // quadric point (both ends free to move)
  kKeepFirst,   // the merged vertex stays where the first end is
  kKeepSecond,
};

// The paper's rule: a manifold edge with both ends manifold -> quadric; one
// end non-manifold -> that end; both ends non-manifold -> never. A curve edge
// (non-manifold) with both ends on the curve -> quadric; one end fixed (a
// boundary vertex) -> that end; both fixed -> never. Fixed vertices (boundary
// vertices, locked ones) never move.
Placement collapsePlacement(EdgeKind edge, VertexKind first, VertexKind second);

}  // namespace grainmesh
