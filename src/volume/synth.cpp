#include "grainmesh/volume/synth.hpp"

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

constexpr double kPi = std::numbers::pi;
// Beyond this many boundary widths the optical value is 1 - exp(-8): the
// Voronoi search stops looking for farther bisector planes.
constexpr double kDistanceCapWidths = 4.0;
constexpr int64_t kMaxDimension = int64_t{1} << 20;
constexpr int64_t kMaxSliceVoxels = int64_t{1} << 30;

// ---- counter-based random numbers (splitmix64 finaliser) -------------------
// Every value is a pure function of (seed, stream, index), so results never
// depend on evaluation order or thread count.
uint64_t mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

uint64_t hash3(uint64_t seed, uint64_t stream, uint64_t index) {
  return mix64(mix64(mix64(seed) ^ (stream * 0xd1b54a32d192ed03ULL)) ^ index);
}

// Uniform in [0, 1) with 53 random bits.
double unitInterval(uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }

enum Stream : uint64_t { kSeedX = 1, kSeedY = 2, kSeedZ = 3, kNoiseA = 4, kNoiseB = 5 };

// Standard normal deviate for voxel `index` (Box-Muller on two hashed uniforms).
double gaussianNoise(uint64_t seed, uint64_t index) {
  const double u1 = 1.0 - unitInterval(hash3(seed, kNoiseA, index));  // (0, 1]
  const double u2 = unitInterval(hash3(seed, kNoiseB, index));
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

// ---- options ------------------------------------------------------------------

Dims resolveDims(const SynthOptions& options) {
  const Dims& d = options.dims;
  if (d.nx == 0 && d.ny == 0 && d.nz == 0) return synthDefaultDims(options.shape);
  if (d.nx <= 0 || d.ny <= 0 || d.nz <= 0) {
    throw ConfigError(fmt::format("synth: size {}x{}x{} has a zero or negative extent; expected positive "
                                  "XxYxZ (or all zero for the {} default)",
                                  d.nx, d.ny, d.nz, synthShapeName(options.shape)));
  }
  if (d.nx > kMaxDimension || d.ny > kMaxDimension || d.nz > kMaxDimension ||
      d.nx * d.ny > kMaxSliceVoxels) {
    throw ConfigError(fmt::format("synth: size {}x{}x{} is too large (at most {} voxels per axis and {} per "
                                  "slice)",
                                  d.nx, d.ny, d.nz, kMaxDimension, kMaxSliceVoxels));
  }
  return d;
}

void validate(const SynthOptions& options, const Dims& dims) {
  static const char* axis = "xyz";
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(options.spacing[i]) || options.spacing[i] <= 0) {
      throw ConfigError(fmt::format("synth: spacing along {} is {}; expected a positive number", axis[i],
                                    options.spacing[i]));
    }
  }
  if (options.shape == SynthShape::kVoronoi) {
    if (options.grains < 1) {
      throw ConfigError(fmt::format("synth: grains is {}; expected at least 1", options.grains));
    }
    const int64_t limit = std::min<int64_t>(dims.voxels(), std::numeric_limits<int32_t>::max());
    if (options.grains > limit) {
      throw ConfigError(fmt::format("synth: grains is {}; expected at most {} (the voxel count of {}x{}x{})",
                                    options.grains, limit, dims.nx, dims.ny, dims.nz));
    }
  }
  if (options.keepEvery < 0) {
    throw ConfigError(fmt::format("synth: keep-every is {}; expected 0 (no sparse output) or at least 1",
                                  options.keepEvery));
  }
  if (options.optical) {
    if (!std::isfinite(options.opticalNoise) || options.opticalNoise < 0) {
      throw ConfigError(fmt::format("synth: optical noise sigma is {}; expected a number >= 0",
                                    options.opticalNoise));
    }
    if (!std::isfinite(options.boundaryWidth) || options.boundaryWidth <= 0) {
      throw ConfigError(fmt::format("synth: boundary width is {}; expected a positive number",
                                    options.boundaryWidth));
    }
  }
}

// ---- shapes ---------------------------------------------------------------------

// A block of voxels [x0, x1) x [y0, y1) x [z0, z1).
struct Tile {
  int64_t x0, x1, y0, y1, z0, z1;
};

