#pragma once
// Counter-based random numbers for the interpolation: a value depends only on
// (seed, sweep, purpose) and the global voxel index, never on which thread or
// tile computes it, so results are bit-identical for any scheduling.
#include <cstdint>

namespace grainmesh {

// The splitmix64 finaliser: a bijective 64-bit mix with full avalanche.
inline uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Key of one (seed, sweep, purpose) stream.
inline uint64_t sweepKey(uint64_t seed, uint64_t sweep, uint64_t purpose) {
  return mix64(mix64(seed ^ 0x6a09e667f3bcc909ULL) + sweep * 0x9e3779b97f4a7c15ULL +
               purpose * 0xd1b54a32d192ed03ULL);
}

// 64 random bits for one voxel of one stream.
inline uint64_t voxelRandom(uint64_t key, uint64_t voxelIndex) {
  return mix64(key + voxelIndex * 0x9e3779b97f4a7c15ULL);
}

}  // namespace grainmesh
