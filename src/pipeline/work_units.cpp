#include "grainmesh/pipeline/work_units.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <iterator>
#include <numeric>

#include "grainmesh/errors.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "pipeline/lmdb_records.hpp"

namespace grainmesh {

namespace fs = std::filesystem;
using lmdb_records::append;
using lmdb_records::Reader;

namespace {

// The unit's folder (work/units), as a ResourceError when it cannot be made.
void createParentFolder(const fs::path& path) {
  std::error_code error;
  fs::create_directories(path.parent_path(), error);
  if (error) {
    throw ResourceError(fmt::format("cannot create {}: {}", path.parent_path().string(), error.message()));
  }
}

constexpr char kGapMagic[8] = {'G', 'M', 'G', 'A', 'P', 'U', '0', '1'};
constexpr char kFacetMagic[8] = {'G', 'M', 'F', 'A', 'C', 'U', '0', '1'};

template <typename T>
void put(std::vector<uint8_t>& out, T value) {
  append(out, &value, 1);
}

std::vector<uint8_t> readWholeFile(const fs::path& path) {
  std::ifstream stream(path, std::ios::binary);
  if (!stream) throw InputError(fmt::format("{}: cannot open the unit file", path.string()));
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(stream),
                              std::istreambuf_iterator<char>());
}

void writeBytes(const fs::path& path, const std::vector<uint8_t>& bytes) {
  writeFileAtomically(path,
                      std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

void checkMagic(Reader& reader, const char (&magic)[8], const fs::path& path) {
  char found[8];
  reader.read(found, 8);
  if (std::memcmp(found, magic, 8) != 0) {
    throw InputError(
        fmt::format("{}: not a grainmesh unit file of this kind (bad magic)", path.string()));
  }
}

}  // namespace

fs::path gapUnitPath(const fs::path& work, const GapUnit& unit) {
  return work / "units" / fmt::format("gap-{}-{}.bin", unit.lowerSlice, unit.upperSlice);
}

fs::path facetUnitPath(const fs::path& work, const FacetUnit& unit) {
  return work / "units" / fmt::format("facets-{:016x}.bin", unit.key());
}

void writeGapUnit(const fs::path& path, const SolvedGap& solved) {
  const Gap& gap = solved.gap;
  std::vector<uint8_t> bytes;
  append(bytes, kGapMagic, 8);
  for (int64_t value : {gap.nx, gap.ny, gap.lowerSlice, gap.upperSlice}) put(bytes, value);
  const uint64_t unknown = static_cast<uint64_t>(gap.unknownSlices() * gap.sliceVoxels());
  put(bytes, unknown);
  append(bytes, gap.slice(1), unknown);
  const GapStats& stats = solved.potts.gap;
  for (int32_t value : {stats.lowerSlice, stats.upperSlice, int32_t(stats.constantSweeps),
                        int32_t(stats.quenchSweeps), int32_t(stats.converged)}) {
    put(bytes, value);
  }
  put(bytes, stats.seconds);
  put(bytes, static_cast<uint64_t>(solved.potts.sweeps.size()));
  for (const SweepStats& sweep : solved.potts.sweeps) {
    put(bytes, sweep.temperature);
    for (int64_t value : {sweep.voxels, sweep.visited, sweep.proposals, sweep.accepted})
      put(bytes, value);
  }
  createParentFolder(path);
  writeBytes(path, bytes);
}

void readGapUnit(const fs::path& path, Gap& gap, PottsGapResult& potts) {
  const std::vector<uint8_t> bytes = readWholeFile(path);
  const std::string name = path.string();
  Reader reader(bytes, name.c_str());
  checkMagic(reader, kGapMagic, path);
  int64_t geometry[4];
  reader.read(geometry, 4);
  if (geometry[0] != gap.nx || geometry[1] != gap.ny || geometry[2] != gap.lowerSlice ||
      geometry[3] != gap.upperSlice) {
    throw InputError(fmt::format("{}: holds gap {}..{} of {}x{} slices, expected {}..{} of {}x{}",
                                 name, geometry[2], geometry[3], geometry[0], geometry[1],
                                 gap.lowerSlice, gap.upperSlice, gap.nx, gap.ny));
  }
  const uint64_t unknown = reader.value<uint64_t>();
  if (unknown != static_cast<uint64_t>(gap.unknownSlices() * gap.sliceVoxels())) {
    throw InputError(fmt::format("{}: {} unknown voxels, expected {}", name, unknown,
                                 gap.unknownSlices() * gap.sliceVoxels()));
  }
  reader.read(gap.slice(1), unknown);
  int32_t counts[5];
  reader.read(counts, 5);
  potts.gap.lowerSlice = counts[0];
  potts.gap.upperSlice = counts[1];
  potts.gap.constantSweeps = counts[2];
  potts.gap.quenchSweeps = counts[3];
  potts.gap.converged = counts[4] != 0;
  potts.gap.seconds = reader.value<double>();
  const uint64_t sweeps = reader.value<uint64_t>();
  if (sweeps > 1000000) throw InputError(fmt::format("{}: corrupt sweep count {}", name, sweeps));
  potts.sweeps.resize(sweeps);
  for (SweepStats& sweep : potts.sweeps) {
    sweep.temperature = reader.value<double>();
    int64_t values[4];
    reader.read(values, 4);
    sweep.voxels = values[0];
    sweep.visited = values[1];
    sweep.proposals = values[2];
    sweep.accepted = values[3];
  }
  if (!reader.atEnd()) throw InputError(fmt::format("{}: trailing bytes after the gap", name));
}

void writeFacetUnit(const fs::path& path, const FacetUnitFile& unit) {
  std::vector<uint8_t> bytes;
  bytes.reserve(4096);  // also keeps gcc 12 from a false -Warray-bounds on the small appends
  append(bytes, kFacetMagic, 8);
  put(bytes, unit.key);
  put(bytes, static_cast<int32_t>(unit.rank));
  put(bytes, unit.result.collapses);
  for (double seconds :
       {unit.result.extractSeconds, unit.result.simplifySeconds, unit.result.seconds}) {
    put(bytes, seconds);
  }
  put(bytes, static_cast<uint64_t>(unit.result.records.size()));
  for (const auto& [facetId, record] : unit.result.records) {
    const std::vector<uint8_t> encoded = encodeFacetRecord(record);
    put(bytes, facetId);
    put(bytes, static_cast<uint64_t>(encoded.size()));
    append(bytes, encoded.data(), encoded.size());
  }
  createParentFolder(path);
  writeBytes(path, bytes);
}

FacetUnitFile readFacetUnit(const fs::path& path) {
  const std::vector<uint8_t> bytes = readWholeFile(path);
  const std::string name = path.string();
  Reader reader(bytes, name.c_str());
  checkMagic(reader, kFacetMagic, path);
  FacetUnitFile unit;
  unit.key = reader.value<uint64_t>();
  unit.rank = reader.value<int32_t>();
  unit.result.collapses = reader.value<int64_t>();
  unit.result.extractSeconds = reader.value<double>();
  unit.result.simplifySeconds = reader.value<double>();
  unit.result.seconds = reader.value<double>();
  const uint64_t records = reader.value<uint64_t>();
  if (records > bytes.size())
    throw InputError(fmt::format("{}: corrupt record count {}", name, records));
  for (uint64_t r = 0; r < records; ++r) {
    const int64_t facetId = reader.value<int64_t>();
    const uint64_t size = reader.value<uint64_t>();
    if (size > bytes.size())
      throw InputError(fmt::format("{}: corrupt record size {}", name, size));
    std::vector<uint8_t> encoded(size);
    reader.read(encoded.data(), size);
    unit.result.records.emplace_back(facetId, decodeFacetRecord(encoded));
  }
  if (!reader.atEnd()) throw InputError(fmt::format("{}: trailing bytes after the records", name));
  return unit;
}

std::vector<int64_t> shareOfUnits(std::span<const double> costs, int share, int shares) {
  if (shares < 1 || share < 0 || share >= shares) {
    throw ConfigError(fmt::format("share {} of {}: expected 0 <= share < shares", share, shares));
  }
  std::vector<int64_t> all(costs.size());
  std::iota(all.begin(), all.end(), int64_t{0});
  std::vector<double> load(static_cast<size_t>(shares), 0.0);
  std::vector<int64_t> mine;
  for (int64_t unit : handOutOrder(all, costs)) {
    const auto least = std::min_element(load.begin(), load.end());
    *least += costs[static_cast<size_t>(unit)];
    if (least - load.begin() == share) mine.push_back(unit);
  }
  std::sort(mine.begin(), mine.end());
  return mine;
}

UnitRunStats runGapUnits(const Cluster& cluster, VolumeReader& sparse, const fs::path& work,
                         std::span<const GapUnit> gaps, const InterpolateOptions& options,
                         const std::function<void()>& afterUnit) {
  std::vector<int64_t> pending;
  std::vector<double> costs;
  for (size_t g = 0; g < gaps.size(); ++g) {
    if (fs::exists(gapUnitPath(work, gaps[g]))) continue;
    pending.push_back(static_cast<int64_t>(g));
    costs.push_back(gaps[g].cost);
  }
  UnitRunStats stats;
  stats.units = static_cast<int64_t>(pending.size());
  stats.here = handOutUnits(cluster, pending, costs, [&](int64_t g) {
    const GapUnit& gap = gaps[static_cast<size_t>(g)];
    writeGapUnit(gapUnitPath(work, gap), solveInterpolationGap(sparse, gap, options));
    if (afterUnit) afterUnit();
  });
  return stats;
}

UnitRunStats runFacetUnits(const Cluster& cluster, VolumeReader& volume, const FacetIndex& index,
                           std::span<const FacetUnit> units, std::span<const int64_t> pending,
                           const fs::path& work, const FacetStageOptions& options,
                           const std::function<void()>& afterUnit) {
  std::vector<double> costs;
  for (int64_t u : pending) costs.push_back(units[static_cast<size_t>(u)].cost);
  UnitRunStats stats;
  stats.units = static_cast<int64_t>(pending.size());
  stats.here = handOutUnits(cluster, pending, costs, [&](int64_t u) {
    const FacetUnit& unit = units[static_cast<size_t>(u)];
    FacetUnitFile file;
    file.key = unit.key();
    file.rank = cluster.rank();
    file.result = computeFacetUnit(volume, index, unit, options);
    writeFacetUnit(facetUnitPath(work, unit), file);
    if (afterUnit) afterUnit();
  });
  return stats;
}

FacetImportStats importFacetUnits(const fs::path& work, int64_t facetCount, FacetStore& store) {
  FacetImportStats stats;
  std::vector<fs::path> files;
  std::error_code error;
  for (const auto& entry : fs::directory_iterator(work / "units", error)) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with("facets-") && name.ends_with(".bin")) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  for (const fs::path& path : files) {
    FacetUnitFile file = readFacetUnit(path);
    std::vector<std::pair<int64_t, const FacetRecord*>> entries;
    for (const auto& [facetId, record] : file.result.records) {
      if (facetId < 0 || facetId >= facetCount) {
        throw InputError(fmt::format("{}: holds facet {}, but the index has {} facets: the work folder belongs to "
                                     "another volume",
                                     path.string(), facetId, facetCount));
      }
      entries.emplace_back(facetId, &record);
      stats.facets.midpointTriangles += record.inputTriangles;
      stats.facets.outputTriangles += static_cast<int64_t>(record.mesh.triangles.size());
      for (uint8_t flag : record.hookFlags) stats.facets.hookTriangles += flag;
    }
    store.putBatch(entries);
    stats.facets.collapses += file.result.collapses;
    stats.facets.extractSeconds += file.result.extractSeconds;
    stats.facets.simplifySeconds += file.result.simplifySeconds;
    stats.facets.facets += static_cast<int64_t>(entries.size());
    ++stats.facets.batches;
    stats.unitSeconds.push_back(file.result.seconds);
    stats.unitRanks.push_back(file.rank);
    ++stats.units;
    fs::remove(path, error);  // the store holds it now; a leftover file is imported again, harmlessly
  }
  return stats;
}

}  // namespace grainmesh
