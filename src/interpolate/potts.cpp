// The constrained Potts model of paper section 4 on one gap, as an 8-colour
// checkerboard sweep over a dense, halo-padded int32 lattice.
//
// Lattice layout: every padded row (x = -1 .. nx) is stored as two halves, the
// voxels of even padded x first, then those of odd padded x. The voxels of one
// colour then sit next to each other, and each of their 26 neighbour sets is
// one contiguous run in the same or the other half, so the kernel updates 8
// voxels per AVX2 instruction stream. A scalar kernel computes bit-identical
// results (same operations in the same order) for the ends of rows and for
// CPUs without AVX2.
#include <immintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>

#include "grainmesh/errors.hpp"
#include "grainmesh/interpolate/potts.hpp"
#include "interpolate/random.hpp"
#include "interpolate/scratch.hpp"

namespace grainmesh {
namespace {

// Labels of the one-voxel halo around each slice: never proposed, never equal
// to a voxel's label, so it adds nothing to eq. 1.
constexpr int32_t kHaloLabel = std::numeric_limits<int32_t>::min();
constexpr int kNeighbours = 26;
constexpr int kLanes = 8;
// Direction weights are integers in 1/kDirectionScale units and the optical
// coefficient a byte (1/255 units), so energies are exact integers: the
// scalar and vector kernels agree bit for bit and ties are real ties.
constexpr double kDirectionScale = 128.0;
// exp(-40) is far below the 2^-32 resolution of the acceptance draw.
constexpr double kMaxExponent = 40.0;

enum RandomPurpose : uint64_t { kInitPurpose = 1, kSweepPurpose = 2 };

struct Lattice {
  int64_t nx = 0, ny = 0, depth = 0;
  int64_t half = 0;       // voxels per half row
  int64_t rowStride = 0;  // 2 * half
  int64_t sliceStride = 0;
  std::vector<int32_t> labels;
  // Optical coefficient u per voxel in 1/255 steps (0 in the halo), or empty.
  std::vector<uint8_t> weight;
  // Per (x, y), in the layout of one slice: 1 where unknown voxels may change.
  std::vector<uint8_t> mobile;
  // Quench only: 0 once a voxel is known to have no better label, 1 again
  // when a neighbour changes (see sweep()).
  std::vector<uint8_t> active;
  std::vector<int32_t> initial;  // labels after initialisation, when initFidelity > 0
  // Neighbour offsets for a voxel in half 0 and in half 1.
  int64_t offsets[2][kNeighbours];
  int32_t directionWeight[kNeighbours];

