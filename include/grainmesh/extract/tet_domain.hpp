#pragma once
// The tetrahedral domain of marching tetrahedra (paper section 3, after
// Nielson & Franke): domain vertices are voxel centres; each cube of eight
// neighbouring voxel centres is split into five tetrahedra, the split
// alternating with the cube's parity so the face diagonals of neighbouring
// cubes match (every diagonal joins two voxels with x+y+z even). The volume is
// padded with one layer of void (-1) on every side, so cubes range over min
// corners -1..n-1 on each axis.
//
// Every surface vertex of the midpoint surface is the midpoint of a domain
// edge, the centroid of a domain face or the centroid of a domain tetrahedron.
// All of these lie on the lattice of 1/12 voxel (1/2, 1/3 and 1/4 all divide
// it), and no two domain elements share a midpoint/centroid, so the lattice
// point names the generating element: it is the vertex id that lets pieces of
// a volume be meshed separately and still agree.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "grainmesh/mesh/position_grid.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh {

using VoxelIndex = std::array<int64_t, 3>;    // x, y, z (may be -1 or n: the void padding)
using LatticePoint = std::array<int64_t, 3>;  // 12 * voxel coordinates

inline constexpr int64_t kLatticeScale = 12;

// Corner c of a cube sits at offset (c & 1, (c >> 1) & 1, (c >> 2) & 1) from
// the cube's min corner.
inline std::array<int, 3> cubeCornerOffset(int corner) { return {corner & 1, (corner >> 1) & 1, (corner >> 2) & 1}; }

// Parity of the cube with min corner voxel (x, y, z): (x + y + z) mod 2.
inline int cubeParity(int64_t x, int64_t y, int64_t z) { return static_cast<int>((x + y + z) & 1); }

// The five tetrahedra of a cube of `parity`, as cube corner indices; entry 0
// is the central tetrahedron (the four corners whose global x+y+z is even),
// entries 1..4 the corner tetrahedra. Each is positively oriented:
// det(p1 - p0, p2 - p0, p3 - p0) > 0.
const std::array<std::array<int, 4>, 5>& cubeTetrahedra(int parity);

enum class SurfaceVertexKind { kEdgeMidpoint, kFaceCentroid, kTetCentroid };

// Which kind of domain element has its midpoint/centroid at `point`, read
// from the point's residues mod 12 (for a point known to be a surface vertex;
// generatingVoxels validates). Throws std::invalid_argument when the residues
// fit no kind.
SurfaceVertexKind surfaceVertexKind(const LatticePoint& point);

// The two, three or four voxels of the domain edge, face or tetrahedron whose
// midpoint/centroid is `point`, in ascending (z, y, x) order; throws
// std::invalid_argument when there is none.
std::vector<VoxelIndex> generatingVoxels(const LatticePoint& point);

// Maps lattice points of one volume (padding included) to 64-bit ids and back,
// and to world coordinates (origin + spacing * point / 12, snapped to the
// allowed positions: float32 values unless told otherwise). Ids grow with z,
// then y, then x, so sorting vertices by id sorts them by slab.
class SurfaceVertexLattice {
 public:
  // Throws ConfigError when the volume is too large for 64-bit ids.
  explicit SurfaceVertexLattice(const VolumeHeader& header, const PositionGrid& positions = {});

  uint64_t id(const LatticePoint& point) const {
    return (static_cast<uint64_t>(point[2] + kLatticeScale) * sizeY_ + static_cast<uint64_t>(point[1] + kLatticeScale)) *
               sizeX_ +
           static_cast<uint64_t>(point[0] + kLatticeScale);
  }
  LatticePoint point(uint64_t id) const;
  Vec3 world(const LatticePoint& point) const;
  Vec3 world(uint64_t id) const { return world(point(id)); }
  // Lattice extent per axis (number of lattice points, padding included).
  uint64_t sizeX() const { return sizeX_; }
  uint64_t sizeY() const { return sizeY_; }
  uint64_t sizeZ() const { return sizeZ_; }

 private:
  uint64_t sizeX_, sizeY_, sizeZ_;
  std::array<double, 3> spacing_, origin_;
  PositionGrid positions_;
};

// One surface triangle of a tetrahedron's marching case: corners as
// cube-local lattice points (0..12 on each axis) and the ranks (0 = smallest)
// of the two labels it separates, ranks[0] < ranks[1]; wound so the
// right-hand normal points from the ranks[0] side into the ranks[1] side.
struct TetCaseTriangle {
  std::array<std::array<int8_t, 3>, 3> corners;
  std::array<uint8_t, 2> ranks;
};

// The minimal midpoint-surface triangulation of tetrahedron `tet` (0..4) of a
// cube of `parity` whose corners carry labels with ranks `cornerRanks`
// (rank = number of distinct labels below the corner's label, in the corner
// order of cubeTetrahedra). Per the number of distinct labels:
//  2 labels: one triangle (1-3 split) or a quad as two triangles (2-2 split)
//    through edge midpoints;
//  3 labels (a, a, b, c): b|c one triangle (midpoint bc and the centroids of
//    the two three-label faces), a|b and a|c one quad each (two triangles);
//  4 labels: six quads around the tetrahedron centroid (12 triangles).
// Empty for a single label or an invalid rank pattern.
std::span<const TetCaseTriangle> tetCaseTriangles(int parity, int tet, const std::array<int, 4>& cornerRanks);

}  // namespace grainmesh
