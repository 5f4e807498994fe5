#pragma once
// A uniform grid of cells over a box (the simplifier gives the mesh's)
// listing the triangles whose bounding box meets each cell, updated as the
// simplifier edits the mesh: the candidates of the self-intersection test
// (surfaces of different facets must not cross). Cell coordinates come from
// one monotone function of the world coordinate, so a point common to two
// triangles lies in a cell both list, and slabs of whole cells can be edited
// by different threads without sharing a cell (simplify.cpp).
#include <array>
#include <cstdint>
#include <vector>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

class TriangleIndex {
 public:
  TriangleIndex() = default;
  // Cells of `cellSize` (world units, > 0) from `boxMin`; coordinates beyond
  // the box are clamped into the outermost cells.
  TriangleIndex(const Vec3& boxMin, const Vec3& boxMax, const std::array<double, 3>& cellSize);

  int64_t cellCoordinate(double world, int axis) const;
  const std::array<int64_t, 3>& cells() const { return cells_; }
  const Vec3& origin() const { return origin_; }
  const std::array<double, 3>& cellSize() const { return cellSize_; }

  void insert(int32_t triangle, const Vec3& lo, const Vec3& hi);
  // `lo`, `hi`: the box it was inserted with.
  void remove(int32_t triangle, const Vec3& lo, const Vec3& hi);
  // Re-lists a triangle whose box changed from [oldLo, oldHi] to [newLo,
  // newHi]; nothing to do when both meet the same cells.
  void move(int32_t triangle, const Vec3& oldLo, const Vec3& oldHi, const Vec3& newLo, const Vec3& newHi);
  // Appends the triangles listed in the cells the box meets (with repeats).
  void query(const Vec3& lo, const Vec3& hi, std::vector<int32_t>& out) const;
  // Calls visit(triangle) for each of them (with repeats).
  template <class Visit>
  void forEach(const Vec3& lo, const Vec3& hi, Visit&& visit) const {
    const int64_t x0 = cellCoordinate(lo[0], 0), x1 = cellCoordinate(hi[0], 0);
    const int64_t y0 = cellCoordinate(lo[1], 1), y1 = cellCoordinate(hi[1], 1);
    const int64_t z0 = cellCoordinate(lo[2], 2), z1 = cellCoordinate(hi[2], 2);
    for (int64_t z = z0; z <= z1; ++z)
      for (int64_t y = y0; y <= y1; ++y)
        for (int64_t x = x0; x <= x1; ++x) {
          for (int32_t t : lists_[cellIndex(x, y, z)]) visit(t);
        }
  }
  int64_t entryCount() const;

 private:
  size_t cellIndex(int64_t x, int64_t y, int64_t z) const {
    return static_cast<size_t>((z * cells_[1] + y) * cells_[0] + x);
  }
  Vec3 origin_{};
  std::array<double, 3> cellSize_{1, 1, 1};
  std::array<int64_t, 3> cells_{};
  std::vector<std::vector<int32_t>> lists_;
};

}  // namespace grainmesh
