#pragma once
// The positions a surface may hold (docs/formats.md, "Positions"). Extraction
// snaps every vertex to them and the simplifier every target before it tests
// it, so each delivered file stores the positions the tests saw: float32
// values (DREAM.3D, float PLY, unquantised Draco), or the points of one Draco
// quantisation grid, which a quantised surface.drc then decodes exactly.
#include <array>
#include <cstdint>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

struct PositionGrid {
  enum class Kind {
    kAnyDouble,  // no rounding (tests of the simplifier's own arithmetic)
    kFloat32,    // every float32 value
    kDraco,      // origin + q * step per axis, 0 <= q < 2^bits
  };
  Kind kind = Kind::kFloat32;
  // kDraco: step is a power of two and origin a multiple of it, with
  // |origin| + 2^bits steps below 2^24 steps, so every grid point is a float32
  // value and Draco's float dequantisation (q * (range / (2^bits - 1)) +
  // origin, range = step * (2^bits - 1)) reproduces it exactly.
  int bits = 0;
  std::array<double, 3> origin{};
  double step = 0;

  // The nearest allowed position (kDraco: clamped to the grid's box).
  Vec3 snapped(const Vec3& p) const;
  // kDraco: the range Draco's explicit quantisation takes.
  double range() const;
};

// The Draco grid of at most `bits` (1..24) bits that covers the box [lo, hi]:
// the smallest power-of-two step whose 2^bits - 1 steps span it while every
// grid point stays a float32 value (near 2^24 steps that takes fewer bits).
// Throws ConfigError when bits is out of range or no grid covers the box.
PositionGrid dracoGridCovering(const Vec3& lo, const Vec3& hi, int bits);

// The fewest bits (at most 24) whose grid over [lo, hi] has a step of at most
// `step`; 0 when even 24 bits do not reach it.
int dracoGridBitsFor(const Vec3& lo, const Vec3& hi, double step);

}  // namespace grainmesh