  // Voxel (x, y, z), x in -1..nx and y in -1..ny (the halo), z local.
  int64_t index(int64_t x, int64_t y, int64_t z) const {
    const int64_t px = x + 1;
    return z * sliceStride + (y + 1) * rowStride + (px & 1) * half + (px >> 1);
  }
};

struct Counters {
  int64_t visited = 0;
  int64_t proposals = 0;
  int64_t accepted = 0;
};

struct SweepContext {
  uint64_t key = 0;
  bool zeroTemperature = false;
  bool useActive = false;      // quench: skip voxels known to have no better label
  bool weighted = false;       // false: every neighbour weighs 1 and energies are counts
  double energyPerTemperature = 0;  // one integer energy unit / t
  int32_t fidelity = 0;        // InterpolateOptions::initFidelity in energy units
  // Unweighted: exp(-dE / t) in 2^-32 units for dE = 0..26.
  uint64_t countThreshold[kNeighbours + 1];
  int64_t globalSliceZ0 = 0;  // global z of local slice 0
  int64_t nx = 0, ny = 0;
};

void prepareTemperature(SweepContext& context, double temperature, double energyUnit) {
  context.zeroTemperature = temperature <= 0;
  context.useActive = context.zeroTemperature;
  context.energyPerTemperature = temperature > 0 ? energyUnit / temperature : 0.0;
  for (int dE = 0; dE <= kNeighbours; ++dE) {
    const double p = temperature > 0 ? std::exp(-dE / temperature) : 0.0;
    context.countThreshold[dE] = static_cast<uint64_t>(std::ldexp(p, 32));
  }
}

// Metropolis acceptance (paper section 4, step 4): always when the energy
// does not rise (at t = 0 only when it falls), else with exp(-dE / t).
inline bool accept(const SweepContext& context, int64_t dE, uint32_t uniform32) {
  if (dE < 0) return true;
  if (context.zeroTemperature) return false;
  if (dE == 0) return true;
  if (!context.weighted) return uniform32 < context.countThreshold[std::min<int64_t>(dE, kNeighbours)];
  const double exponent = double(dE) * context.energyPerTemperature;
  return exponent < kMaxExponent && std::ldexp(double(uniform32), -32) < std::exp(-exponent);
}

// Change of the InterpolateOptions::initFidelity term.
inline int64_t fidelityChange(const Lattice& lattice, const SweepContext& context, int64_t i, int32_t own,
                              int32_t proposed) {
  if (context.fidelity == 0) return 0;
  const int32_t initial = lattice.initial[i];
  return int64_t(context.fidelity) * (int64_t(proposed != initial) - int64_t(own != initial));
}

inline int32_t neighbourWeight(const Lattice& lattice, const SweepContext& context, int j, int64_t n) {
  if (!context.weighted) return 1;
  return lattice.weight.empty() ? lattice.directionWeight[j] : lattice.directionWeight[j] * lattice.weight[n];
}

// True when no neighbour label would lower the energy of voxel i at t = 0,
// given that `proposed` was just rejected. `ownWeight`, `proposedWeight` and
// `otherWeight` are the summed weights of the neighbours with i's label, with
// the proposed label and with any label other than i's.
inline bool hasNoBetterLabel(const Lattice& lattice, const SweepContext& context, int64_t i, int h, int32_t own,
                             int32_t proposed, int64_t ownWeight, int64_t proposedWeight, int64_t otherWeight) {
  // No label but the proposed one gathers more than the rest of `otherWeight`,
  // and the fidelity term can help by at most `fidelity`.
  const int64_t bestHelp = context.fidelity != 0 && own != lattice.initial[i] ? context.fidelity : 0;
  if (ownWeight - (otherWeight - proposedWeight) - bestHelp >= 0) return true;
  // Weigh every distinct label (there are rarely more than three).
  const int32_t* labels = lattice.labels.data();
  const int64_t* offsets = lattice.offsets[h];
  int32_t candidates[kNeighbours];
  int64_t weights[kNeighbours];
  int count = 0;
  for (int j = 0; j < kNeighbours; ++j) {
    const int64_t n = i + offsets[j];
    const int32_t label = labels[n];
    if (label == own || label == proposed || label == kHaloLabel) continue;
    int k = 0;
    while (k < count && candidates[k] != label) ++k;
    if (k == count) {
      candidates[count] = label;
      weights[count++] = 0;
    }
    weights[k] += neighbourWeight(lattice, context, j, n);
  }
  for (int k = 0; k < count; ++k) {
    if (ownWeight - weights[k] + fidelityChange(lattice, context, i, own, candidates[k]) < 0) return false;
  }
  return true;
}

// Voxels of other colours may be set active by several voxels of the current
// colour at once; they all store 1, and nobody reads those flags until the
// colour's phase ends.
inline void activateNeighbours(Lattice& lattice, int64_t i, int h) {
  for (int j = 0; j < kNeighbours; ++j) {
    std::atomic_ref<uint8_t>(lattice.active[i + lattice.offsets[h][j]]).store(1, std::memory_order_relaxed);
  }
}

// Index k in [0, count) of the differing neighbour to propose, from the high
// 32 random bits.
inline uint32_t proposalRank(uint64_t random, uint32_t count) {
  return static_cast<uint32_t>(((random >> 32) * count) >> 32);
}

// What follows the energy change of one proposal: accept or reject, and at
// t = 0 keep the active flags.
inline void settle(Lattice& lattice, const SweepContext& context, int64_t i, int h, int32_t own, int32_t proposed,
                   int64_t ownWeight, int64_t proposedWeight, int64_t otherWeight, uint32_t uniform32,
                   Counters& counters) {
  const int64_t dE = ownWeight - proposedWeight + fidelityChange(lattice, context, i, own, proposed);
  if (accept(context, dE, uniform32)) {
    lattice.labels[i] = proposed;
    ++counters.accepted;
    if (context.useActive) activateNeighbours(lattice, i, h);
  } else if (context.useActive &&
             hasNoBetterLabel(lattice, context, i, h, own, proposed, ownWeight, proposedWeight, otherWeight)) {
    lattice.active[i] = 0;
  }
}

// One update (paper section 4, steps 1-4): propose the label of a random
// neighbour whose label differs (so the proposal is never a no-op), accept by
// exp(-dE / t); voxels whose whole neighbourhood carries their label are skipped.
inline void updateVoxelScalar(Lattice& lattice, const SweepContext& context, int64_t i, int h,
                              uint64_t globalIndex, const uint8_t* mobile, Counters& counters) {
  if (!*mobile || (context.useActive && !lattice.active[i])) return;
  ++counters.visited;
  const int32_t* labels = lattice.labels.data();
  const int64_t* offsets = lattice.offsets[h];
  const int32_t own = labels[i];
  uint32_t different = 0;
  for (int j = 0; j < kNeighbours; ++j) {
    const int32_t neighbour = labels[i + offsets[j]];
    different |= static_cast<uint32_t>(neighbour != own && neighbour != kHaloLabel) << j;
  }
  if (different == 0) {
    if (context.useActive) lattice.active[i] = 0;
    return;
  }
  ++counters.proposals;
  const uint64_t random = voxelRandom(context.key, globalIndex);
  uint32_t bits = different;
  for (uint32_t k = proposalRank(random, static_cast<uint32_t>(std::popcount(different))); k > 0; --k) {
    bits &= bits - 1;
  }
  const int32_t proposed = labels[i + offsets[std::countr_zero(bits)]];
  int64_t ownWeight = 0, proposedWeight = 0, otherWeight = 0;
  for (int j = 0; j < kNeighbours; ++j) {
    const int64_t n = i + offsets[j];
    const int32_t w = neighbourWeight(lattice, context, j, n);
    ownWeight += labels[n] == own ? w : 0;
    proposedWeight += labels[n] == proposed ? w : 0;
    otherWeight += (different >> j) & 1 ? w : 0;
  }
  settle(lattice, context, i, h, own, proposed, ownWeight, proposedWeight, otherWeight,
         static_cast<uint32_t>(random), counters);
}

// The same update for 8 consecutive voxels of one half row, lane by lane
// identical to updateVoxelScalar.
__attribute__((target("avx2"))) void updateGroupAvx2(Lattice& lattice, const SweepContext& context, int64_t i,
                                                     int h, uint64_t globalIndex0, const uint8_t* mobile,
                                                     Counters& counters) {
  uint64_t laneBytes;
  std::memcpy(&laneBytes, mobile, sizeof laneBytes);
  if (context.useActive) {
    uint64_t activeBytes;
    std::memcpy(&activeBytes, lattice.active.data() + i, sizeof activeBytes);
    laneBytes &= activeBytes;
  }
  if (laneBytes == 0) return;
  const int32_t* labels = lattice.labels.data();
  const int64_t* offsets = lattice.offsets[h];
  const __m256i own = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(labels + i));
  const __m256i halo = _mm256_set1_epi32(kHaloLabel);
  __m256i neighbours[kNeighbours];
  __m256i differing[kNeighbours];
  __m256i differentCount = _mm256_setzero_si256();
  for (int j = 0; j < kNeighbours; ++j) {
    neighbours[j] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(labels + i + offsets[j]));
    const __m256i same =
        _mm256_or_si256(_mm256_cmpeq_epi32(neighbours[j], own), _mm256_cmpeq_epi32(neighbours[j], halo));
    differing[j] = _mm256_xor_si256(same, _mm256_set1_epi32(-1));
    differentCount = _mm256_sub_epi32(differentCount, differing[j]);
  }

