#pragma once
// A uniform grid of cells over a box, each cell listing the triangles that may
// meet it: the acceleration structure of the verifier's ray casting and
// self-intersection search. Cell lists are conservative (a triangle is listed
// in every cell it meets, widened by a small pad that covers floating-point
// error, and possibly in a few more), so exact tests on the listed triangles
// never miss a contact.
#include <algorithm>
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

struct TriangleGridOptions {
  Vec3 boundsMin{}, boundsMax{};  // box to cover, grown to contain the mesh
  std::array<double, 3> cellSize{1.0, 1.0, 1.0};  // world units per axis, > 0
  int64_t maxCells = int64_t{1} << 24;  // cell sizes are scaled up to stay below this
  // When set, cell faces lie at facePhase + m * cellSize (one more cell per
  // axis keeps the box covered), so they can be kept off planes through many
  // vertices: a triangle with a vertex on a face is listed on both sides.
  std::optional<Vec3> facePhase;
};

class TriangleGrid {
 public:
  // Degenerate triangles are listed like the others. Parallel, deterministic
  // (each cell's list ascending).
  static TriangleGrid build(const SurfaceMesh& mesh, const TriangleGridOptions& options);

  const Vec3& origin() const { return origin_; }
  const std::array<double, 3>& cellSize() const { return cellSize_; }
  const std::array<int64_t, 3>& cells() const { return cells_; }
  int64_t cellIndex(int64_t cx, int64_t cy, int64_t cz) const { return (cz * cells_[1] + cy) * cells_[0] + cx; }
  std::span<const int32_t> trianglesInCell(int64_t cell) const {
    return {entries_.data() + offsets_[cell], entries_.data() + offsets_[cell + 1]};
  }
  // Cell coordinate of a world point along `axis`, clamped into the grid.
  int64_t cellCoordinate(double world, int axis) const {
    const double u = (world - origin_[axis]) / cellSize_[axis];
    if (!(u >= 0)) return 0;  // also catches NaN
    if (u >= static_cast<double>(cells_[axis])) return cells_[axis] - 1;
    return static_cast<int64_t>(u);
  }
  // Appends the cells (linear indices, ascending) that list triangle `t`.
  void cellsOfTriangle(const SurfaceMesh& mesh, int32_t t, std::vector<int64_t>& out) const;
  // The range of cell coordinates in which a triangle with bounding box
  // [low, high] may be listed (the box widened by the listing pad).
  void paddedCellRange(const Vec3& low, const Vec3& high, std::array<int64_t, 3>& lowCell,
                       std::array<int64_t, 3>& highCell) const;
  bool listsTriangle(int64_t cell, int32_t t) const {
    const auto listed = trianglesInCell(cell);
    return std::binary_search(listed.begin(), listed.end(), t);
  }
  int64_t entryCount() const { return static_cast<int64_t>(entries_.size()); }

  // Cells are grouped in blocks of kBlockCells^3; a ray may skip a block in
  // which no cell lists a triangle.
  static constexpr int64_t kBlockCells = 8;
  const std::array<int64_t, 3>& blocks() const { return blocks_; }
  bool blockIsEmpty(int64_t bx, int64_t by, int64_t bz) const {
    return blockEmpty_[static_cast<size_t>((bz * blocks_[1] + by) * blocks_[0] + bx)] != 0;
  }

 private:
  Vec3 origin_{};
  std::array<double, 3> cellSize_{};
  std::array<int64_t, 3> cells_{};
  std::vector<int64_t> offsets_;
  std::vector<int32_t> entries_;
  std::array<int64_t, 3> blocks_{};
  std::vector<uint8_t> blockEmpty_;
};

}  // namespace grainmesh
