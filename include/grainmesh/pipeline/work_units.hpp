#pragma once
// Units of work of a distributed run (issue 8) and their files. Interpolation
// gaps and facet batches (facet_stage.hpp) are handed out over the ranks of
// an MPI job, or split into the shares of a Slurm job array; whoever runs a
// unit writes its result atomically to one file in the work folder's units/
// (docs/formats.md), so a rank that dies leaves every unit it finished.
// Rank 0 (or the next plain run) then gathers them: the gaps into the
// interpolated volume, the facet batches into the facet store, in the order
// a single process would have made them, so the outputs are byte-identical.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <span>
#include <vector>

#include "grainmesh/extract/facet_index.hpp"
#include "grainmesh/interpolate/interpolate.hpp"
#include "grainmesh/pipeline/cluster.hpp"
#include "grainmesh/pipeline/facet_stage.hpp"
#include "grainmesh/pipeline/facet_store.hpp"

namespace grainmesh {

// work/units/gap-<lower>-<upper>.bin and work/units/facets-<key, 16 hex>.bin.
std::filesystem::path gapUnitPath(const std::filesystem::path& work, const GapUnit& unit);
std::filesystem::path facetUnitPath(const std::filesystem::path& work, const FacetUnit& unit);

// A solved gap: its unknown slices and Potts statistics. Written atomically;
// throws ResourceError when the write fails.
void writeGapUnit(const std::filesystem::path& path, const SolvedGap& solved);
// Fills the unknown slices of `gap` (geometry set, known slices in place)
// and `potts` from the file. Throws InputError when the file does not match
// the gap or is corrupt.
void readGapUnit(const std::filesystem::path& path, Gap& gap, PottsGapResult& potts);

struct FacetUnitFile {
  uint64_t key = 0;  // FacetUnit::key of the unit
  int rank = 0;  // the rank that ran it
  FacetUnitResult result;
};
void writeFacetUnit(const std::filesystem::path& path, const FacetUnitFile& unit);
FacetUnitFile readFacetUnit(const std::filesystem::path& path);

// Which of `count` units a share of a job array runs: the units by
// descending cost, each given to the share with the least cost so far
// (ties to the lower share). Every share computes the same split.
std::vector<int64_t> shareOfUnits(std::span<const double> costs, int share, int shares);

struct UnitRunStats {
  int64_t units = 0;  // units run in this call over all ranks
  HandOutStats here;  // this rank's part
};

// Solves every gap of `gaps` that has no unit file yet, over the ranks
// (collective); each rank writes the gaps it solved. `afterUnit` runs on the
// rank after each unit (a unit boundary: may throw InterruptedError).
UnitRunStats runGapUnits(const Cluster& cluster, VolumeReader& sparse,
                         const std::filesystem::path& work, std::span<const GapUnit> gaps,
                         const InterpolateOptions& options, const std::function<void()>& afterUnit);

// Runs the facet units listed in `pending` (indices into `units`; only rank
// 0's list is used), over the ranks (collective), each written to its unit
// file.
UnitRunStats runFacetUnits(const Cluster& cluster, VolumeReader& volume, const FacetIndex& index,
                           std::span<const FacetUnit> units, std::span<const int64_t> pending,
                           const std::filesystem::path& work, const FacetStageOptions& options,
                           const std::function<void()>& afterUnit);

struct FacetImportStats {
  int64_t units = 0;
  FacetStageStats facets;           // summed over the imported units
  std::vector<double> unitSeconds;  // per imported unit, in file name order
  std::vector<int> unitRanks;
};

// Moves every facet unit file in work/units into the store (one transaction
// per file, in file name order) and removes it. Any grouping is welcome: a
// record is one facet's. Throws InputError for a corrupt file or a facet id
// outside 0..facetCount-1.
FacetImportStats importFacetUnits(const std::filesystem::path& work, int64_t facetCount, FacetStore& store);

}  // namespace grainmesh
