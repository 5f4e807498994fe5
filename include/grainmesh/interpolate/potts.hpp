#pragma once
// The constrained Potts model of paper section 4 on one gap: only the unknown
// slices change, the two known slices take part in the energy (eq. 1) over the
// 26-neighbourhood. Sweeps run as an 8-colour checkerboard, tiles in parallel.
#include <vector>

#include "grainmesh/interpolate/gap.hpp"
#include "grainmesh/interpolate/interpolate.hpp"

namespace grainmesh {

// The constrained Potts model on one gap (paper eq. 1). Random numbers depend
// only on (seed, sweep, global voxel index), so the result is the same for any
// thread count or tile size (the global voxel index is (z * ny + y) * nx + x).
PottsGapResult solvePottsGap(Gap& gap, const InterpolateOptions& options);

// Optical coefficient u(j) of every voxel of the gap (x fastest), or empty
// when the resolved mode is kNone. Exposed for tests.
std::vector<float> opticalCoefficient(const Gap& gap, const InterpolateOptions& options);

}  // namespace grainmesh
