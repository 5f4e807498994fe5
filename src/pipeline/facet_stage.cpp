#include "grainmesh/pipeline/facet_stage.hpp"

#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <numeric>
#include <optional>
#include <unordered_map>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/extract/tet_domain.hpp"
#include "grainmesh/mesh/mesh_merge.hpp"
#include "grainmesh/simplify/collision.hpp"

namespace grainmesh {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

uint64_t pairKey(const std::array<int32_t, 2>& labels) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(labels[0])) << 32) | static_cast<uint32_t>(labels[1]);
}

// Unit cost model (seconds-like units only relative to each other): the
// triangles to simplify and the voxels of the layers to extract.
constexpr double kUnitCostPerCube = 4.8;
constexpr double kUnitCostPerLayerVoxel = 0.05;

// The triangles of one facet seen so far, with its own vertex numbering.
struct OpenFacet {
  OpenFacet() = default;
  OpenFacet(const OpenFacet&) = delete;  // the merger refers to this facet's mesh
  SurfaceMesh mesh;
  std::vector<uint8_t> hookFlags;
  MeshMerger merger{mesh};
};

bool isTripleLineVertex(const SurfaceVertexLattice& lattice, uint64_t vertexId) {
  return surfaceVertexKind(lattice.point(vertexId)) != SurfaceVertexKind::kEdgeMidpoint;
}

std::vector<uint8_t> tripleLineVertexFlags(const SurfaceMesh& mesh, const SurfaceVertexLattice& lattice) {
  std::vector<uint8_t> flags(mesh.vertices.size());
  for (size_t v = 0; v < mesh.vertices.size(); ++v) flags[v] = isTripleLineVertex(lattice, mesh.vertexIds[v]);
  return flags;
}

// A hook is a triangle with a vertex on a triple line or at a quad point.
uint8_t isHook(const std::array<int32_t, 3>& triangle, const std::vector<uint8_t>& tripleVertex) {
  return tripleVertex[triangle[0]] | tripleVertex[triangle[1]] | tripleVertex[triangle[2]];
}

std::vector<uint8_t> hookFlagsOf(const SurfaceMesh& mesh, const SurfaceVertexLattice& lattice) {
  const std::vector<uint8_t> tripleVertex = tripleLineVertexFlags(mesh, lattice);
  std::vector<uint8_t> flags(mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) flags[t] = isHook(mesh.triangles[t], tripleVertex);
  return flags;
}

// Label slices [z0, z1) of the volume as a domain of their own: cubes that
// touch the window's artificial padding (anything but the real void outside
// the volume) are unknown, so every test reaching them refuses.
DomainLabels loadWindow(VolumeReader& volume, int64_t z0, int64_t z1) {
  const VolumeHeader& full = volume.header();
  VolumeHeader header = full;
  header.dims.nz = z1 - z0;
  header.origin[2] = full.origin[2] + full.spacing[2] * static_cast<double>(z0);
  header.knownSlices.clear();
  const int64_t n = header.dims.nz;
  const int64_t knownBegin = z0 == 0 ? 0 : 1;
  const int64_t knownEnd = z1 == full.dims.nz ? n : n - 1;
  DomainLabels domain(header, knownBegin, knownEnd);
  std::vector<int32_t> slice(static_cast<size_t>(full.dims.sliceVoxels()));
  for (int64_t z = z0; z < z1; ++z) {
    volume.readLabels(z, slice);
    domain.setSlice(z - z0, slice);
  }
  return domain;
}

struct BatchOutput {
  std::vector<FacetRecord> records;  // in batch order
  std::vector<int64_t> collapses;
  int64_t windowSlices = 0;
  double seconds = 0;
};

