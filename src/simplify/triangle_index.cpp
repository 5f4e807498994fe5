#include "grainmesh/simplify/triangle_index.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace grainmesh {

TriangleIndex::TriangleIndex(const Vec3& boxMin, const Vec3& boxMax, const std::array<double, 3>& cellSize)
    : origin_(boxMin), cellSize_(cellSize) {
  for (int a = 0; a < 3; ++a) {
    if (!(cellSize[a] > 0) || !(boxMax[a] >= boxMin[a])) throw std::invalid_argument("TriangleIndex: bad box or cell size");
    cells_[a] = std::max<int64_t>(1, static_cast<int64_t>(std::floor((boxMax[a] - boxMin[a]) / cellSize[a])) + 1);
  }
  lists_.resize(static_cast<size_t>(cells_[0] * cells_[1] * cells_[2]));
}

int64_t TriangleIndex::cellCoordinate(double world, int axis) const {
  const double c = std::floor((world - origin_[axis]) / cellSize_[axis]);
  if (!(c >= 0)) return 0;  // also NaN
  return std::min(static_cast<int64_t>(std::min(c, 9e18)), cells_[axis] - 1);
}

void TriangleIndex::insert(int32_t triangle, const Vec3& lo, const Vec3& hi) {
  const int64_t x0 = cellCoordinate(lo[0], 0), x1 = cellCoordinate(hi[0], 0);
  const int64_t y0 = cellCoordinate(lo[1], 1), y1 = cellCoordinate(hi[1], 1);
  const int64_t z0 = cellCoordinate(lo[2], 2), z1 = cellCoordinate(hi[2], 2);
  for (int64_t z = z0; z <= z1; ++z)
    for (int64_t y = y0; y <= y1; ++y)
      for (int64_t x = x0; x <= x1; ++x) lists_[cellIndex(x, y, z)].push_back(triangle);
}

void TriangleIndex::remove(int32_t triangle, const Vec3& lo, const Vec3& hi) {
  const int64_t x0 = cellCoordinate(lo[0], 0), x1 = cellCoordinate(hi[0], 0);
  const int64_t y0 = cellCoordinate(lo[1], 1), y1 = cellCoordinate(hi[1], 1);
  const int64_t z0 = cellCoordinate(lo[2], 2), z1 = cellCoordinate(hi[2], 2);
  for (int64_t z = z0; z <= z1; ++z) {
    for (int64_t y = y0; y <= y1; ++y) {
      for (int64_t x = x0; x <= x1; ++x) {
        auto& list = lists_[cellIndex(x, y, z)];
        const auto it = std::find(list.begin(), list.end(), triangle);
        if (it == list.end()) throw std::logic_error("TriangleIndex: removing a triangle that is not listed");
        *it = list.back();
        list.pop_back();
      }
    }
  }
}

void TriangleIndex::move(int32_t triangle, const Vec3& oldLo, const Vec3& oldHi, const Vec3& newLo,
                         const Vec3& newHi) {
  bool same = true;
  for (int a = 0; a < 3 && same; ++a) {
    same = cellCoordinate(oldLo[a], a) == cellCoordinate(newLo[a], a) &&
           cellCoordinate(oldHi[a], a) == cellCoordinate(newHi[a], a);
  }
  if (same) return;
  remove(triangle, oldLo, oldHi);
  insert(triangle, newLo, newHi);
}

void TriangleIndex::query(const Vec3& lo, const Vec3& hi, std::vector<int32_t>& out) const {
  forEach(lo, hi, [&out](int32_t t) { out.push_back(t); });
}

int64_t TriangleIndex::entryCount() const {
  int64_t n = 0;
  for (const auto& list : lists_) n += static_cast<int64_t>(list.size());
  return n;
}

}  // namespace grainmesh