  alignas(32) int32_t count[kLanes];
  alignas(32) int32_t rank[kLanes];
  uint32_t uniform32[kLanes] = {};
  _mm256_store_si256(reinterpret_cast<__m256i*>(count), differentCount);
  bool anyProposal = false;
  for (int lane = 0; lane < kLanes; ++lane) {
    // Lanes without a proposal get rank -1, which selects nothing.
    rank[lane] = -1;
    if (((laneBytes >> (8 * lane)) & 0xff) == 0) {
      count[lane] = 0;
      continue;
    }
    ++counters.visited;
    if (count[lane] == 0) {
      if (context.useActive) lattice.active[i + lane] = 0;
      continue;
    }
    ++counters.proposals;
    anyProposal = true;
    // Lane `lane` is padded x 2 * (q + lane) + h, i.e. global x advances by 2.
    const uint64_t random = voxelRandom(context.key, globalIndex0 + 2 * static_cast<uint64_t>(lane));
    rank[lane] = static_cast<int32_t>(proposalRank(random, static_cast<uint32_t>(count[lane])));
    uniform32[lane] = static_cast<uint32_t>(random);
  }
  if (!anyProposal) return;
  // The rank-th differing neighbour in j order, as in the scalar bit scan.
  const __m256i wanted = _mm256_load_si256(reinterpret_cast<const __m256i*>(rank));
  __m256i seen = _mm256_setzero_si256();
  __m256i proposed = own;
  for (int j = 0; j < kNeighbours; ++j) {
    const __m256i hit = _mm256_and_si256(differing[j], _mm256_cmpeq_epi32(seen, wanted));
    proposed = _mm256_blendv_epi8(proposed, neighbours[j], hit);
    seen = _mm256_sub_epi32(seen, differing[j]);
  }

