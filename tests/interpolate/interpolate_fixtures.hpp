#pragma once
// Small test volumes for the interpolation tests: synthetic ground truth with
// its sparse input (in memory), and a helper that runs interpolate() on them.
#include <cstdint>
#include <vector>

#include "grainmesh/interpolate/accuracy.hpp"
#include "grainmesh/interpolate/gap.hpp"
#include "grainmesh/interpolate/interpolate.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/volume/synth.hpp"

namespace grainmesh::testing {

struct SynthCase {
  MemoryVolume truth;
  MemoryVolume sparse;
};

inline SynthCase makeSynthCase(const SynthOptions& options) {
  SynthCase result{MemoryVolume(synthHeader(options)), MemoryVolume(synthSparseHeader(options))};
  synthesize(options, result.truth, &result.sparse);
  return result;
}

// Voronoi grains of about the benchmark's size (~640 voxels each), every 5th
// slice known, noisy grey image dark on boundaries.
inline SynthCase makeVoronoiCase(Dims dims = {64, 64, 21}, uint64_t seed = 7) {
  SynthOptions options;
  options.shape = SynthShape::kVoronoi;
  options.dims = dims;
  options.grains = dims.voxels() / 640;
  options.seed = seed;
  options.keepEvery = 5;
  return makeSynthCase(options);
}

inline MemoryVolume runInterpolation(VolumeReader& sparse, const InterpolateOptions& options,
                                     InterpolateResult* result = nullptr) {
  MemoryVolume out(interpolatedHeader(sparse.header()));
  InterpolateResult stats = interpolate(sparse, out, options);
  if (result) *result = stats;
  return out;
}

inline AccuracyScore scoreAgainst(MemoryVolume& result, MemoryVolume& truth, const VolumeHeader& sparseHeader,
                                  const ScoreOptions& options = {}) {
  return scoreInterpolation(result, truth, sparseHeader.knownSlices, options);
}

// A gap of nx x ny with `unknown` unknown slices and two labels split by the
// plane x = lowerEdge (lower slice) and x = upperEdge (upper slice): label 1
// for x < edge, label 2 beyond.
inline Gap makeMovingPlaneGap(int64_t nx, int64_t ny, int64_t unknown, int64_t lowerEdge, int64_t upperEdge,
                              bool withGrey = false) {
  Gap gap = makeGap(nx, ny, 0, unknown + 1, withGrey ? GreyValues::kPresent : GreyValues::kAbsent);
  for (int64_t y = 0; y < ny; ++y) {
    for (int64_t x = 0; x < nx; ++x) {
      gap.slice(0)[y * nx + x] = x < lowerEdge ? 1 : 2;
      gap.slice(unknown + 1)[y * nx + x] = x < upperEdge ? 1 : 2;
    }
  }
  if (withGrey) std::fill(gap.grey.begin(), gap.grey.end(), 1.0f);
  return gap;
}

// Where label 1 ends along x in row y of local slice z (first x with label != 1).
inline int64_t edgeOf(const Gap& gap, int64_t z, int64_t y) {
  const int32_t* row = gap.slice(z) + y * gap.nx;
  int64_t x = 0;
  while (x < gap.nx && row[x] == 1) ++x;
  return x;
}

}  // namespace grainmesh::testing
