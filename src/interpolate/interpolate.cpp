// The streaming driver: the sparse volume is cut into independent units (one
// per gap between consecutive known slices, one per extrapolated slice) that
// flow through a bounded TBB pipeline: read in order, solve in parallel,
// write in order. Memory is bounded by the units in flight.
#include "grainmesh/interpolate/interpolate.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <memory>
#include <mutex>

#include "grainmesh/errors.hpp"
#include "grainmesh/interpolate/potts.hpp"
#include "grainmesh/util/memory.hpp"
#include "grainmesh/util/pipeline_items.hpp"
#include "interpolate/scratch.hpp"

namespace grainmesh {
namespace {

template <typename Enum, size_t N>
Enum parseName(std::string_view text, const std::array<std::pair<std::string_view, Enum>, N>& names,
               std::string_view what) {
  for (const auto& [name, value] : names) {
    if (name == text) return value;
  }
  std::string accepted;
  for (const auto& [name, value] : names) accepted += (accepted.empty() ? "" : ", ") + std::string(name);
  throw ConfigError(fmt::format("unknown {} '{}'; expected one of: {}", what, text, accepted));
}

template <typename Enum, size_t N>
std::string_view nameOf(Enum value, const std::array<std::pair<std::string_view, Enum>, N>& names) {
  for (const auto& [name, candidate] : names) {
    if (candidate == value) return name;
  }
  return "?";
}

constexpr std::array<std::pair<std::string_view, InterpolationMethod>, 3> kMethodNames{{
    {"potts", InterpolationMethod::kPotts},
    {"nearest", InterpolationMethod::kNearest},
    {"distance", InterpolationMethod::kDistance},
}};
constexpr std::array<std::pair<std::string_view, OpticalMode>, 5> kOpticalNames{{
    {"auto", OpticalMode::kAuto},
    {"none", OpticalMode::kNone},
    {"positive", OpticalMode::kPositive},
    {"inverted", OpticalMode::kInverted},
    {"gradient", OpticalMode::kGradient},
}};
constexpr std::array<std::pair<std::string_view, PottsInit>, 5> kInitNames{{
    {"linear", PottsInit::kLinear},
    {"random", PottsInit::kRandom},
    {"bracket", PottsInit::kBracket},
    {"nearest", PottsInit::kNearest},
    {"distance", PottsInit::kDistance},
}};
constexpr std::array<std::pair<std::string_view, NeighbourWeighting>, 3> kWeightingNames{{
    {"inverse-square-distance", NeighbourWeighting::kInverseSquareDistance},
    {"uniform", NeighbourWeighting::kUniform},
    {"inverse-distance", NeighbourWeighting::kInverseDistance},
}};

// One piece of output: a gap (writes its lower known slice and the unknown
// slices), or one slice copied from a known slice (the last known slice itself
// and the extrapolated slices before the first / after the last known slice).
struct Unit {
  bool isGap = false;
  Gap gap;
  int64_t copyZ = 0;  // copy unit: the slice written
  std::shared_ptr<const std::vector<int32_t>> copyLabels;
  std::vector<float> copyGrey;
  PottsGapResult potts;
};

// Fills the unknown slices of a gap whose known slices are in place.
PottsGapResult solveGap(Gap& gap, const InterpolateOptions& options) {
  switch (options.method) {
    case InterpolationMethod::kPotts:
      return solvePottsGap(gap, options);
    case InterpolationMethod::kNearest:
      solveNearestGap(gap);
      break;
    case InterpolationMethod::kDistance:
      solveDistanceGap(gap, options.distanceMargin);
      break;
  }
  return {};
}

std::string sliceRange(int64_t first, int64_t last) {
  return first == last ? std::to_string(first) : fmt::format("{}-{}", first, last);
}

}  // namespace

InterpolationMethod parseInterpolationMethod(std::string_view text) {
  return parseName(text, kMethodNames, "interpolation method");
}
OpticalMode parseOpticalMode(std::string_view text) { return parseName(text, kOpticalNames, "optical mode"); }
PottsInit parsePottsInit(std::string_view text) { return parseName(text, kInitNames, "initialisation"); }
NeighbourWeighting parseNeighbourWeighting(std::string_view text) {
  return parseName(text, kWeightingNames, "neighbour weighting");
}
std::string_view toString(InterpolationMethod method) { return nameOf(method, kMethodNames); }
std::string_view toString(OpticalMode mode) { return nameOf(mode, kOpticalNames); }
std::string_view toString(PottsInit init) { return nameOf(init, kInitNames); }
std::string_view toString(NeighbourWeighting weighting) { return nameOf(weighting, kWeightingNames); }

void validateInterpolateOptions(const InterpolateOptions& options) {
  if (!std::isfinite(options.temperature) || options.temperature < 0) {
    throw ConfigError(fmt::format("interpolate temperature is {}; expected a number >= 0", options.temperature));
  }
  if (options.sweeps < 0) {
    throw ConfigError(fmt::format("interpolate sweeps is {}; expected a count >= 0", options.sweeps));
  }
  if (options.maxQuenchSweeps < 0) {
    throw ConfigError(
        fmt::format("interpolate max quench sweeps is {}; expected a count >= 0", options.maxQuenchSweeps));
  }
  if (!std::isfinite(options.quenchThreshold) || options.quenchThreshold < 0 || options.quenchThreshold > 1) {
    throw ConfigError(fmt::format("interpolate quench threshold is {}; expected a fraction in [0, 1]",
                                  options.quenchThreshold));
  }
  if (!std::isfinite(options.opticalWeight) || options.opticalWeight < 0 || options.opticalWeight > 1) {
    throw ConfigError(
        fmt::format("interpolate optical weight is {}; expected a number in [0, 1]", options.opticalWeight));
  }
  if (!std::isfinite(options.gradientScale) || options.gradientScale < 0) {
    throw ConfigError(fmt::format("interpolate gradient scale is {}; expected a number >= 0 (0 = automatic)",
                                  options.gradientScale));
  }
  if (!std::isfinite(options.initFidelity) || options.initFidelity < 0) {
    throw ConfigError(
        fmt::format("interpolate init fidelity is {}; expected a number >= 0", options.initFidelity));
  }
  if (options.distanceMargin < 1) {
    throw ConfigError(
        fmt::format("interpolate distance margin is {}; expected at least 1 voxel", options.distanceMargin));
  }
  if (options.tileSize < 2) {
    throw ConfigError(fmt::format("interpolate tile size is {}; expected at least 2", options.tileSize));
  }
  if (options.gapsInFlight < 0) {
    throw ConfigError(
        fmt::format("interpolate gaps in flight is {}; expected >= 0 (0 = automatic)", options.gapsInFlight));
  }
}

VolumeHeader interpolatedHeader(const VolumeHeader& sparse) {
  VolumeHeader header = sparse;
  header.knownSlices.resize(static_cast<size_t>(sparse.dims.nz));
  for (int64_t z = 0; z < sparse.dims.nz; ++z) header.knownSlices[z] = static_cast<int32_t>(z);
  return header;
}

InterpolateResult interpolate(VolumeReader& sparse, VolumeWriter& out, const InterpolateOptions& options,
                              ProgressSink& progress) {
  const auto start = std::chrono::steady_clock::now();
  validateInterpolateOptions(options);
  const VolumeHeader& header = sparse.header();
  const std::vector<int32_t>& known = header.knownSlices;
  const int64_t nz = header.dims.nz, nx = header.dims.nx, ny = header.dims.ny, n = header.dims.sliceVoxels();
  if (known.size() < 2) {
    throw InputError(fmt::format("{}: {} known (segmented) slice{}; interpolation needs at least two",
                                 sparse.source(), known.size(), known.size() == 1 ? "" : "s"));
  }
  for (size_t i = 0; i < known.size(); ++i) {
    if (known[i] < 0 || known[i] >= nz || (i > 0 && known[i] <= known[i - 1])) {
      throw InputError(fmt::format("{}: known slice list is not ascending within 0..{} (entry {} is {})",
                                   sparse.source(), nz - 1, i, known[i]));
    }
  }
  const bool hasGrey = header.hasOptical;
  if (options.method == InterpolationMethod::kPotts) resolveOpticalMode(options.optical, greyOf(header));

  if (known.front() > 0) {
    spdlog::warn("{}: slices {} lie before the first known slice {}; they are copies of it", sparse.source(),
                 sliceRange(0, known.front() - 1), known.front());
  }
  if (known.back() < nz - 1) {
    spdlog::warn("{}: slices {} lie after the last known slice {}; they are copies of it", sparse.source(),
                 sliceRange(known.back() + 1, nz - 1), known.back());
  }

  InterpolateResult result;
  result.extrapolatedSlices = known.front() + (nz - 1 - known.back());
  result.unknownVoxels = (nz - static_cast<int64_t>(known.size())) * n;
  const int gapsInFlight =
      options.gapsInFlight > 0 ? options.gapsInFlight : tbb::this_task_arena::max_concurrency() + 1;

  // The input stage walks this sequence: extrapolated head slices, gaps, the
  // last known slice, extrapolated tail slices.
  struct Step {
    bool isGap;
    int64_t a, b;  // gap: lower and upper known slice; copy: written slice and its source
  };
  std::vector<Step> steps;
  for (int64_t z = 0; z < known.front(); ++z) steps.push_back({false, z, known.front()});
  for (size_t i = 0; i + 1 < known.size(); ++i) steps.push_back({true, known[i], known[i + 1]});
  for (int64_t z = known.back(); z < nz; ++z) steps.push_back({false, z, known.back()});

  size_t nextStep = 0;
  // The most recently read known slice, shared by the units that need it.
  int64_t cachedZ = -1;
  std::shared_ptr<std::vector<int32_t>> cachedLabels;
  std::vector<float> cachedGrey;
  auto readKnown = [&](int64_t z) {
    if (z != cachedZ) {
      cachedLabels = std::make_shared<std::vector<int32_t>>(static_cast<size_t>(n));
      sparse.readLabels(z, *cachedLabels);
      cachedGrey.resize(hasGrey ? n : 0);
      if (hasGrey) sparse.readOptical(z, cachedGrey);
      cachedZ = z;
    }
  };

  // Buffers of written gaps, reused by the next ones (no page faults).
  std::mutex spareMutex;
  std::vector<Gap> spareGaps;
  auto newGap = [&](int64_t lower, int64_t upper) {
    Gap gap;
    {
      std::lock_guard lock(spareMutex);
      if (!spareGaps.empty()) {
        gap = std::move(spareGaps.back());
        spareGaps.pop_back();
      }
    }
    gap.nx = nx;
    gap.ny = ny;
    gap.lowerSlice = lower;
    gap.upperSlice = upper;
    gap.spacing = header.spacing;
    // Every method writes every unknown voxel, so no clearing is needed.
    gap.labels.resize(static_cast<size_t>(gap.depth() * n));
    gap.grey.resize(hasGrey ? gap.labels.size() : 0);
    return gap;
  };

  struct ScratchGuard {
    ~ScratchGuard() { clearPottsScratch(); }
  } scratchGuard;
  progress.begin("interpolate", nz);
  int64_t written = 0;
  std::vector<float> greySlice(hasGrey ? n : 0);
  PipelineItems<Unit> units;
  tbb::parallel_pipeline(
      static_cast<size_t>(gapsInFlight),
      tbb::make_filter<void, Unit*>(
          tbb::filter_mode::serial_in_order,
          [&](tbb::flow_control& control) -> Unit* {
            if (nextStep == steps.size()) {
              control.stop();
              return nullptr;
            }
            const Step step = steps[nextStep++];
            Unit* unit = units.make();
            if (!step.isGap) {
              readKnown(step.b);
              unit->copyZ = step.a;
              unit->copyLabels = cachedLabels;
              unit->copyGrey.resize(hasGrey ? n : 0);
              if (hasGrey) {
                if (step.a == cachedZ) {
                  unit->copyGrey = cachedGrey;
                } else {
                  sparse.readOptical(step.a, unit->copyGrey);
                }
              }
              return unit;
            }
            unit->isGap = true;
            unit->gap = newGap(step.a, step.b);
            Gap& gap = unit->gap;
            readKnown(step.a);
            std::copy(cachedLabels->begin(), cachedLabels->end(), gap.slice(0));
            if (hasGrey) std::copy(cachedGrey.begin(), cachedGrey.end(), gap.grey.begin());
            for (int64_t z = step.a + 1; z < step.b && hasGrey; ++z) {
              sparse.readOptical(z, std::span<float>(gap.grey.data() + (z - step.a) * n, static_cast<size_t>(n)));
            }
            readKnown(step.b);
            std::copy(cachedLabels->begin(), cachedLabels->end(), gap.slice(gap.depth() - 1));
            if (hasGrey) std::copy(cachedGrey.begin(), cachedGrey.end(), gap.grey.begin() + (gap.depth() - 1) * n);
            return unit;
          }) &
          tbb::make_filter<Unit*, Unit*>(
              tbb::filter_mode::parallel,
              [&](Unit* unit) {
                if (!unit->isGap) return unit;
                if (options.solvedElsewhere && options.solvedElsewhere(unit->gap, unit->potts)) return unit;
                unit->potts = solveGap(unit->gap, options);
                return unit;
              }) &
          tbb::make_filter<Unit*, void>(
              tbb::filter_mode::serial_in_order, [&](Unit* unit) {
                if (!unit->isGap) {
                  out.writeLabels(unit->copyZ, *unit->copyLabels);
                  if (hasGrey) out.writeOptical(unit->copyZ, unit->copyGrey);
                  ++written;
                } else {
                  const Gap& gap = unit->gap;
                  for (int64_t z = 0; z + 1 < gap.depth(); ++z) {
                    out.writeLabels(gap.lowerSlice + z,
                                    std::span<const int32_t>(gap.slice(z), static_cast<size_t>(n)));
                    if (hasGrey) {
                      out.writeOptical(gap.lowerSlice + z, std::span<const float>(gap.grey.data() + z * n,
                                                                                    static_cast<size_t>(n)));
                    }
                    ++written;
                  }
                  if (options.method == InterpolationMethod::kPotts) {
                    const PottsGapResult& potts = unit->potts;
                    result.gaps.push_back(potts.gap);
                    if (result.sweeps.size() < potts.sweeps.size()) result.sweeps.resize(potts.sweeps.size());
                    for (size_t k = 0; k < potts.sweeps.size(); ++k) {
                      SweepStats& total = result.sweeps[k];
                      total.temperature = potts.sweeps[k].temperature;
                      total.voxels += potts.sweeps[k].voxels;
                      total.visited += potts.sweeps[k].visited;
                      total.proposals += potts.sweeps[k].proposals;
                      total.accepted += potts.sweeps[k].accepted;
                      result.voxelUpdates += potts.sweeps[k].visited;
                      result.sweptVoxels += potts.sweeps[k].voxels;
                    }
                    if (gap.unknownSlices() > 0) {
                      result.constantSweeps = potts.gap.constantSweeps;
                      result.maxQuenchSweeps = std::max(result.maxQuenchSweeps, potts.gap.quenchSweeps);
                      if (!potts.gap.converged) ++result.unconvergedGaps;
                    }
                  } else {
                    GapStats stats;
                    stats.lowerSlice = static_cast<int32_t>(gap.lowerSlice);
                    stats.upperSlice = static_cast<int32_t>(gap.upperSlice);
                    result.gaps.push_back(stats);
                  }
                  std::lock_guard lock(spareMutex);
                  if (spareGaps.size() < 2) spareGaps.push_back(std::move(unit->gap));
                }
                units.release(unit);
                progress.update(written);
              }));
  progress.end();

  result.slices = written;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.updatesPerSecond = result.seconds > 0 ? double(result.voxelUpdates) / result.seconds : 0.0;
  result.peakMemoryBytes = peakResidentBytes();
  if (result.unconvergedGaps > 0) {
    spdlog::warn("{} gap(s) did not reach the quench threshold {} within {} quench sweeps", result.unconvergedGaps,
                 options.quenchThreshold, options.maxQuenchSweeps);
  }
  return result;
}

std::vector<GapUnit> interpolationGaps(const VolumeHeader& sparse) {
  std::vector<GapUnit> gaps;
  const std::vector<int32_t>& known = sparse.knownSlices;
  for (size_t i = 0; i + 1 < known.size(); ++i) {
    if (known[i + 1] - known[i] < 2) continue;
    GapUnit unit;
    unit.lowerSlice = known[i];
    unit.upperSlice = known[i + 1];
    unit.cost = double(known[i + 1] - known[i] - 1) * double(sparse.dims.sliceVoxels());
    gaps.push_back(unit);
  }
  return gaps;
}

SolvedGap solveInterpolationGap(VolumeReader& sparse, const GapUnit& unit, const InterpolateOptions& options) {
  validateInterpolateOptions(options);
  const VolumeHeader& header = sparse.header();
  if (options.method == InterpolationMethod::kPotts) resolveOpticalMode(options.optical, greyOf(header));
  const int64_t n = header.dims.sliceVoxels();
  SolvedGap solved;
  Gap& gap = solved.gap;
  gap = makeGap(header.dims.nx, header.dims.ny, unit.lowerSlice, unit.upperSlice, greyOf(header), header.spacing);
  sparse.readLabels(unit.lowerSlice, std::span<int32_t>(gap.slice(0), static_cast<size_t>(n)));
  sparse.readLabels(unit.upperSlice, std::span<int32_t>(gap.slice(gap.depth() - 1), static_cast<size_t>(n)));
  for (int64_t z = unit.lowerSlice; z <= unit.upperSlice && header.hasOptical; ++z) {
    sparse.readOptical(z, std::span<float>(gap.grey.data() + (z - unit.lowerSlice) * n, static_cast<size_t>(n)));
  }
  struct ScratchGuard {
    ~ScratchGuard() { clearPottsScratch(); }
  } scratchGuard;
  solved.potts = solveGap(gap, options);
  return solved;
}

}  // namespace grainmesh
