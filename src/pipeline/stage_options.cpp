#include "grainmesh/pipeline/stage_options.hpp"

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

}  // namespace grainmesh