// Labels and boundary distances of a tile, x fastest then y then z.
// `distance` is null when no optical volume is wanted.
class Field {
 public:
  virtual ~Field() = default;
  virtual void evaluate(const Tile& tile, int32_t* labels, double* distance) const = 0;
  // Labels lie in [0, labelCount()).
  virtual int64_t labelCount() const = 0;
};

// Shapes given voxel by voxel by a closed form `at(x, y, z, label, distance)`.
template <class Derived>
class VoxelField : public Field {
 public:
  void evaluate(const Tile& t, int32_t* labels, double* distance) const override {
    const auto& self = static_cast<const Derived&>(*this);
    size_t i = 0;
    double unused = 0.0;
    for (int64_t z = t.z0; z < t.z1; ++z) {
      for (int64_t y = t.y0; y < t.y1; ++y) {
        for (int64_t x = t.x0; x < t.x1; ++x, ++i) {
          self.at(static_cast<double>(x), static_cast<double>(y), static_cast<double>(z), labels[i],
                  distance ? distance[i] : unused);
        }
      }
    }
  }
};

double centre(int64_t n) { return 0.5 * static_cast<double>(n - 1); }

// Fig. 7: a ball in a box.
class SphereField final : public VoxelField<SphereField> {
 public:
  explicit SphereField(const Dims& d)
      : cx_(centre(d.nx)), cy_(centre(d.ny)), cz_(centre(d.nz)),
        radius_(9.9 / 32.0 * static_cast<double>(std::min({d.nx, d.ny, d.nz}))) {}
  int64_t labelCount() const override { return 2; }
  void at(double x, double y, double z, int32_t& label, double& distance) const {
    const double r2 = (x - cx_) * (x - cx_) + (y - cy_) * (y - cy_) + (z - cz_) * (z - cz_);
    label = r2 <= radius_ * radius_ ? 1 : 0;
    distance = std::abs(std::sqrt(r2) - radius_);
  }

 private:
  double cx_, cy_, cz_, radius_;
};

// Fig. 8 / Fig. 3: two boxes split at x = nx/2, a ball centred on the top face
// on the split plane (layout in synth.hpp).
class SphereBoxesField final : public VoxelField<SphereBoxesField> {
 public:
  explicit SphereBoxesField(const Dims& d)
      : split_(d.nx / 2), planeX_(static_cast<double>(d.nx / 2) - 0.5), cy_(centre(d.ny)),
        cz_(static_cast<double>(d.nz) - 0.5), radius_(0.25 * static_cast<double>(std::min({d.nx, d.ny, d.nz}))) {}
  int64_t labelCount() const override { return 3; }
  void at(double x, double y, double z, int32_t& label, double& distance) const {
    const double dx = x - planeX_;
    const double inPlane2 = (y - cy_) * (y - cy_) + (z - cz_) * (z - cz_);
    const double r = std::sqrt(dx * dx + inPlane2);
    label = r <= radius_ ? 2 : (x < static_cast<double>(split_) ? 0 : 1);
    // The 0|1 facet is the split plane outside the ball's disk.
    const double inPlane = std::sqrt(inPlane2);
    const double toPlaneFacet =
        inPlane >= radius_ ? std::abs(dx) : std::sqrt(dx * dx + (radius_ - inPlane) * (radius_ - inPlane));
    distance = std::min(std::abs(r - radius_), toPlaneFacet);
  }

 private:
  int64_t split_;
  double planeX_, cy_, cz_, radius_;
};

// Fig. 4: five regions spiralling in z; boundaries move by about r*dtheta per
// slice near the axis and dtheta/k on the outer arms.
class SpiralField final : public VoxelField<SpiralField> {
 public:
  explicit SpiralField(const Dims& d)
      : cx_(centre(d.nx)), cy_(centre(d.ny)),
        k_(2.0 * kPi / (5.0 * std::max(1.0, static_cast<double>(std::min(d.nx, d.ny)) / 10.0))),
        turnsPerSlice_(2.0 / static_cast<double>(d.nz)) {}
  int64_t labelCount() const override { return kRegions; }
  void at(double x, double y, double z, int32_t& label, double& distance) const {
    const double dx = x - cx_, dy = y - cy_;
    const double r = std::sqrt(dx * dx + dy * dy);
    const double theta = std::atan2(dy, dx);
    const double phase = (theta - k_ * r) / (2.0 * kPi) + z * turnsPerSlice_;
    const double bands = kRegions * (phase - std::floor(phase));  // in [0, 5]
    label = std::clamp(static_cast<int32_t>(bands), 0, kRegions - 1);
    if (r < 1e-9) {
      distance = 0.0;  // the axis, where all five regions meet
      return;
    }
    // Distance in phase to the nearest band edge over the phase gradient.
    const double toEdge = std::min(bands - std::floor(bands), std::floor(bands) + 1.0 - bands) / kRegions;
    const double gradient2 = (k_ * k_ + 1.0 / (r * r)) / (4.0 * kPi * kPi) + turnsPerSlice_ * turnsPerSlice_;
    distance = toEdge / std::sqrt(gradient2);
  }