  __m256i ownWeight = _mm256_setzero_si256(), proposedWeight = _mm256_setzero_si256();
  __m256i otherWeight = _mm256_setzero_si256();
  if (!context.weighted) {
    for (int j = 0; j < kNeighbours; ++j) {
      ownWeight = _mm256_sub_epi32(ownWeight, _mm256_cmpeq_epi32(neighbours[j], own));
      proposedWeight = _mm256_sub_epi32(proposedWeight, _mm256_cmpeq_epi32(neighbours[j], proposed));
    }
    otherWeight = differentCount;
  } else {
    const uint8_t* weight = lattice.weight.empty() ? nullptr : lattice.weight.data();
    for (int j = 0; j < kNeighbours; ++j) {
      __m256i w = _mm256_set1_epi32(lattice.directionWeight[j]);
      if (weight) {
        const __m128i bytes = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(weight + i + offsets[j]));
        w = _mm256_mullo_epi32(w, _mm256_cvtepu8_epi32(bytes));
      }
      ownWeight = _mm256_add_epi32(ownWeight, _mm256_and_si256(w, _mm256_cmpeq_epi32(neighbours[j], own)));
      proposedWeight =
          _mm256_add_epi32(proposedWeight, _mm256_and_si256(w, _mm256_cmpeq_epi32(neighbours[j], proposed)));
      otherWeight = _mm256_add_epi32(otherWeight, _mm256_and_si256(w, differing[j]));
    }
  }
  alignas(32) int32_t ownLabel[kLanes], proposedLabel[kLanes];
  alignas(32) int32_t ownSum[kLanes], proposedSum[kLanes], otherSum[kLanes];
  _mm256_store_si256(reinterpret_cast<__m256i*>(ownLabel), own);
  _mm256_store_si256(reinterpret_cast<__m256i*>(proposedLabel), proposed);
  _mm256_store_si256(reinterpret_cast<__m256i*>(ownSum), ownWeight);
  _mm256_store_si256(reinterpret_cast<__m256i*>(proposedSum), proposedWeight);
  _mm256_store_si256(reinterpret_cast<__m256i*>(otherSum), otherWeight);
  for (int lane = 0; lane < kLanes; ++lane) {
    if (count[lane] == 0) continue;
    settle(lattice, context, i + lane, h, ownLabel[lane], proposedLabel[lane], ownSum[lane], proposedSum[lane],
           otherSum[lane], uniform32[lane], counters);
  }
}

const bool kHaveAvx2 = __builtin_cpu_supports("avx2");

