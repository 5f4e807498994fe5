#pragma once
// Boundary interpolation (paper section 4): fills the unsegmented slices of a
// sparse label volume. The 26-neighbourhood couples only adjacent slices, so
// every gap between two consecutive known slices is solved on its own; gaps
// stream through a bounded pipeline, so memory does not grow with stack height.
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "grainmesh/interpolate/gap.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/util/progress.hpp"

namespace grainmesh {

enum class InterpolationMethod {
  kPotts,     // constrained Potts model, Metropolis sweeps then a quench (paper eq. 1)
  kNearest,   // copy the nearest known slice, ties to the lower one (the baseline)
  kDistance,  // per-label signed-distance (shape-based) interpolation (reference)
};

// How the grey image becomes the optical coefficient U(i, j) = u(j) of eq. 1.
enum class OpticalMode {
  kAuto,      // kPositive when the input has a grey volume, else kNone
  kNone,      // U = 1
  kPositive,  // U = (1 - w) + w * grey (paper: images dark on boundaries)
  kInverted,  // U = (1 - w) + w * (1 - grey) (images bright on boundaries)
  kGradient,  // U = (1 - w) + w * (1 - B), B = normalised in-slice grey gradient (MRI-like)
};

// Labels the unknown voxels start from.
enum class PottsInit {
  kRandom,    // paper: a random label among those of the two bracketing slices
  kBracket,   // the label of the lower or upper slice at the same (x, y), picked
              // with probability falling linearly with the distance to it
  kNearest,   // the nearest known slice's label at (x, y)
  kDistance,  // the shape-based (signed-distance) interpolation
  kLinear,    // boundaries moved linearly by a two-label distance rule (solveLinearGap)
};

// Weight of a neighbour in eq. 1 by its offset.
enum class NeighbourWeighting {
  kUniform,          // every one of the 26 neighbours weighs 1 (paper)
  kInverseDistance,  // 1 / physical distance, normalised to a mean of 1
  kInverseSquareDistance,  // 1 / physical distance^2, normalised to a mean of 1
};

struct PottsGapResult;

struct InterpolateOptions {
  InterpolationMethod method = InterpolationMethod::kPotts;

  // Potts schedule: `sweeps` sweeps at constant `temperature`, then a quench at
  // t = 0 until the fraction of simulated voxels changed in one sweep falls
  // below `quenchThreshold` (or `maxQuenchSweeps` sweeps ran). The paper's
  // random initialisation needs the constant phase (~24 sweeps at 0.9); from
  // the linear initialisation it lowered accuracy without grey and changed
  // nothing with grey (docs/benchmarks.md), so by default only the quench runs.
  double temperature = 0.9;
  int sweeps = 0;
  double quenchThreshold = 1e-3;
  int maxQuenchSweeps = 100;
  PottsInit init = PottsInit::kLinear;
  // Unknown voxels whose two bracketing known slices carry the same label keep
  // it (the region spans the gap there; exact for convex regions); only the
  // voxels where the slices disagree are simulated.
  bool freezeAgreement = true;
  // Weight of a unary term lambda * [L_i != initial label of i] added to eq. 1:
  // how strongly the result is held to the initialisation. 0 = paper model.
  double initFidelity = 0.0;
  NeighbourWeighting neighbourWeighting = NeighbourWeighting::kInverseDistance;

  OpticalMode optical = OpticalMode::kAuto;
  double opticalWeight = 1.0;  // w in [0, 1]
  // kGradient: B = min(1, |grad grey| / scale); 0 picks the 95th percentile of
  // the gradient magnitude in each gap.
  double gradientScale = 0.0;

  // Shape-based method and linear initialisation: in-slice distances are
  // clamped at (searched up to) this many voxels; 8 measured best of 4/8/16/32.
  int distanceMargin = 8;