 private:
  static constexpr int32_t kRegions = 5;
  double cx_, cy_, k_, turnsPerSlice_;
};

// Voronoi polycrystal. Coordinates are physical, in units of the smallest
// spacing. Seeds are binned in a grid of about one seed per cell; each tile
// gathers the seeds that can matter for any of its voxels, then every voxel
// scans them in order of their distance to the tile.
class VoronoiField final : public Field {
 public:
  VoronoiField(const SynthOptions& options, const Dims& dims, double distanceCap) : cap_(distanceCap) {
    const double smallest = std::min({options.spacing[0], options.spacing[1], options.spacing[2]});
    const int64_t n[3] = {dims.nx, dims.ny, dims.nz};
    double volume = 1.0;
    for (int a = 0; a < 3; ++a) {
      scale_[a] = options.spacing[a] / smallest;
      low_[a] = -0.5 * scale_[a];
      extent_[a] = static_cast<double>(n[a]) * scale_[a];
      volume *= extent_[a];
    }
    const int64_t count = options.grains;
    seeds_.resize(static_cast<size_t>(count));
    for (int64_t i = 0; i < count; ++i) {
      for (int a = 0; a < 3; ++a) {
        const double u = unitInterval(hash3(options.seed, kSeedX + a, static_cast<uint64_t>(i)));
        seeds_[i][a] = std::min(low_[a] + u * extent_[a], low_[a] + extent_[a]);
      }
    }
    // Bucket grid: cells of about the mean seed spacing.
    const double cellSize = std::cbrt(volume / static_cast<double>(count));
    for (int a = 0; a < 3; ++a) {
      cells_[a] = std::clamp<int64_t>(static_cast<int64_t>(extent_[a] / cellSize), 1, 1 << 12);
      cellSize_[a] = extent_[a] / static_cast<double>(cells_[a]);
    }
    smallestCell_ = std::min({cellSize_[0], cellSize_[1], cellSize_[2]});
    const int64_t cellCount = cells_[0] * cells_[1] * cells_[2];
    cellStart_.assign(static_cast<size_t>(cellCount + 1), 0);
    std::vector<int64_t> cellOfSeed(static_cast<size_t>(count));
    for (int64_t i = 0; i < count; ++i) {
      cellOfSeed[i] = cellIndex(cellCoordinate(0, seeds_[i][0]), cellCoordinate(1, seeds_[i][1]),
                                cellCoordinate(2, seeds_[i][2]));
      ++cellStart_[cellOfSeed[i] + 1];
    }
    for (int64_t c = 0; c < cellCount; ++c) cellStart_[c + 1] += cellStart_[c];
    cellSeeds_.resize(static_cast<size_t>(count));
    std::vector<int64_t> fill(cellStart_.begin(), cellStart_.end() - 1);
    for (int64_t i = 0; i < count; ++i) cellSeeds_[fill[cellOfSeed[i]]++] = static_cast<int32_t>(i);
  }

  int64_t labelCount() const override { return static_cast<int64_t>(seeds_.size()); }

  std::vector<std::array<double, 3>> seedsInGridCoordinates() const {
    std::vector<std::array<double, 3>> out(seeds_.size());
    for (size_t i = 0; i < seeds_.size(); ++i) {
      for (int a = 0; a < 3; ++a) out[i][a] = seeds_[i][a] / scale_[a];
    }
    return out;
  }

