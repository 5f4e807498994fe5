#include "grainmesh/mesh/position_grid.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "grainmesh/errors.hpp"

namespace grainmesh {

namespace {

constexpr int kMaxDracoGridBits = 24;  // float32's significand
constexpr double kFloat32Integers = 16777216.0;  // 2^24

}  // namespace

Vec3 PositionGrid::snapped(const Vec3& p) const {
  switch (kind) {
    case Kind::kAnyDouble:
      return p;
    case Kind::kFloat32:
      return roundedToFloat32(p);
    case Kind::kDraco:
      break;
  }
  const double last = std::ldexp(1.0, bits) - 1;
  Vec3 result{};
  for (int k = 0; k < 3; ++k) {
    const double q = std::clamp(std::nearbyint((p[k] - origin[k]) / step), 0.0, last);
    result[k] = origin[k] + q * step;  // exact: both are multiples of step below 2^24 steps
  }
  return result;
}

double PositionGrid::range() const { return step * (std::ldexp(1.0, bits) - 1); }

namespace {

// The grid of `bits` over [lo, hi], or none when no power-of-two step works.
std::optional<PositionGrid> gridCovering(const Vec3& lo, const Vec3& hi, int bits) {
  const double last = std::ldexp(1.0, bits) - 1;
  double magnitude = 0, extent = 0;
  for (int k = 0; k < 3; ++k) {
    if (!(std::isfinite(lo[k]) && std::isfinite(hi[k]) && lo[k] <= hi[k])) {
      throw ConfigError(fmt::format("Draco grid over an invalid box (axis {}: {} .. {})", k, lo[k], hi[k]));
    }
    extent = std::max(extent, hi[k] - lo[k]);
    magnitude = std::max({magnitude, std::abs(lo[k]), std::abs(hi[k])});
  }
  // From below the smallest step that could work, a power of two at a time:
  // the box must fit in 2^bits - 1 steps from an origin rounded down to the
  // step, and every grid point must stay within 2^24 steps of 0. Beyond
  // twice the box's magnitude the origin is -step or 0: then two or more bits
  // always fit and one bit never will (a box across 0).
  const double smallest = std::max({extent / last, magnitude / kFloat32Integers, 1e-300});
  const int largest = std::ilogb(std::max(extent, magnitude) + 1e-300) + 2;
  for (int exponent = std::ilogb(smallest) - 1; exponent <= largest; ++exponent) {
    const double step = std::ldexp(1.0, exponent);
    PositionGrid grid{.kind = PositionGrid::Kind::kDraco, .bits = bits, .origin = {}, .step = step};
    bool fits = true;
    for (int k = 0; k < 3 && fits; ++k) {
      const double first = std::floor(lo[k] / step);
      grid.origin[k] = first * step;
      fits = (first + last) * step >= hi[k] && std::abs(first) <= kFloat32Integers &&
             std::abs(first + last) <= kFloat32Integers;
    }
    if (fits) return grid;
  }
  return std::nullopt;
}

void checkBits(int bits) {
  if (bits < 1 || bits > kMaxDracoGridBits) {
    throw ConfigError(fmt::format("Draco grid of {} bits: expected 1..{} (float32 holds 24 significant bits)", bits,
                                  kMaxDracoGridBits));
  }
}

}  // namespace

PositionGrid dracoGridCovering(const Vec3& lo, const Vec3& hi, int bits) {
  checkBits(bits);
  // Near 2^24 steps the float32 limit can force a coarser step on more
  // bits: the finest grid of at most `bits` (the fewest bits among equals).
  std::optional<PositionGrid> finest;
  for (int fewer = 1; fewer <= bits; ++fewer) {
    const auto grid = gridCovering(lo, hi, fewer);
    if (grid && (!finest || grid->step < finest->step)) finest = grid;
  }
  if (finest) return *finest;
  throw ConfigError(fmt::format("no Draco grid of {} bit(s) covers the box ({:g}, {:g}, {:g}) .. ({:g}, {:g}, {:g})",
                                bits, lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]));
}

int dracoGridBitsFor(const Vec3& lo, const Vec3& hi, double step) {
  for (int bits = 1; bits <= kMaxDracoGridBits; ++bits) {
    const auto grid = gridCovering(lo, hi, bits);
    if (grid && grid->step <= step) return bits;
  }
  return 0;
}

}  // namespace grainmesh
