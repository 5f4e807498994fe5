#pragma once
// Scoring an interpolation against ground truth, and making sparse test
// inputs from fully segmented volumes.
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "grainmesh/io/volume_io.hpp"

namespace grainmesh {

struct AccuracyScore {
  int64_t scoredSlices = 0;
  int64_t scoredVoxels = 0;
  int64_t correctVoxels = 0;
  double voxelAccuracy = 0;  // correctVoxels / scoredVoxels
  // Mean over the regions present (in truth or result) on the scored slices
  // of Dice = 2 |truth ∩ result| / (|truth| + |result|).
  double meanDice = 0;
  int64_t regions = 0;
};

// Which voxels of the scored slices count: those whose in-slice distance (in
// voxels) from the slice centre ((nx - 1) / 2, (ny - 1) / 2) lies in
// [minRadius, maxRadius), e.g. the fast outer arms of the spiral (paper Fig. 4).
struct ScoreOptions {
  double minRadius = 0;
  double maxRadius = std::numeric_limits<double>::infinity();
};

// Scores the slices of `result` that are not in `knownSlices` (the sparse
// input's segmented slices) against `truth`. Throws InputError when the two
// volumes differ in shape.
AccuracyScore scoreInterpolation(VolumeReader& result, VolumeReader& truth, const std::vector<int32_t>& knownSlices,
                                 const ScoreOptions& options = {});

// A view of a fully segmented volume in which only `knownSlices` are known:
// other slices read as kUnknownLabel (grey values pass through). `full` must
// outlive the view. (sparseKnownSlices() in volume/synth.hpp gives every k-th slice.)
std::unique_ptr<VolumeReader> sparseView(VolumeReader& full, std::vector<int32_t> knownSlices);

}  // namespace grainmesh