  void evaluate(const Tile& t, int32_t* labels, double* distance) const override {
    const std::array<double, 3> lo{t.x0 * scale_[0], t.y0 * scale_[1], t.z0 * scale_[2]};
    const std::array<double, 3> hi{(t.x1 - 1) * scale_[0], (t.y1 - 1) * scale_[1], (t.z1 - 1) * scale_[2]};
    std::vector<Candidate> candidates = gather(lo, hi, distance ? cap_ : 0.0);

    size_t i = 0;
    for (int64_t z = t.z0; z < t.z1; ++z) {
      const double pz = z * scale_[2];
      for (int64_t y = t.y0; y < t.y1; ++y) {
        const double py = y * scale_[1];
        for (int64_t x = t.x0; x < t.x1; ++x, ++i) {
          const double px = x * scale_[0];
          // Nearest seed; candidates are sorted by their distance to the tile,
          // a lower bound of their distance to this voxel.
          double best2 = std::numeric_limits<double>::infinity();
          size_t best = 0;
          for (size_t c = 0; c < candidates.size(); ++c) {
            const Candidate& s = candidates[c];
            if (s.toTile2 > best2) break;
            const double d2 = square(px - s.x) + square(py - s.y) + square(pz - s.z);
            if (d2 < best2 || (d2 == best2 && s.index < candidates[best].index)) {
              best2 = d2;
              best = c;
            }
          }
          labels[i] = candidates[best].index;
          if (!distance) continue;
          // Distance to the cell's boundary = the nearest bisector plane
          // (the cell is convex). A plane to seed j is at least (d_j - d_1)/2
          // away, which bounds the scan.
          const Candidate& own = candidates[best];
          const double d1 = std::sqrt(best2);
          double toBoundary = cap_;
          for (size_t c = 0; c < candidates.size(); ++c) {
            const Candidate& s = candidates[c];
            const double reach = d1 + 2.0 * toBoundary;
            if (s.toTile2 >= reach * reach) break;
            if (c == best) continue;
            const double separation2 = square(s.x - own.x) + square(s.y - own.y) + square(s.z - own.z);
            if (separation2 <= 0.0) continue;  // coincident seeds share no plane
            const double d2 = square(px - s.x) + square(py - s.y) + square(pz - s.z);
            toBoundary = std::min(toBoundary, (d2 - best2) / (2.0 * std::sqrt(separation2)));
          }
          distance[i] = std::max(0.0, toBoundary);
        }
      }
    }
  }

 private:
  struct Candidate {
    double x, y, z;
    double toTile2;  // squared distance from the seed to the tile's box
    int32_t index;
  };

  static double square(double v) { return v * v; }

  int64_t cellCoordinate(int axis, double position) const {
    const auto c = static_cast<int64_t>(std::floor((position - low_[axis]) / cellSize_[axis]));
    return std::clamp<int64_t>(c, 0, cells_[axis] - 1);
  }
  int64_t cellIndex(int64_t cx, int64_t cy, int64_t cz) const { return (cz * cells_[1] + cy) * cells_[0] + cx; }