// Simplifies the complete facets of one batch (ascending ids) on their own,
// hooks locked, against one window of label slices spanning the whole batch
// (paper section 5). The window depends on the batch, so a batch is always
// processed whole: by the sweep or as one unit (computeFacetUnit).
BatchOutput simplifyBatch(VolumeReader& volume, const FacetIndex& index, const SurfaceVertexLattice& lattice,
                          const std::vector<int64_t>& batch, const std::vector<OpenFacet*>& facets,
                          const FacetStageOptions& options) {
  const auto start = Clock::now();
  const int64_t nz = volume.header().dims.nz;
  int64_t firstLayer = nz + 1, lastLayer = 0;
  for (int64_t f : batch) {
    firstLayer = std::min(firstLayer, index.entries[f].firstLayer());
    lastLayer = std::max(lastLayer, index.entries[f].lastLayer());
  }
  // Facet vertices lie in voxel slices [firstLayer - 1, lastLayer]; one
  // slice of margin each side, plus the window's unknown border slice.
  const int64_t z0 = std::max<int64_t>(0, firstLayer - 3);
  const int64_t z1 = std::min<int64_t>(nz, lastLayer + 3);
  BatchOutput output;
  output.records.resize(batch.size());
  output.collapses.assign(batch.size(), 0);
  std::optional<DomainLabels> domain;
  if (options.simplify) {
    domain.emplace(loadWindow(volume, z0, z1));
    output.windowSlices = z1 - z0;
  }
  tbb::parallel_for(size_t{0}, batch.size(), [&](size_t i) {
    OpenFacet& facet = *facets[i];
    FacetRecord& record = output.records[i];
    record.inputTriangles = static_cast<int64_t>(facet.mesh.triangles.size());
    if (options.simplify && !facet.mesh.triangles.empty()) {
      SimplifyOptions simplifyOptions = options.simplifyOptions;
      simplifyOptions.lockedTriangles.clear();
      for (size_t t = 0; t < facet.hookFlags.size(); ++t) {
        if (facet.hookFlags[t]) simplifyOptions.lockedTriangles.push_back(static_cast<int32_t>(t));
      }
      // Alone, a facet cannot see its neighbours: keep it in its own tetrahedra.
      simplifyOptions.confineToLabels = index.entries[batch[i]].labels;
      simplifyOptions.slabCells = 0;  // facets run in parallel; each one serially
      simplifyOptions.timeTests = false;
      const SimplifyResult result = simplifySurface(facet.mesh, *domain, simplifyOptions);
      output.collapses[i] = result.stats.collapsesAccepted;
      facet.hookFlags = hookFlagsOf(facet.mesh, lattice);
    }
    record.mesh = std::move(facet.mesh);
    record.hookFlags = std::move(facet.hookFlags);
  });
  output.seconds = since(start);
  return output;
}

void countRecord(const FacetRecord& record, int64_t collapses, FacetStageStats& stats) {
  stats.midpointTriangles += record.inputTriangles;
  stats.outputTriangles += static_cast<int64_t>(record.mesh.triangles.size());
  for (uint8_t flag : record.hookFlags) stats.hookTriangles += flag;
  stats.collapses += collapses;
}

// Routes the triangles of one extracted piece to their open facets; facets
// for which `wanted` is false are skipped. Returns the triangles added.
int64_t routeTriangles(const ExtractResult& piece, const SurfaceVertexLattice& lattice,
                       const std::unordered_map<uint64_t, int64_t>& facetOfPair,
                       const std::function<bool(int64_t facet)>& wanted,
                       std::unordered_map<int64_t, OpenFacet>& open) {
  const SurfaceMesh& mesh = piece.mesh;
  const std::vector<uint8_t> tripleVertex = tripleLineVertexFlags(mesh, lattice);
  int64_t added = 0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto found = facetOfPair.find(pairKey(mesh.triangleLabels[t]));
    if (found == facetOfPair.end()) {
      throw Error(fmt::format("facet index has no entry for labels {} | {}", mesh.triangleLabels[t][0],
                              mesh.triangleLabels[t][1]));
    }
    const int64_t f = found->second;
    if (!wanted(f)) continue;
    OpenFacet& facet = open[f];
    std::array<int32_t, 3> local{};
    for (int c = 0; c < 3; ++c) {
      const int32_t v = mesh.triangles[t][c];
      local[c] = facet.merger.addVertex(mesh.vertexIds[v], mesh.vertices[v]);
    }
    facet.mesh.triangles.push_back(local);
    facet.mesh.triangleLabels.push_back(mesh.triangleLabels[t]);
    facet.hookFlags.push_back(isHook(mesh.triangles[t], tripleVertex));
    ++added;
  }
  return added;
}

std::unordered_map<uint64_t, int64_t> facetsByPair(const FacetIndex& index) {
  std::unordered_map<uint64_t, int64_t> facetOfPair;
  facetOfPair.reserve(index.entries.size());
  for (size_t f = 0; f < index.entries.size(); ++f) facetOfPair.emplace(pairKey(index.entries[f].labels), int64_t(f));
  return facetOfPair;
}

}  // namespace

bool isTripleLineVertex(const VolumeHeader& header, uint64_t vertexId) {
  return isTripleLineVertex(SurfaceVertexLattice(header), vertexId);
}