// Voxels x in [x0, x1) of one row and colour half h.
void sweepRow(Lattice& lattice, const SweepContext& context, int64_t y, int64_t z, int64_t x0, int64_t x1, int h,
              bool vector, Counters& counters) {
  // Padded x = 2q + h must lie in [x0 + 1, x1 + 1).
  int64_t q = (x0 + 2 - h) / 2;
  const int64_t qEnd = (x1 + 2 - h) / 2;
  const int64_t rowBase = z * lattice.sliceStride + (y + 1) * lattice.rowStride + h * lattice.half;
  const uint64_t globalRow = static_cast<uint64_t>(((context.globalSliceZ0 + z) * context.ny + y) * context.nx);
  const uint8_t* mobileRow = lattice.mobile.data() + (y + 1) * lattice.rowStride + h * lattice.half;
  if (vector) {
    for (; q + kLanes <= qEnd; q += kLanes) {
      updateGroupAvx2(lattice, context, rowBase + q, h, globalRow + static_cast<uint64_t>(2 * q + h - 1),
                      mobileRow + q, counters);
    }
  }
  for (; q < qEnd; ++q) {
    updateVoxelScalar(lattice, context, rowBase + q, h, globalRow + static_cast<uint64_t>(2 * q + h - 1),
                      mobileRow + q, counters);
  }
}

// One sweep: the 8 colours by (padded x, y, z) parity in a fixed order. Voxels
// of one colour are never 26-neighbours of each other, so each colour's updates
// are independent and the result does not depend on how tiles are scheduled.
// At t = 0 a voxel with no better label is rejected whatever is proposed, so
// it is skipped until a neighbour changes: the result is the same as visiting
// it, at a fraction of the cost once the quench settles.
Counters sweep(Lattice& lattice, const SweepContext& context, int tileSize, bool vector) {
  const int64_t tilesX = (lattice.nx + tileSize - 1) / tileSize;
  const int64_t tilesY = (lattice.ny + tileSize - 1) / tileSize;
  std::atomic<int64_t> visited{0}, proposals{0}, accepted{0};
  for (int colour = 0; colour < 8; ++colour) {
    const int h = colour & 1, parityY = (colour >> 1) & 1, parityZ = (colour >> 2) & 1;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, tilesX * tilesY), [&](const tbb::blocked_range<int64_t>& range) {
      Counters counters;
      for (int64_t tile = range.begin(); tile != range.end(); ++tile) {
        const int64_t x0 = (tile % tilesX) * tileSize, y0 = (tile / tilesX) * tileSize;
        const int64_t x1 = std::min(x0 + tileSize, lattice.nx), y1 = std::min(y0 + tileSize, lattice.ny);
        for (int64_t z = parityZ == 1 ? 1 : 2; z < lattice.depth - 1; z += 2) {
          for (int64_t y = y0 + ((y0 & 1) != parityY ? 1 : 0); y < y1; y += 2) {
            sweepRow(lattice, context, y, z, x0, x1, h, vector, counters);
          }
        }
      }
      visited.fetch_add(counters.visited, std::memory_order_relaxed);
      proposals.fetch_add(counters.proposals, std::memory_order_relaxed);
      accepted.fetch_add(counters.accepted, std::memory_order_relaxed);
    });
  }
  return Counters{visited.load(), proposals.load(), accepted.load()};
}

void fillNeighbours(Lattice& lattice, const std::array<double, 3>& spacing, NeighbourWeighting weighting) {
  double raw[kNeighbours];
  double total = 0;
  int j = 0;
  for (int dz = -1; dz <= 1; ++dz) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        if (dx == 0 && dy == 0 && dz == 0) continue;
        for (int h = 0; h < 2; ++h) {
          // x + 1 flips the half; its position advances only from half 1.
          int64_t dq = 0;
          if (dx == 1) dq = (1 - 2 * h) * lattice.half + h;
          if (dx == -1) dq = (1 - 2 * h) * lattice.half - (1 - h);
          lattice.offsets[h][j] = dz * lattice.sliceStride + dy * lattice.rowStride + dq;
        }
        const double distance = std::sqrt(dx * dx * spacing[0] * spacing[0] + dy * dy * spacing[1] * spacing[1] +
                                          dz * dz * spacing[2] * spacing[2]);
        raw[j] = weighting == NeighbourWeighting::kUniform           ? 1.0
                 : weighting == NeighbourWeighting::kInverseDistance ? 1.0 / distance
                                                                     : 1.0 / (distance * distance);
        total += raw[j];
        ++j;
      }
    }
  }
  // Mean weight 1 keeps the energy scale of eq. 1, so temperatures stay comparable.
  for (j = 0; j < kNeighbours; ++j) {
    lattice.directionWeight[j] =
        std::max<int32_t>(1, static_cast<int32_t>(std::lround(raw[j] * kNeighbours / total * kDirectionScale)));
  }
}