  // Every seed whose distance to the box [lo, hi] is at most U + 2*cap, U
  // being the smallest distance within which every voxel of the box surely
  // has a seed. Rings of cells grow until they cannot hold such a seed.
  std::vector<Candidate> gather(const std::array<double, 3>& lo, const std::array<double, 3>& hi,
                                double cap) const {
    int64_t c0[3], c1[3];
    for (int a = 0; a < 3; ++a) {
      c0[a] = cellCoordinate(a, lo[a]);
      c1[a] = cellCoordinate(a, hi[a]);
    }
    std::vector<Candidate> found;
    double bound2 = std::numeric_limits<double>::infinity();  // U^2
    for (int64_t ring = 0;; ++ring) {
      int64_t r0[3], r1[3];
      bool grew = ring == 0;
      for (int a = 0; a < 3; ++a) {
        r0[a] = std::max<int64_t>(0, c0[a] - ring);
        r1[a] = std::min<int64_t>(cells_[a] - 1, c1[a] + ring);
        grew = grew || c0[a] - ring >= 0 || c1[a] + ring <= cells_[a] - 1;
      }
      if (!grew) break;  // the ring lies wholly outside the grid
      for (int64_t cz = r0[2]; cz <= r1[2]; ++cz) {
        const bool zOnRing = cz == c0[2] - ring || cz == c1[2] + ring;
        for (int64_t cy = r0[1]; cy <= r1[1]; ++cy) {
          const bool yOnRing = zOnRing || cy == c0[1] - ring || cy == c1[1] + ring;
          for (int64_t cx = r0[0]; cx <= r1[0]; ++cx) {
            // Only the shell of this ring; inner cells were visited before.
            if (ring > 0 && !yOnRing && cx != c0[0] - ring && cx != c1[0] + ring) {
              cx = c1[0] + ring - 1;  // skip to the far side of the shell
              continue;
            }
            const int64_t cell = cellIndex(cx, cy, cz);
            for (int64_t k = cellStart_[cell]; k < cellStart_[cell + 1]; ++k) {
              const int32_t index = cellSeeds_[k];
              const auto& s = seeds_[index];
              double near2 = 0.0, far2 = 0.0;
              for (int a = 0; a < 3; ++a) {
                near2 += square(std::max({0.0, lo[a] - s[a], s[a] - hi[a]}));
                far2 += square(std::max(std::abs(s[a] - lo[a]), std::abs(s[a] - hi[a])));
              }
              bound2 = std::min(bound2, far2);
              found.push_back({s[0], s[1], s[2], near2, index});
            }
          }
        }
      }
      // Cells of the next ring are at least ring * cell size from the box.
      if (std::isfinite(bound2)) {
        const double reach = std::sqrt(bound2) + 2.0 * cap;
        const double gap = static_cast<double>(ring) * smallestCell_;
        if (gap > reach) break;
      }
    }
    const double reach = std::sqrt(bound2) + 2.0 * cap;
    const double reach2 = reach * reach;
    std::erase_if(found, [&](const Candidate& c) { return c.toTile2 > reach2; });
    std::sort(found.begin(), found.end(), [](const Candidate& a, const Candidate& b) {
      return a.toTile2 != b.toTile2 ? a.toTile2 < b.toTile2 : a.index < b.index;
    });
    return found;
  }

  double cap_;
  std::array<double, 3> scale_{}, low_{}, extent_{}, cellSize_{};
  int64_t cells_[3] = {1, 1, 1};
  double smallestCell_ = 1.0;
  std::vector<std::array<double, 3>> seeds_;
  std::vector<int64_t> cellStart_;
  std::vector<int32_t> cellSeeds_;
};

std::unique_ptr<Field> makeField(const SynthOptions& options, const Dims& dims) {
  switch (options.shape) {
    case SynthShape::kSphere:
      return std::make_unique<SphereField>(dims);
    case SynthShape::kSphereBoxes:
      return std::make_unique<SphereBoxesField>(dims);
    case SynthShape::kSpiral:
      return std::make_unique<SpiralField>(dims);
    case SynthShape::kVoronoi:
      return std::make_unique<VoronoiField>(options, dims, kDistanceCapWidths * options.boundaryWidth);
  }
  throw Error("synth: unknown shape");
}

// ---- slab streaming ---------------------------------------------------------

struct Slab {
  int64_t z0 = 0, z1 = 0;
  std::vector<int32_t> labels;
  std::vector<float> optical;
};

class SlabGenerator {
 public:
  SlabGenerator(const SynthOptions& options, const Dims& dims)
      : options_(options), dims_(dims), field_(makeField(options, dims)),
        present_(static_cast<size_t>(field_->labelCount())) {
    for (auto& flag : present_) flag.store(0, std::memory_order_relaxed);
  }