FacetStageStats runFacetStage(VolumeReader& volume, const FacetIndex& index, FacetStore& store,
                              const FacetStageOptions& options, ProgressSink& progress) {
  const auto start = Clock::now();
  const VolumeHeader& header = volume.header();
  const SurfaceVertexLattice lattice(header);  // vertex ids -> generating element
  const int64_t nz = header.dims.nz;
  if (options.chunkLayers < 1) throw ConfigError("simplify.chunk_layers must be >= 1");
  FacetStageStats stats;
  const int64_t facetCount = static_cast<int64_t>(index.entries.size());
  stats.facets = facetCount;

  std::vector<uint8_t> stored(static_cast<size_t>(facetCount), 0);
  for (int64_t id : store.ids()) {
    if (id < 0 || id >= facetCount) {
      throw InputError(fmt::format("facet store holds facet {}, but the index has {} facets: the work folder "
                                   "belongs to another volume",
                                   id, facetCount));
    }
    stored[static_cast<size_t>(id)] = 1;
    ++stats.facetsFromStore;
  }
  const std::unordered_map<uint64_t, int64_t> facetOfPair = facetsByPair(index);

  // Facets in the order they complete (last layer), ties by id.
  std::vector<int64_t> completion(static_cast<size_t>(facetCount));
  std::iota(completion.begin(), completion.end(), 0);
  std::stable_sort(completion.begin(), completion.end(), [&](int64_t p, int64_t q) {
    return index.entries[p].lastLayer() < index.entries[q].lastLayer();
  });
  size_t nextComplete = 0;

  std::unordered_map<int64_t, OpenFacet> open;
  int64_t openTriangles = 0;
  progress.begin("facets", facetCount);
  int64_t facetsDone = stats.facetsFromStore;

  auto processBatch = [&](std::vector<int64_t>& batch) {
    if (batch.empty()) return;
    std::vector<OpenFacet*> facets(batch.size());
    for (size_t i = 0; i < batch.size(); ++i) facets[i] = &open.at(batch[i]);
    BatchOutput output = simplifyBatch(volume, index, lattice, batch, facets, options);
    stats.simplifySeconds += output.seconds;
    stats.maxWindowSlices = std::max(stats.maxWindowSlices, output.windowSlices);
    auto storeStart = Clock::now();
    std::vector<std::pair<int64_t, const FacetRecord*>> entries;
    entries.reserve(batch.size());
    for (size_t i = 0; i < batch.size(); ++i) {
      entries.emplace_back(batch[i], &output.records[i]);
      countRecord(output.records[i], output.collapses[i], stats);
      openTriangles -= output.records[i].inputTriangles;
      open.erase(batch[i]);
    }
    store.putBatch(entries);
    stats.storeSeconds += since(storeStart);
    ++stats.batches;
    facetsDone += static_cast<int64_t>(batch.size());
    progress.update(facetsDone);
    batch.clear();
    if (options.checkpoint) options.checkpoint();
  };

  std::vector<int64_t> batch;
  for (int64_t layer = 0; layer <= nz; layer += options.chunkLayers) {
    const int64_t layerEnd = std::min(layer + options.chunkLayers, nz + 1);
    // Skip extraction when every facet of these layers is stored already.
    bool needed = false;
    for (size_t k = nextComplete; k < completion.size() && !needed; ++k) {
      const int64_t f = completion[k];
      needed = !stored[f] && index.entries[f].firstLayer() < layerEnd;
    }
    if (needed) {
      auto extractStart = Clock::now();
      ExtractOptions extractOptions;
      extractOptions.layerBegin = layer;
      extractOptions.layerEnd = layerEnd;
      const ExtractResult piece = extractMidpointSurface(volume, extractOptions);
      openTriangles += routeTriangles(piece, lattice, facetOfPair, [&](int64_t f) { return !stored[f]; }, open);
      stats.extractSeconds += since(extractStart);
      stats.maxOpenTriangles = std::max(stats.maxOpenTriangles, openTriangles);
    }
    // Facets whose last layer is below layerEnd are complete.
    while (nextComplete < completion.size() && index.entries[completion[nextComplete]].lastLayer() < layerEnd) {
      const int64_t f = completion[nextComplete++];
      if (stored[f]) continue;
      open[f];  // a pair touching only across a cube diagonal has no triangles: store it empty
      batch.push_back(f);
    }
    std::sort(batch.begin(), batch.end());
    processBatch(batch);
  }
  progress.end();
  if (!open.empty()) throw Error(fmt::format("{} facets left open after the last layer", open.size()));
  stats.seconds = since(start);
  return stats;
}

