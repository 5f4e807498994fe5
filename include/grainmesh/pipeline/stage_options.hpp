#pragma once
// Options of each stage from the [interpolate], [simplify] ... sections of a
// run configuration (docs/configuration.md), so a config-driven run and the
// stage commands share one set of defaults.
#include "grainmesh/interpolate/interpolate.hpp"
#include "grainmesh/pipeline/config.hpp"
#include "grainmesh/simplify/simplify.hpp"
#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh {

InterpolateOptions interpolateOptionsFromConfig(const Config& config);
SimplifyOptions simplifyOptionsFromConfig(const Config& config);

// The positions a run's surface holds (output.draco_quantization_bits over
// the padded volume of `header`; docs/configuration.md): a Draco grid when
// surface.drc is written quantised, else float32 values. Throws ConfigError
// for bits out of range or a grid too coarse to keep the midpoint surface
// intact (a step above 1/kCoarsestGridFraction of the smallest spacing).
inline constexpr int kCoarsestGridFraction = 256;
inline constexpr int kAutomaticGridFraction = 1024;
PositionGrid positionGridFromConfig(const Config& config, const VolumeHeader& header);

}  // namespace grainmesh
