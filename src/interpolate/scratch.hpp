#pragma once
// Buffer reuse inside the interpolation stage (not public API).
namespace grainmesh {

// Frees the working lattices solvePottsGap keeps for the next gap; the
// driver calls it when a run ends so no memory outlives interpolate().
void clearPottsScratch();

}  // namespace grainmesh