void initialiseUnknown(Gap& gap, const InterpolateOptions& options) {
  const int64_t n = gap.sliceVoxels();
  const int64_t m = gap.unknownSlices();
  const int32_t* lower = gap.slice(0);
  const int32_t* upper = gap.slice(m + 1);
  switch (options.init) {
    case PottsInit::kNearest:
      solveNearestGap(gap);
      return;
    case PottsInit::kDistance:
      solveDistanceGap(gap, options.distanceMargin);
      return;
    case PottsInit::kLinear:
      solveLinearGap(gap, options.distanceMargin);
      return;
    case PottsInit::kBracket: {
      const uint64_t key = sweepKey(options.seed, 0, kInitPurpose);
      for (int64_t z = 1; z <= m; ++z) {
        // P(upper) = z / (m + 1): linear in the distance to each known slice.
        const auto threshold = static_cast<uint64_t>(std::ldexp(double(z) / double(m + 1), 32));
        const auto base = static_cast<uint64_t>((gap.lowerSlice + z) * n);
        int32_t* out = gap.slice(z);
        for (int64_t i = 0; i < n; ++i) {
          out[i] = (voxelRandom(key, base + i) & 0xffffffffu) < threshold ? upper[i] : lower[i];
        }
      }
      return;
    }
    case PottsInit::kRandom: {
      std::vector<int32_t> present(lower, lower + n);
      present.insert(present.end(), upper, upper + n);
      std::sort(present.begin(), present.end());
      present.erase(std::unique(present.begin(), present.end()), present.end());
      const uint64_t key = sweepKey(options.seed, 0, kInitPurpose);
      const uint64_t count = present.size();
      for (int64_t z = 1; z <= m; ++z) {
        const auto base = static_cast<uint64_t>((gap.lowerSlice + z) * n);
        int32_t* out = gap.slice(z);
        for (int64_t i = 0; i < n; ++i) out[i] = present[((voxelRandom(key, base + i) >> 32) * count) >> 32];
      }
      return;
    }
  }
}

// Fills `lattice` from `gap`, reusing its buffers (no page faults for the
// next gap of the same size).
void fillLattice(Lattice& lattice, const Gap& gap, const std::vector<float>& coefficient, bool freezeAgreement) {
  lattice.nx = gap.nx;
  lattice.ny = gap.ny;
  lattice.depth = gap.depth();
  lattice.half = (gap.nx + 2 + 1) / 2;
  lattice.rowStride = 2 * lattice.half;
  lattice.sliceStride = (gap.ny + 2) * lattice.rowStride;
  const auto size = static_cast<size_t>(lattice.sliceStride * lattice.depth);
  lattice.labels.assign(size, kHaloLabel);
  lattice.weight.assign(coefficient.empty() ? 0 : size, 0);
  lattice.active.clear();
  lattice.initial.clear();
  lattice.mobile.assign(static_cast<size_t>(lattice.sliceStride), 0);
  const int32_t* lower = gap.slice(0);
  const int32_t* upper = gap.slice(gap.depth() - 1);
  for (int64_t y = 0; y < gap.ny; ++y) {
    for (int64_t x = 0; x < gap.nx; ++x) {
      const int64_t i = y * gap.nx + x;
      lattice.mobile[lattice.index(x, y, 0)] = !freezeAgreement || lower[i] != upper[i];
    }
  }
  for (int64_t z = 0; z < lattice.depth; ++z) {
    for (int64_t y = 0; y < gap.ny; ++y) {
      const int64_t row = (z * gap.ny + y) * gap.nx;
      for (int64_t x = 0; x < gap.nx; ++x) {
        const int64_t i = lattice.index(x, y, z);
        lattice.labels[i] = gap.labels[row + x];
        if (!coefficient.empty()) {
          lattice.weight[i] = static_cast<uint8_t>(std::lround(std::clamp(coefficient[row + x], 0.0f, 1.0f) * 255.0f));
        }
      }
    }
  }
}

