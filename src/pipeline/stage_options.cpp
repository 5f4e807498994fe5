#include "grainmesh/pipeline/stage_options.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "grainmesh/errors.hpp"

namespace grainmesh {

InterpolateOptions interpolateOptionsFromConfig(const Config& config) {
  InterpolateOptions options;
  options.method = parseInterpolationMethod(config.getString("interpolate.method"));
  options.temperature = config.getFloat("interpolate.temperature");
  options.sweeps = static_cast<int>(config.getInt("interpolate.sweeps"));
  options.quenchThreshold = config.getFloat("interpolate.quench_threshold");
  options.maxQuenchSweeps = static_cast<int>(config.getInt("interpolate.max_quench_sweeps"));
  options.init = parsePottsInit(config.getString("interpolate.init"));
  options.freezeAgreement = config.getBool("interpolate.freeze_agreement");
  options.initFidelity = config.getFloat("interpolate.init_fidelity");
  options.neighbourWeighting = parseNeighbourWeighting(config.getString("interpolate.neighbours"));
  options.optical = parseOpticalMode(config.getString("interpolate.optical"));
  options.opticalWeight = config.getFloat("interpolate.optical_weight");
  options.gradientScale = config.getFloat("interpolate.gradient_scale");
  options.distanceMargin = static_cast<int>(config.getInt("interpolate.distance_margin"));
  options.seed = static_cast<uint64_t>(config.getInt("interpolate.seed"));
  options.tileSize = static_cast<int>(config.getInt("interpolate.tile_size"));
  validateInterpolateOptions(options);
  return options;
}

SimplifyOptions simplifyOptionsFromConfig(const Config& config) {
  SimplifyOptions options;
  options.smoothing = config.getBool("simplify.smoothing");
  options.smoothNeighbours = config.getBool("simplify.smooth_neighbours");
  options.fallbackPlacements = config.getBool("simplify.fallback_placements");
  options.minSmoothingStep = config.getFloat("simplify.min_smoothing_step");
  options.minTriangleQuality = config.getFloat("simplify.min_triangle_quality");
  options.finalSweeps = static_cast<int>(config.getInt("simplify.final_sweeps"));
  return options;
}

PositionGrid positionGridFromConfig(const Config& config, const VolumeHeader& header) {
  const int64_t bits = config.getInt("output.draco_quantization_bits");
  if (bits < -1 || bits > 24) {
    throw ConfigError(fmt::format("output.draco_quantization_bits = {}: expected -1 (automatic), 0 (none: float32) "
                                  "or 1..24",
                                  bits));
  }
  if (bits == 0 || !config.getBool("output.draco")) return {};
  // The padded domain: the void layer around the volume holds the outermost
  // domain vertices, and every surface vertex stays inside their box.
  Vec3 lo{}, hi{};
  const std::array<int64_t, 3> counts{header.dims.nx, header.dims.ny, header.dims.nz};
  for (int k = 0; k < 3; ++k) {
    lo[k] = header.origin[k] - header.spacing[k];
    hi[k] = header.origin[k] + header.spacing[k] * static_cast<double>(counts[k]);
  }
  const double spacing = *std::min_element(header.spacing.begin(), header.spacing.end());
  if (bits == -1) {
    const int automatic = dracoGridBitsFor(lo, hi, spacing / kAutomaticGridFraction);
    return automatic > 0 ? dracoGridCovering(lo, hi, automatic) : PositionGrid{};
  }
  const PositionGrid grid = dracoGridCovering(lo, hi, static_cast<int>(bits));
  if (grid.step > spacing / kCoarsestGridFraction) {
    const int needed = dracoGridBitsFor(lo, hi, spacing / kCoarsestGridFraction);
    throw ConfigError(fmt::format(
        "output.draco_quantization_bits = {}: over this volume's {} its grid step is {:g}, 1/{:g} of the smallest "
        "voxel spacing {:g}; an exact surface needs a step of at most 1/{} of it: {} (or -1: automatic, 0: float32)",
        bits, fmt::format("{} x {} x {} voxels", counts[0], counts[1], counts[2]), grid.step, spacing / grid.step,
        spacing, kCoarsestGridFraction,
        needed > 0 ? fmt::format("at least {} bits", needed) : std::string("more than 24 bits, which Draco's float "
                                                                            "grid cannot hold")));
  }
  return grid;
}

}  // namespace grainmesh