std::vector<FacetUnit> facetUnits(const FacetIndex& index, const VolumeHeader& header, int64_t chunkLayers) {
  if (chunkLayers < 1) throw ConfigError("simplify.chunk_layers must be >= 1");
  const int64_t nz = header.dims.nz;
  const int64_t chunks = nz / chunkLayers + 1;  // cube layers 0 .. nz
  std::vector<FacetUnit> units(static_cast<size_t>(chunks));
  for (size_t f = 0; f < index.entries.size(); ++f) {
    const FacetIndexEntry& entry = index.entries[f];
    FacetUnit& unit = units[static_cast<size_t>(entry.lastLayer() / chunkLayers)];
    if (unit.facets.empty()) {
      unit.firstLayer = entry.firstLayer();
      unit.lastLayer = entry.lastLayer();
    }
    unit.facets.push_back(static_cast<int64_t>(f));
    unit.firstLayer = std::min(unit.firstLayer, entry.firstLayer());
    unit.lastLayer = std::max(unit.lastLayer, entry.lastLayer());
    unit.cost += kUnitCostPerCube * static_cast<double>(entry.cubes);
  }
  const double layerVoxels = double(header.dims.nx + 2) * double(header.dims.ny + 2);
  std::vector<FacetUnit> nonEmpty;
  for (int64_t c = 0; c < chunks; ++c) {
    FacetUnit& unit = units[static_cast<size_t>(c)];
    if (unit.facets.empty()) continue;
    unit.chunk = c;
    const int64_t extractedLayers = std::min(nz + 1, (c + 1) * chunkLayers) - unit.firstLayer / chunkLayers * chunkLayers;
    unit.cost += kUnitCostPerLayerVoxel * layerVoxels * static_cast<double>(extractedLayers);
    nonEmpty.push_back(std::move(unit));
  }
  return nonEmpty;
}

FacetUnitResult computeFacetUnit(VolumeReader& volume, const FacetIndex& index, const FacetUnit& unit,
                                 const FacetStageOptions& options) {
  const auto start = Clock::now();
  const VolumeHeader& header = volume.header();
  const int64_t nz = header.dims.nz, chunkLayers = options.chunkLayers;
  if (chunkLayers < 1) throw ConfigError("simplify.chunk_layers must be >= 1");
  const SurfaceVertexLattice lattice(header);
  const std::unordered_map<uint64_t, int64_t> facetOfPair = facetsByPair(index);
  std::vector<uint8_t> inUnit(index.entries.size(), 0);
  for (int64_t f : unit.facets) inUnit[static_cast<size_t>(f)] = 1;
  std::unordered_map<int64_t, OpenFacet> open;
  for (int64_t f : unit.facets) open[f];  // a facet without triangles is stored empty
  FacetUnitResult result;
  // The sweep's chunks (same boundaries, same order), so every facet's
  // triangles and vertices arrive in the sweep's order.
  const int64_t unitEnd = std::min(nz + 1, (unit.chunk + 1) * chunkLayers);
  for (int64_t layer = unit.firstLayer / chunkLayers * chunkLayers; layer < unitEnd; layer += chunkLayers) {
    auto extractStart = Clock::now();
    ExtractOptions extractOptions;
    extractOptions.layerBegin = layer;
    extractOptions.layerEnd = std::min(layer + chunkLayers, nz + 1);
    const ExtractResult piece = extractMidpointSurface(volume, extractOptions);
    routeTriangles(piece, lattice, facetOfPair, [&](int64_t f) { return inUnit[static_cast<size_t>(f)] != 0; }, open);
    result.extractSeconds += since(extractStart);
  }
  std::vector<OpenFacet*> facets;
  for (int64_t f : unit.facets) facets.push_back(&open.at(f));
  BatchOutput output = simplifyBatch(volume, index, lattice, unit.facets, facets, options);
  result.simplifySeconds = output.seconds;
  for (size_t i = 0; i < unit.facets.size(); ++i) {
    result.collapses += output.collapses[i];
    result.records.emplace_back(unit.facets[i], std::move(output.records[i]));
  }
  result.seconds = since(start);
  return result;
}

SurfaceMesh glueFacets(const FacetStore& store, GlueStats* stats) {
  const auto start = Clock::now();
  SurfaceMesh glued;
  MeshMerger merger(glued);
  int64_t facets = 0, shared = 0;
  store.forEach([&](int64_t facetId, const FacetRecord& record) {
    const SurfaceMesh& mesh = record.mesh;
    std::vector<int32_t> remap(mesh.vertices.size());
    for (size_t v = 0; v < mesh.vertices.size(); ++v) {
      bool inserted = false;
      remap[v] = merger.addVertex(mesh.vertexIds[v], mesh.vertices[v], &inserted);
      if (inserted) continue;
      ++shared;
      if (glued.vertices[remap[v]] != mesh.vertices[v]) {
        throw InputError(fmt::format("glue: facet {} moved shared vertex {} (a hook vertex must stay fixed)", facetId,
                                     mesh.vertexIds[v]));
      }
    }
    for (const auto& tri : mesh.triangles) glued.triangles.push_back({remap[tri[0]], remap[tri[1]], remap[tri[2]]});
    glued.triangleLabels.insert(glued.triangleLabels.end(), mesh.triangleLabels.begin(), mesh.triangleLabels.end());
    ++facets;
  });
  if (stats) {
    stats->facets = facets;
    stats->triangles = static_cast<int64_t>(glued.triangles.size());
    stats->vertices = static_cast<int64_t>(glued.vertices.size());
    stats->sharedVertices = shared;
    stats->seconds = since(start);
  }
  return glued;
}

}  // namespace grainmesh