// Lattices (and coefficient scratch) of finished gaps, for the next ones. A
// pool rather than thread_local: a thread waiting inside one gap's
// parallel_for may start another gap.
struct Scratch {
  Lattice lattice;
  std::vector<float> coefficient;
};
std::mutex scratchMutex;
std::vector<std::unique_ptr<Scratch>> scratchPool;

std::unique_ptr<Scratch> acquireScratch() {
  std::lock_guard lock(scratchMutex);
  if (scratchPool.empty()) return std::make_unique<Scratch>();
  std::unique_ptr<Scratch> scratch = std::move(scratchPool.back());
  scratchPool.pop_back();
  return scratch;
}

void releaseScratch(std::unique_ptr<Scratch> scratch) {
  std::lock_guard lock(scratchMutex);
  // Keep a few; memory stays bounded by the gaps in flight.
  if (scratchPool.size() < 8) scratchPool.push_back(std::move(scratch));
}

}  // namespace

void clearPottsScratch() {
  std::lock_guard lock(scratchMutex);
  scratchPool.clear();
}

OpticalMode resolveOpticalMode(OpticalMode mode, GreyValues grey) {
  const bool hasGrey = grey == GreyValues::kPresent;
  if (mode == OpticalMode::kAuto) return hasGrey ? OpticalMode::kPositive : OpticalMode::kNone;
  if (mode != OpticalMode::kNone && !hasGrey) {
    throw ConfigError(std::string("optical mode '") + std::string(toString(mode)) +
                      "' needs a grey (optical) volume, but the input has none; use optical mode none");
  }
  return mode;
}

namespace {

void fillOpticalCoefficient(const Gap& gap, const InterpolateOptions& options, std::vector<float>& u) {
  const OpticalMode mode = resolveOpticalMode(options.optical, greyOf(gap));
  u.clear();
  if (mode == OpticalMode::kNone) return;
  const float w = static_cast<float>(options.opticalWeight);
  const int64_t n = gap.sliceVoxels();
  u.resize(gap.grey.size());
  if (mode == OpticalMode::kPositive || mode == OpticalMode::kInverted) {
    for (size_t i = 0; i < u.size(); ++i) {
      const float g = mode == OpticalMode::kPositive ? gap.grey[i] : 1.0f - gap.grey[i];
      u[i] = (1.0f - w) + w * g;
    }
    return;
  }
  // kGradient: central differences within each slice (slices need not share
  // one brightness scale), in grey units per unit of physical length.
  std::vector<float> magnitude(gap.grey.size());
  for (int64_t z = 0; z < gap.depth(); ++z) {
    const float* g = gap.grey.data() + z * n;
    for (int64_t y = 0; y < gap.ny; ++y) {
      for (int64_t x = 0; x < gap.nx; ++x) {
        const int64_t xm = std::max<int64_t>(x - 1, 0), xp = std::min(x + 1, gap.nx - 1);
        const int64_t ym = std::max<int64_t>(y - 1, 0), yp = std::min(y + 1, gap.ny - 1);
        const double gx = xp > xm ? (g[y * gap.nx + xp] - g[y * gap.nx + xm]) / (double(xp - xm) * gap.spacing[0]) : 0;
        const double gy = yp > ym ? (g[yp * gap.nx + x] - g[ym * gap.nx + x]) / (double(yp - ym) * gap.spacing[1]) : 0;
        magnitude[z * n + y * gap.nx + x] = static_cast<float>(std::sqrt(gx * gx + gy * gy));
      }
    }
  }
  double scale = options.gradientScale;
  if (scale <= 0) {
    std::vector<float> sorted = magnitude;
    const auto k = static_cast<size_t>(0.95 * double(sorted.size() - 1));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k), sorted.end());
    scale = sorted[k];
  }
  for (size_t i = 0; i < u.size(); ++i) {
    const float boundary = scale > 0 ? std::min(1.0f, static_cast<float>(magnitude[i] / scale)) : 0.0f;
    u[i] = (1.0f - w) + w * (1.0f - boundary);
  }
}

}  // namespace