  void fill(Slab& slab, int64_t z0, int64_t z1) const {
    const int64_t sliceVoxels = dims_.sliceVoxels();
    slab.z0 = z0;
    slab.z1 = z1;
    slab.labels.resize(static_cast<size_t>((z1 - z0) * sliceVoxels));
    slab.optical.resize(options_.optical ? slab.labels.size() : 0);
    const int64_t tilesX = (dims_.nx + kTileXY - 1) / kTileXY;
    const int64_t tilesY = (dims_.ny + kTileXY - 1) / kTileXY;
    const int64_t tilesZ = (z1 - z0 + kTileZ - 1) / kTileZ;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, tilesX * tilesY * tilesZ), [&](const auto& range) {
      std::vector<int32_t> labels(kTileXY * kTileXY * kTileZ);
      std::vector<double> distance(options_.optical ? labels.size() : 0);
      for (int64_t t = range.begin(); t != range.end(); ++t) {
        const int64_t tx = t % tilesX, ty = (t / tilesX) % tilesY, tz = t / (tilesX * tilesY);
        const Tile tile{tx * kTileXY, std::min(dims_.nx, (tx + 1) * kTileXY),
                        ty * kTileXY, std::min(dims_.ny, (ty + 1) * kTileXY),
                        z0 + tz * kTileZ, std::min(z1, z0 + (tz + 1) * kTileZ)};
        field_->evaluate(tile, labels.data(), options_.optical ? distance.data() : nullptr);
        store(tile, slab, labels, distance);
      }
    });
  }

  int64_t regions() const {
    int64_t count = 0;
    for (const auto& flag : present_) count += flag.load(std::memory_order_relaxed);
    return count;
  }

 private:
  static constexpr int64_t kTileXY = 8;
  static constexpr int64_t kTileZ = 4;

  void store(const Tile& tile, Slab& slab, const std::vector<int32_t>& labels,
             const std::vector<double>& distance) const {
    const double width = options_.boundaryWidth;
    const double sigma = options_.opticalNoise;
    int32_t lastMarked = -1;
    size_t i = 0;
    for (int64_t z = tile.z0; z < tile.z1; ++z) {
      for (int64_t y = tile.y0; y < tile.y1; ++y) {
        const int64_t row = ((z - slab.z0) * dims_.ny + y) * dims_.nx;
        for (int64_t x = tile.x0; x < tile.x1; ++x, ++i) {
          const int32_t label = labels[i];
          slab.labels[row + x] = label;
          if (label != lastMarked) {
            auto& flag = present_[label];
            if (flag.load(std::memory_order_relaxed) == 0) flag.store(1, std::memory_order_relaxed);
            lastMarked = label;
          }
          if (!options_.optical) continue;
          const double d = distance[i];
          double grey = 1.0 - std::exp(-d * d / (2.0 * width * width));
          if (sigma > 0) {
            const auto voxel = static_cast<uint64_t>((z * dims_.ny + y) * dims_.nx + x);
            grey += sigma * gaussianNoise(options_.seed, voxel);
          }
          // 16-bit grey levels, as from a real camera; also lets the writers compress.
          slab.optical[row + x] = static_cast<float>(std::round(std::clamp(grey, 0.0, 1.0) * 65536.0) / 65536.0);
        }
      }
    }
  }

  const SynthOptions& options_;
  Dims dims_;
  std::unique_ptr<Field> field_;
  mutable std::vector<std::atomic<uint8_t>> present_;
};

void writeSlab(const Slab& slab, const Dims& dims, bool optical, VolumeWriter& truth, VolumeWriter* sparse,
               const VolumeHeader& sparseHeader, const std::vector<int32_t>& unknownSlice) {
  const auto n = static_cast<size_t>(dims.sliceVoxels());
  for (int64_t z = slab.z0; z < slab.z1; ++z) {
    const size_t offset = static_cast<size_t>(z - slab.z0) * n;
    const std::span<const int32_t> labels(slab.labels.data() + offset, n);
    truth.writeLabels(z, labels);
    std::span<const float> grey;
    if (optical) {
      grey = std::span<const float>(slab.optical.data() + offset, n);
      truth.writeOptical(z, grey);
    }
    if (sparse) {
      sparse->writeLabels(z, sparseHeader.isKnown(z) ? labels : std::span<const int32_t>(unknownSlice));
      if (optical) sparse->writeOptical(z, grey);
    }
  }
}

}  // namespace

SynthShape parseSynthShape(std::string_view name) {
  for (SynthShape shape : {SynthShape::kSphere, SynthShape::kSphereBoxes, SynthShape::kSpiral, SynthShape::kVoronoi}) {
    if (name == synthShapeName(shape)) return shape;
  }
  throw ConfigError(fmt::format("synth: unknown shape '{}'; expected sphere, sphere-boxes, spiral or voronoi", name));
}

std::string_view synthShapeName(SynthShape shape) {
  switch (shape) {
    case SynthShape::kSphere:
      return "sphere";
    case SynthShape::kSphereBoxes:
      return "sphere-boxes";
    case SynthShape::kSpiral:
      return "spiral";
    case SynthShape::kVoronoi:
      return "voronoi";
  }
  return "unknown";
}

