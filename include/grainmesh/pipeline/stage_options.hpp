#pragma once
// Options of each stage from the [interpolate], [simplify] ... sections of a
// run configuration (docs/configuration.md), so a config-driven run and the
// stage commands share one set of defaults.
#include "grainmesh/interpolate/interpolate.hpp"
#include "grainmesh/pipeline/config.hpp"
#include "grainmesh/simplify/simplify.hpp"

namespace grainmesh {

InterpolateOptions interpolateOptionsFromConfig(const Config& config);
SimplifyOptions simplifyOptionsFromConfig(const Config& config);

}  // namespace grainmesh
