#include "grainmesh/pipeline/facet_stage.hpp"

#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <numeric>
#include <optional>
#include <tuple>
#include <unordered_map>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/extract/tet_domain.hpp"
#include "grainmesh/io/slice_cache.hpp"
#include "grainmesh/mesh/mesh_merge.hpp"
#include "grainmesh/simplify/collision.hpp"
#include "grainmesh/util/hash.hpp"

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
// A batch is stored in transactions of about this size: LMDB's written
// pages stay resident until the store drops them after a commit.
constexpr int64_t kStoreTransactionBytes = int64_t{32} << 20;
// Cube layers extracted at a time within a chunk.
constexpr int64_t kPieceLayers = 2;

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

// The voxel box a facet is simplified in: its cubes' voxels and two more on
// every side (clamped to the volume, whose faces then hold the real void).
std::pair<std::array<int64_t, 3>, std::array<int64_t, 3>> facetDomainBox(const FacetIndexEntry& entry,
                                                                         const VolumeHeader& header) {
  const std::array<int64_t, 3> n{header.dims.nx, header.dims.ny, header.dims.nz};
  std::array<int64_t, 3> begin{}, end{};
  for (int a = 0; a < 3; ++a) {
    begin[a] = std::max<int64_t>(0, entry.cubeMin[a] - 2);
    end[a] = std::min<int64_t>(n[a], entry.cubeMax[a] + 4);
  }
  return {begin, end};
}

struct BatchOutput {
  std::vector<FacetRecord> records;  // in batch order
  std::vector<int64_t> collapses;
  int64_t windowSlices = 0;
  double seconds = 0;
};