Dims synthDefaultDims(SynthShape shape) {
  switch (shape) {
    case SynthShape::kSphere:
      return {32, 32, 32};
    case SynthShape::kSphereBoxes:
      return {64, 64, 64};
    case SynthShape::kSpiral:
      return {128, 128, 128};
    case SynthShape::kVoronoi:
      return {128, 128, 64};
  }
  return {};
}

std::vector<int32_t> sparseKnownSlices(int64_t nz, int keepEvery) {
  if (keepEvery < 1) throw ConfigError(fmt::format("synth: keep-every is {}; expected at least 1", keepEvery));
  std::vector<int32_t> known;
  for (int64_t z = 0; z < nz; z += keepEvery) known.push_back(static_cast<int32_t>(z));
  if (nz > 0 && known.back() != nz - 1) known.push_back(static_cast<int32_t>(nz - 1));
  return known;
}

VolumeHeader synthHeader(const SynthOptions& options) {
  const Dims dims = resolveDims(options);
  validate(options, dims);
  VolumeHeader header;
  header.dims = dims;
  header.spacing = options.spacing;
  header.hasOptical = options.optical;
  header.knownSlices.resize(static_cast<size_t>(dims.nz));
  for (int64_t z = 0; z < dims.nz; ++z) header.knownSlices[z] = static_cast<int32_t>(z);
  return header;
}

VolumeHeader synthSparseHeader(const SynthOptions& options) {
  VolumeHeader header = synthHeader(options);
  header.knownSlices = sparseKnownSlices(header.dims.nz, options.keepEvery);
  return header;
}

std::filesystem::path synthSparsePath(const std::filesystem::path& truthPath) {
  return truthPath.parent_path() /
         (truthPath.stem().string() + ".sparse" + truthPath.extension().string());
}

std::vector<std::array<double, 3>> voronoiSeeds(const SynthOptions& options) {
  SynthOptions voronoi = options;
  voronoi.shape = SynthShape::kVoronoi;
  const Dims dims = resolveDims(voronoi);
  validate(voronoi, dims);
  return VoronoiField(voronoi, dims, 0.0).seedsInGridCoordinates();
}

SynthResult synthesize(const SynthOptions& options, VolumeWriter& truth, VolumeWriter* sparse,
                       ProgressSink& progress) {
  const auto start = std::chrono::steady_clock::now();
  SynthResult result;
  result.header = synthHeader(options);
  if (sparse) {
    if (options.keepEvery < 1) {
      throw ConfigError("synth: a sparse output needs keep-every >= 1");
    }
    result.sparseHeader = synthSparseHeader(options);
  }
  const Dims dims = result.header.dims;
  result.voxels = dims.voxels();

  const SlabGenerator generator(options, dims);
  // Slabs of up to 8 slices and ~4M voxels keep memory flat for any size.
  const int64_t slabSlices = std::clamp<int64_t>((int64_t{1} << 22) / dims.sliceVoxels(), 1, 8);
  const int64_t slabCount = (dims.nz + slabSlices - 1) / slabSlices;
  const std::vector<int32_t> unknownSlice(sparse ? static_cast<size_t>(dims.sliceVoxels()) : 0, kUnknownLabel);

  progress.begin(fmt::format("synth {}", synthShapeName(options.shape)), dims.nz);
  // Double buffering: the next slab is computed in parallel while this
  // thread streams the current one into the writers (writers are not
  // thread-safe, so only this thread calls them, in slice order).
  Slab slabs[2];
  tbb::task_group group;
  auto slabRange = [&](int64_t s) { return std::pair{s * slabSlices, std::min(dims.nz, (s + 1) * slabSlices)}; };
  {
    const auto [z0, z1] = slabRange(0);
    generator.fill(slabs[0], z0, z1);
  }
  for (int64_t s = 0; s < slabCount; ++s) {
    if (s + 1 < slabCount) {
      group.run([&, s] {
        const auto [z0, z1] = slabRange(s + 1);
        generator.fill(slabs[(s + 1) % 2], z0, z1);
      });
    }
    try {
      writeSlab(slabs[s % 2], dims, options.optical, truth, sparse, result.sparseHeader, unknownSlice);
    } catch (...) {
      group.cancel();
      try {
        group.wait();
      } catch (...) {
      }
      throw;
    }
    group.wait();
    progress.update(slabRange(s).second);
  }
  progress.end();

  result.regions = generator.regions();
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace grainmesh