std::vector<float> opticalCoefficient(const Gap& gap, const InterpolateOptions& options) {
  std::vector<float> u;
  fillOpticalCoefficient(gap, options, u);
  return u;
}

PottsGapResult solvePottsGap(Gap& gap, const InterpolateOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  PottsGapResult result;
  result.gap.lowerSlice = static_cast<int32_t>(gap.lowerSlice);
  result.gap.upperSlice = static_cast<int32_t>(gap.upperSlice);
  const int64_t m = gap.unknownSlices();
  if (m <= 0) return result;
  initialiseUnknown(gap, options);
  if (options.freezeAgreement) {
    const int64_t n = gap.sliceVoxels();
    const int32_t* lower = gap.slice(0);
    const int32_t* upper = gap.slice(m + 1);
    for (int64_t z = 1; z <= m; ++z) {
      int32_t* out = gap.slice(z);
      for (int64_t i = 0; i < n; ++i) {
        if (lower[i] == upper[i]) out[i] = lower[i];
      }
    }
  }

  std::unique_ptr<Scratch> scratch = acquireScratch();
  const std::vector<float>& coefficient = scratch->coefficient;
  fillOpticalCoefficient(gap, options, scratch->coefficient);
  Lattice& lattice = scratch->lattice;
  fillLattice(lattice, gap, coefficient, options.freezeAgreement);
  fillNeighbours(lattice, gap.spacing, options.neighbourWeighting);

  SweepContext context;
  context.weighted = !coefficient.empty() || options.neighbourWeighting != NeighbourWeighting::kUniform ||
                     options.initFidelity > 0;
  // One integer energy unit in eq. 1's units (mean neighbour weight 1, u <= 1).
  const double energyUnit = context.weighted ? 1.0 / (kDirectionScale * (coefficient.empty() ? 1.0 : 255.0)) : 1.0;
  if (options.initFidelity > 0) {
    lattice.initial = lattice.labels;
    context.fidelity = static_cast<int32_t>(std::lround(options.initFidelity / energyUnit));
  }
  context.globalSliceZ0 = gap.lowerSlice;
  context.nx = gap.nx;
  context.ny = gap.ny;
  const int64_t unknownVoxels = m * std::count(lattice.mobile.begin(), lattice.mobile.end(), uint8_t{1});
  const int tileSize = std::max(options.tileSize, 2);
  const int totalSweeps = options.sweeps + options.maxQuenchSweeps;
  bool converged = options.maxQuenchSweeps == 0;
  for (int s = 0; s < totalSweeps; ++s) {
    const bool quench = s >= options.sweeps;
    const double temperature = quench ? 0.0 : options.temperature;
    context.key = sweepKey(options.seed, static_cast<uint64_t>(s), kSweepPurpose);
    prepareTemperature(context, temperature, energyUnit);
    if (context.useActive && lattice.active.empty()) lattice.active.assign(lattice.labels.size(), 1);
    const Counters counters = sweep(lattice, context, tileSize, kHaveAvx2 && options.vectorKernel);
    SweepStats stats;
    stats.temperature = temperature;
    stats.voxels = unknownVoxels;
    stats.visited = counters.visited;
    stats.proposals = counters.proposals;
    stats.accepted = counters.accepted;
    result.sweeps.push_back(stats);
    if (!quench) {
      ++result.gap.constantSweeps;
      continue;
    }
    ++result.gap.quenchSweeps;
    if (stats.changeRate() < options.quenchThreshold || stats.accepted == 0) {
      converged = true;
      break;
    }
  }
  result.gap.converged = converged;

  for (int64_t z = 1; z <= m; ++z) {
    for (int64_t y = 0; y < gap.ny; ++y) {
      int32_t* row = gap.slice(z) + y * gap.nx;
      for (int64_t x = 0; x < gap.nx; ++x) row[x] = lattice.labels[lattice.index(x, y, z)];
    }
  }
  releaseScratch(std::move(scratch));
  result.gap.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace grainmesh