// Simplifies complete facets (ascending ids) on their own, hooks locked
// (paper section 5). One window of label slices is read for all of them, and
// each facet is simplified against a crop of it around its own cubes, so its
// result depends on the facet alone, not on which facets share the window:
// the sweep's batches and a distributed run's units give the same records.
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
  // Facet vertices lie in voxel slices [firstLayer - 1, lastLayer]; every
  // facet's crop (facetDomainBox) lies strictly inside the window's known
  // slices, so the window's own border never shows in a crop.
  const int64_t z0 = std::max<int64_t>(0, firstLayer - 4);
  const int64_t z1 = std::min<int64_t>(nz, lastLayer + 4);
  BatchOutput output;
  output.records.resize(batch.size());
  output.collapses.assign(batch.size(), 0);
  // The window: slices [z0, z1) over the batch's facet boxes in x and y.
  // Cubes reaching beyond it are unknown (refused) unless they reach the
  // volume's faces; a facet's crop takes the same state at the same faces
  // whatever the window, so the result does not depend on the batch.
  std::array<int64_t, 3> windowBegin{volume.header().dims.nx, volume.header().dims.ny, z0};
  std::array<int64_t, 3> windowEnd{0, 0, z1};
  for (int64_t f : batch) {
    const auto [begin, end] = facetDomainBox(index.entries[f], volume.header());
    for (int a = 0; a < 2; ++a) {
      windowBegin[a] = std::min(windowBegin[a], begin[a]);
      windowEnd[a] = std::max(windowEnd[a], end[a]);
    }
  }
  std::optional<DomainLabels> domain;
  if (options.simplify) {
    domain.emplace(DomainLabels::fromVolumeBox(volume, windowBegin, windowEnd));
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
      auto [begin, end] = facetDomainBox(index.entries[batch[i]], volume.header());
      for (int a = 0; a < 3; ++a) {
        begin[a] -= windowBegin[a];
        end[a] -= windowBegin[a];
      }
      const DomainLabels facetDomain = domain->crop(begin, end);
      const SimplifyResult result = simplifySurface(facet.mesh, facetDomain, simplifyOptions);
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
      local[c] = facet.merger.addVertex(mesh.vertexIds[v], mesh.vertices[v]).index;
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

std::vector<FacetTile> facetTiles(const FacetIndex& index, const VolumeHeader& header, int64_t tileCubes) {
  const int64_t facetCount = static_cast<int64_t>(index.entries.size());
  if (tileCubes <= 0) {
    FacetTile whole;
    whole.facets.resize(static_cast<size_t>(facetCount));
    std::iota(whole.facets.begin(), whole.facets.end(), int64_t{0});
    return {std::move(whole)};
  }
  // Cube corners run from -1 (the void padding) to n - 1.
  const int64_t tilesX = (header.dims.nx + 1 + tileCubes - 1) / tileCubes;
  const int64_t tilesY = (header.dims.ny + 1 + tileCubes - 1) / tileCubes;
  std::vector<FacetTile> tiles(static_cast<size_t>(tilesX * tilesY));
  for (int64_t f = 0; f < facetCount; ++f) {
    const FacetIndexEntry& entry = index.entries[static_cast<size_t>(f)];
    const int64_t tx = (entry.cubeMin[0] + 1) / tileCubes, ty = (entry.cubeMin[1] + 1) / tileCubes;
    FacetTile& tile = tiles[static_cast<size_t>(ty * tilesX + tx)];
    tile.facets.push_back(f);
    std::array<int64_t, 4> rect = tile.cubeRect.value_or(
        std::array<int64_t, 4>{entry.cubeMin[0], entry.cubeMin[1], entry.cubeMax[0] + 1, entry.cubeMax[1] + 1});
    rect[0] = std::min(rect[0], entry.cubeMin[0]);
    rect[1] = std::min(rect[1], entry.cubeMin[1]);
    rect[2] = std::max(rect[2], entry.cubeMax[0] + 1);
    rect[3] = std::max(rect[3], entry.cubeMax[1] + 1);
    tile.cubeRect = rect;
  }
  std::erase_if(tiles, [](const FacetTile& tile) { return tile.facets.empty(); });
  return tiles;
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
  // What earlier runs stored counts as if this run had made it, so a resumed
  // run reports the same triangle totals as one that was never stopped.
  store.forEachSummary([&](int64_t id, const FacetRecordSummary& summary) {
    if (id < 0 || id >= facetCount) {
      throw InputError(fmt::format("facet store holds facet {}, but the index has {} facets: the work folder "
                                   "belongs to another volume",
                                   id, facetCount));
    }
    stored[static_cast<size_t>(id)] = 1;
    ++stats.facetsFromStore;
    stats.midpointTriangles += summary.inputTriangles;
    stats.outputTriangles += summary.triangles;
    stats.hookTriangles += summary.hookTriangles;
  });
  const std::unordered_map<uint64_t, int64_t> facetOfPair = facetsByPair(index);
  const std::vector<FacetTile> tiles = facetTiles(index, header, options.tileCubes);
  stats.tiles = static_cast<int64_t>(tiles.size());
  // Recent slices stay decoded: a chunk's extraction and the windows of the
  // batches after it read mostly the same slices (a window spans at most the
  // tallest facet, a chunk and the margins).
  int64_t tallest = 1;
  for (const FacetIndexEntry& entry : index.entries) tallest = std::max(tallest, entry.lastLayer() - entry.firstLayer() + 1);
  SliceCacheReader cache(volume, tallest + options.chunkLayers + 10);

  std::unordered_map<int64_t, OpenFacet> open;
  int64_t openTriangles = 0;
  progress.begin("facets", facetCount);
  int64_t facetsDone = stats.facetsFromStore;

  auto processBatch = [&](std::vector<int64_t>& batch) {
    if (batch.empty()) return;
    std::vector<OpenFacet*> facets(batch.size());
    for (size_t i = 0; i < batch.size(); ++i) facets[i] = &open.at(batch[i]);
    BatchOutput output = simplifyBatch(cache, index, lattice, batch, facets, options);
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
    // Each record depends on its facet alone, so a crash between two commits
    // only leaves fewer facets to redo.
    FacetPutOptions putOptions;
    putOptions.transactionBytes = kStoreTransactionBytes;
    store.putBatch(entries, putOptions);
    stats.storeSeconds += since(storeStart);
    ++stats.batches;
    facetsDone += static_cast<int64_t>(batch.size());
    progress.update(facetsDone);
    batch.clear();
    if (options.checkpoint) options.checkpoint();
  };

  std::vector<uint8_t> inTile(static_cast<size_t>(facetCount), 0);
  std::vector<int64_t> batch;
  for (const FacetTile& tile : tiles) {
    // The tile's facets in the order they complete (last layer), ties by id.
    std::vector<int64_t> completion = tile.facets;
    std::stable_sort(completion.begin(), completion.end(), [&](int64_t p, int64_t q) {
      return index.entries[p].lastLayer() < index.entries[q].lastLayer();
    });
    for (int64_t f : tile.facets) inTile[static_cast<size_t>(f)] = 1;
    size_t nextComplete = 0;
    for (int64_t layer = 0; layer <= nz && nextComplete < completion.size(); layer += options.chunkLayers) {
      const int64_t layerEnd = std::min(layer + options.chunkLayers, nz + 1);
      // Skip extraction when every facet of these layers is stored already.
      bool needed = false;
      for (size_t k = nextComplete; k < completion.size() && !needed; ++k) {
        const int64_t f = completion[k];
        needed = !stored[f] && index.entries[f].firstLayer() < layerEnd;
      }
      if (needed) {
        auto extractStart = Clock::now();
        // A few layers per piece: the piece's own mesh is transient, routed
        // into the open facets and dropped (pieces of consecutive layers
        // merge into exactly the chunk's mesh, in the same triangle order;
        // a facet's triangles come in the same order for any rectangle).
        for (int64_t pieceBegin = layer; pieceBegin < layerEnd; pieceBegin += kPieceLayers) {
          ExtractOptions extractOptions;
          extractOptions.layerBegin = pieceBegin;
          extractOptions.layerEnd = std::min(pieceBegin + kPieceLayers, layerEnd);
          extractOptions.cubeRect = tile.cubeRect;
          extractOptions.positions = options.simplifyOptions.positions;
          const ExtractResult piece = extractMidpointSurface(cache, extractOptions);
          openTriangles += routeTriangles(
              piece, lattice, facetOfPair, [&](int64_t f) { return inTile[static_cast<size_t>(f)] && !stored[f]; },
              open);
        }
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
    for (int64_t f : tile.facets) inTile[static_cast<size_t>(f)] = 0;
  }
  stats.sliceReads = cache.stats().misses;
  progress.end();
  if (!open.empty()) throw Error(fmt::format("{} facets left open after the last layer", open.size()));
  stats.seconds = since(start);
  return stats;
}

uint64_t FacetUnit::key() const {
  // Over the ids' bytes, least significant first.
  uint64_t hash = kHashOffset;
  for (int64_t id : facets) {
    char bytes[8];
    for (int k = 0; k < 8; ++k) bytes[k] = static_cast<char>(static_cast<uint64_t>(id) >> (8 * k) & 0xff);
    hash = hashBytes(std::string_view(bytes, 8), hash);
  }
  return hash;
}

std::vector<FacetUnit> facetUnits(const FacetIndex& index, const VolumeHeader& header, std::span<const int64_t> facets,
                                  const FacetUnitOptions& options) {
  if (options.slabLayers < 1) throw ConfigError("facet units: slabLayers must be >= 1");
  auto facetCost = [&](int64_t f) {
    const FacetIndexEntry& entry = index.entries[static_cast<size_t>(f)];
    const double area = double(entry.cubeMax[0] - entry.cubeMin[0] + 1) * double(entry.cubeMax[1] - entry.cubeMin[1] + 1);
    return kUnitCostPerCube * double(entry.cubes) +
           kUnitCostPerLayerVoxel * area * double(entry.lastLayer() - entry.firstLayer() + 1);
  };
  double total = 0;
  for (int64_t f : facets) total += facetCost(f);
  const double target = options.targetUnits > 0 ? total / double(options.targetUnits) : 0.0;
  // Compact units: facets by the slab of their last layer, then by the x of
  // their centre; a unit is cut once it reaches the target cost.
  std::vector<int64_t> order(facets.begin(), facets.end());
  auto slab = [&](int64_t f) { return index.entries[static_cast<size_t>(f)].lastLayer() / options.slabLayers; };
  auto centreX = [&](int64_t f) {
    const FacetIndexEntry& entry = index.entries[static_cast<size_t>(f)];
    return entry.cubeMin[0] + entry.cubeMax[0];
  };
  std::sort(order.begin(), order.end(), [&](int64_t p, int64_t q) {
    return std::make_tuple(slab(p), centreX(p), p) < std::make_tuple(slab(q), centreX(q), q);
  });
  std::vector<FacetUnit> units;
  FacetUnit current;
  double currentCost = 0;
  auto close = [&] {
    if (current.facets.empty()) return;
    std::sort(current.facets.begin(), current.facets.end());
    current.firstLayer = header.dims.nz + 1;
    current.lastLayer = 0;
    current.cubeRect = {header.dims.nx, header.dims.ny, -1, -1};
    for (int64_t f : current.facets) {
      const FacetIndexEntry& entry = index.entries[static_cast<size_t>(f)];
      current.firstLayer = std::min(current.firstLayer, entry.firstLayer());
      current.lastLayer = std::max(current.lastLayer, entry.lastLayer());
      current.cubeRect[0] = std::min(current.cubeRect[0], entry.cubeMin[0]);
      current.cubeRect[1] = std::min(current.cubeRect[1], entry.cubeMin[1]);
      current.cubeRect[2] = std::max(current.cubeRect[2], entry.cubeMax[0] + 1);
      current.cubeRect[3] = std::max(current.cubeRect[3], entry.cubeMax[1] + 1);
    }
    const double rectArea = double(current.cubeRect[2] - current.cubeRect[0]) * double(current.cubeRect[3] - current.cubeRect[1]);
    current.cost = currentCost + kUnitCostPerLayerVoxel * rectArea * double(current.lastLayer - current.firstLayer + 1);
    units.push_back(std::move(current));
    current = FacetUnit{};
    currentCost = 0;
  };
  for (size_t k = 0; k < order.size(); ++k) {
    if (k > 0 && slab(order[k]) != slab(order[k - 1])) close();
    current.facets.push_back(order[k]);
    currentCost += facetCost(order[k]);
    if (currentCost >= target) close();
  }
  close();
  return units;
}

FacetUnitResult computeFacetUnit(VolumeReader& volume, const FacetIndex& index, const FacetUnit& unit,
                                 const FacetStageOptions& options) {
  const auto start = Clock::now();
  const VolumeHeader& header = volume.header();
  const SurfaceVertexLattice lattice(header);
  const std::unordered_map<uint64_t, int64_t> facetOfPair = facetsByPair(index);
  std::vector<uint8_t> inUnit(index.entries.size(), 0);
  for (int64_t f : unit.facets) inUnit[static_cast<size_t>(f)] = 1;
  std::unordered_map<int64_t, OpenFacet> open;
  for (int64_t f : unit.facets) open[f];  // a facet without triangles is stored empty
  FacetUnitResult result;
  // The unit's cubes only: each facet's triangles arrive in the order of the
  // whole volume's extraction (layers ascending, then y, x within a layer).
  auto extractStart = Clock::now();
  ExtractOptions extractOptions;
  extractOptions.layerBegin = unit.firstLayer;
  extractOptions.layerEnd = unit.lastLayer + 1;
  extractOptions.cubeRect = unit.cubeRect;
  extractOptions.positions = options.simplifyOptions.positions;
  const ExtractResult piece = extractMidpointSurface(volume, extractOptions);
  routeTriangles(piece, lattice, facetOfPair, [&](int64_t f) { return inUnit[static_cast<size_t>(f)] != 0; }, open);
  result.extractSeconds = since(extractStart);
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
      const MeshMerger::AddedVertex added = merger.addVertex(mesh.vertexIds[v], mesh.vertices[v]);
      remap[v] = added.index;
      if (added.inserted) continue;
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
