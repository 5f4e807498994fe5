#include "grainmesh/simplify/triangle_index.hpp"

#include <gtest/gtest.h>

#include <algorithm>

namespace grainmesh {
namespace {

std::vector<int32_t> found(const TriangleIndex& index, const Vec3& lo, const Vec3& hi) {
  std::vector<int32_t> out;
  index.query(lo, hi, out);
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

TEST(TriangleIndex, FindsWhatOverlapsAndForgetsWhatIsRemoved) {
  TriangleIndex index({-1, -1, -1}, {9, 9, 9}, {2, 2, 2});
  EXPECT_EQ(index.cells(), (std::array<int64_t, 3>{6, 6, 6}));
  index.insert(1, {0, 0, 0}, {0.5, 0.5, 0.5});
  index.insert(2, {4, 4, 4}, {8, 8, 4.5});
  index.insert(3, {-5, 0, 0}, {0, 0.2, 0.2});  // clamped into the border cells
  EXPECT_EQ(found(index, {0.4, 0.4, 0.4}, {0.6, 0.6, 0.6}), (std::vector<int32_t>{1, 3}));
  EXPECT_EQ(found(index, {7, 7, 4}, {7.5, 7.5, 4.2}), (std::vector<int32_t>{2}));
  EXPECT_EQ(found(index, {-20, 0, 0}, {-19, 0, 0}), (std::vector<int32_t>{1, 3}));
  index.remove(2, {4, 4, 4}, {8, 8, 4.5});
  EXPECT_TRUE(found(index, {7, 7, 4}, {7.5, 7.5, 4.2}).empty());
  EXPECT_THROW(index.remove(2, {4, 4, 4}, {8, 8, 4.5}), std::logic_error);
  EXPECT_EQ(index.entryCount(), 2);
  // A point shared by two boxes is in a cell both list, whatever rounding.
  EXPECT_EQ(index.cellCoordinate(1.0, 0), 1);
  EXPECT_EQ(index.cellCoordinate(0.999999999, 0), 0);
}

}  // namespace
}  // namespace grainmesh