  uint64_t seed = 1;
  int tileSize = 64;      // x/y edge of the blocks swept by one task (no effect on results)
  int gapsInFlight = 0;   // gaps held in memory at once; 0 = threads + 1
  // Distributed runs (issue 8): gaps solved elsewhere. Called for every gap
  // with its known slices (and grey values) read; returning true means it
  // filled the unknown slices and `result` (e.g. from a unit file), so the
  // gap is not solved here.
  std::function<bool(Gap& gap, PottsGapResult& result)> solvedElsewhere;
  // Use the AVX2 kernel where the CPU has it. The scalar kernel gives
  // bit-identical results; this switch exists so tests can check that.
  bool vectorKernel = true;
};

// Throws ConfigError naming the bad option.
void validateInterpolateOptions(const InterpolateOptions& options);

// Totals of one Potts sweep (summed over the gaps that ran it).
struct SweepStats {
  double temperature = 0;
  int64_t voxels = 0;     // unknown voxels simulated (not frozen)
  int64_t visited = 0;    // voxels evaluated (the quench skips voxels with no better label)
  int64_t proposals = 0;  // evaluations whose neighbourhood was not uniform
  int64_t accepted = 0;   // accepted proposals (each changes the voxel)
  double acceptanceRate() const { return proposals ? double(accepted) / double(proposals) : 0.0; }
  double changeRate() const { return voxels ? double(accepted) / double(voxels) : 0.0; }
};

struct GapStats {
  int32_t lowerSlice = 0, upperSlice = 0;  // bracketing known slices
  int constantSweeps = 0;
  int quenchSweeps = 0;
  bool converged = true;  // the quench reached the threshold
  double seconds = 0;     // solve time (thread time, without I/O)
};

// One gap's Potts statistics (potts.hpp).
struct PottsGapResult {
  GapStats gap;
  std::vector<SweepStats> sweeps;  // constant sweeps, then quench sweeps
};

struct InterpolateResult {
  int64_t slices = 0;             // slices written
  int64_t unknownVoxels = 0;      // voxels filled
  int64_t extrapolatedSlices = 0; // slices before the first / after the last known slice
  int64_t voxelUpdates = 0;       // Potts voxel evaluations over all sweeps
  // Voxel updates a plain sweep of every simulated voxel would have made (the
  // quench skips voxels that have no better label).
  int64_t sweptVoxels = 0;
  double updatesPerSecond = 0;    // voxelUpdates / wall seconds of the run
  double seconds = 0;             // wall time of the whole call
  int64_t peakMemoryBytes = 0;    // peak resident set of the process after the run
  // Potts: index k sums sweep k of every gap (constant sweeps first, then quench).
  std::vector<SweepStats> sweeps;
  std::vector<GapStats> gaps;
  int constantSweeps = 0;      // per gap (the same for every gap)
  int maxQuenchSweeps = 0;     // the longest quench of any gap
  int64_t unconvergedGaps = 0; // gaps whose quench stopped at maxQuenchSweeps
};

// kAuto resolved against whether grey values exist; throws ConfigError when a
// grey-based mode is asked for without grey values.
OpticalMode resolveOpticalMode(OpticalMode mode, GreyValues grey);

// Whether a volume of this header carries grey values.
inline GreyValues greyOf(const VolumeHeader& header) {
  return header.hasOptical ? GreyValues::kPresent : GreyValues::kAbsent;
}

// Header of the interpolated volume: same geometry, every slice known.
VolumeHeader interpolatedHeader(const VolumeHeader& sparse);

// Fills every unknown slice of `sparse` and writes all slices (labels, and the
// grey volume if present) to `out`, in z order, without committing. `out` must
// have been opened with interpolatedHeader(sparse.header()). Throws InputError
// for fewer than two known slices, ConfigError for bad options.
InterpolateResult interpolate(VolumeReader& sparse, VolumeWriter& out, const InterpolateOptions& options,
                              ProgressSink& progress = nullProgress());

// One gap between consecutive known slices, as a unit of work.
struct GapUnit {
  int64_t lowerSlice = 0, upperSlice = 0;
  double cost = 0;  // estimate: unknown voxels
};
// The gaps of `sparse` that hold unknown slices, ascending.
std::vector<GapUnit> interpolationGaps(const VolumeHeader& sparse);

// Solves one gap on its own exactly as interpolate() does (same result for
// any thread count): reads its known slices and grey values from `sparse`.
// Returns the gap (unknown slices filled) and, for the Potts method, its
// sweep statistics.
struct SolvedGap {
  Gap gap;
  PottsGapResult potts;
};
SolvedGap solveInterpolationGap(VolumeReader& sparse, const GapUnit& unit, const InterpolateOptions& options);

// Text names used by the CLI and the config ("potts", "positive", "bracket", ...);
// parsing throws ConfigError listing the accepted names.
InterpolationMethod parseInterpolationMethod(std::string_view text);
OpticalMode parseOpticalMode(std::string_view text);
PottsInit parsePottsInit(std::string_view text);
NeighbourWeighting parseNeighbourWeighting(std::string_view text);
std::string_view toString(InterpolationMethod method);
std::string_view toString(OpticalMode mode);
std::string_view toString(PottsInit init);
std::string_view toString(NeighbourWeighting weighting);

}  // namespace grainmesh
