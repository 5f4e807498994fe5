#pragma once
// One independent interpolation problem: two consecutive known slices and the
// unknown slices between them, as dense arrays. Every method fills the unknown
// slices of a Gap in place; the two known slices are never written.
#include <array>
#include <cstdint>
#include <vector>

#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh {

struct Gap {
  int64_t nx = 0, ny = 0;
  int64_t lowerSlice = 0;  // global z of the lower known slice (local slice 0)
  int64_t upperSlice = 0;  // global z of the upper known slice (local slice depth() - 1)
  std::array<double, 3> spacing{1.0, 1.0, 1.0};  // x, y, z
  // depth() slices of nx*ny labels, x fastest; unknown slices hold anything on entry.
  std::vector<int32_t> labels;
  // Grey values of the same slices, or empty.
  std::vector<float> grey;

  int64_t depth() const { return upperSlice - lowerSlice + 1; }
  int64_t unknownSlices() const { return upperSlice - lowerSlice - 1; }
  int64_t sliceVoxels() const { return nx * ny; }
  int32_t* slice(int64_t localZ) { return labels.data() + localZ * sliceVoxels(); }
  const int32_t* slice(int64_t localZ) const { return labels.data() + localZ * sliceVoxels(); }
};

// Whether grey (optical) values come with the labels.
enum class GreyValues { kAbsent, kPresent };

// Whether the gap carries grey values.
inline GreyValues greyOf(const Gap& gap) { return gap.grey.empty() ? GreyValues::kAbsent : GreyValues::kPresent; }

// Allocates a gap of the given geometry, labels set to kUnknownLabel (and
// room for grey values when kPresent).
Gap makeGap(int64_t nx, int64_t ny, int64_t lowerSlice, int64_t upperSlice, GreyValues grey,
            std::array<double, 3> spacing = {1.0, 1.0, 1.0});

// Copy the nearest known slice into each unknown slice (ties go to the lower one).
void solveNearestGap(Gap& gap);

// Shape-based interpolation: each label's signed in-slice distance is blended
// linearly between the two known slices, and a voxel takes the label of least
// blended distance. Work grows with the labels' bounding boxes (plus margin),
// i.e. with the number of regions, which is what the Potts model avoids.
void solveDistanceGap(Gap& gap, int distanceMargin);

// Region-count-independent approximation of the shape-based method, used as
// the Potts initialisation: where the two known slices disagree at (x, y)
// (lower label a, upper label b), the boundary is taken to move linearly, so
// (x, y) switches from a to b at the fraction d_lower / (d_lower + d_upper) of
// the gap, d_lower being the in-slice distance from (x, y) to label b in the
// lower slice and d_upper the distance to label a in the upper slice (found by
// a ring search of at most `searchRadius` voxels, which also caps them).
void solveLinearGap(Gap& gap, int searchRadius);

}  // namespace grainmesh
