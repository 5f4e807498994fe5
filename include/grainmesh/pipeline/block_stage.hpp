#pragma once
// Block-wise glue and whole-surface simplification of the out-of-core
// pipeline (paper section 5, issue 6), for glued surfaces larger than the
// memory budget.
//
// The glued surface lives in a BlockStore (LMDB, docs/formats.md): its
// triangles, with their vertices' deterministic ids and positions, bucketed
// by the store cell (a cube of cellVoxels voxels) holding their centroid.
// buildBlockStore fills it from the FacetStore facet by facet (the glue: the
// hooks of facets meeting at a triple line share those vertex ids, so a block
// re-glues exactly); the whole surface is never in memory.
//
// runBlockPasses then simplifies the surface block by block, twice: blocks of
// blockCells cells, then the same grid shifted by half a block (so the first
// pass's block borders lie inside a block). For block B, with Lbox = B grown
// by marginVoxels:
//  - loaded: every cell whose triangles' bounding box meets Lbox, so every
//    triangle meeting Lbox is loaded;
//  - free: a vertex strictly inside B whose neighbours all lie in Lbox; every
//    other vertex is locked. A free vertex's star is complete (its triangles
//    meet B), and so is the star of each of its neighbours (they lie in
//    Lbox); collapses and moves only change stars of free vertices and the
//    link test looks at the stars of an edge's two ends, so every topology
//    test sees the true surface. That stays true as free vertices absorb
//    other free vertices.
//  - domain: the real labels of a voxel box holding every loaded vertex
//    (DomainLabels::fromVolumeBox), so the collision tests are the exact ones
//    of the whole volume wherever a modification can go;
//  - check: afterwards every surviving free vertex must lie in Lbox. A changed
//    triangle's corners are free vertices or locked neighbours of free ones
//    (in Lbox), so every changed triangle lies in Lbox and cannot meet a
//    triangle that was not loaded; the loaded ones were tested. If the check
//    fails the block is redone with B shrunk by the margin, then left as it
//    was. Domain vertices are never swept (a test independent of labels), so
//    every voxel centre keeps its side.
// Each block is written back in one transaction together with the pass's
// progress, so a crash or kill -9 leaves whole blocks only and resume
// continues with the next block. Blocks run one after another in a fixed
// order; simplifySurface inside a block is deterministic for any thread
// count, so the result is too.
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/pipeline/facet_store.hpp"
#include "grainmesh/simplify/simplify.hpp"
#include "grainmesh/util/progress.hpp"

namespace grainmesh {

// Store cells cover voxel indices -1 .. n (the void padding included):
// cell i along an axis holds index coordinates [i * cellVoxels - 1,
// (i + 1) * cellVoxels - 1).
struct BlockStoreLayout {
  int64_t cellVoxels = 0;
  std::array<int64_t, 3> cells{};  // per axis (x, y, z)
  int64_t cellCount() const { return cells[0] * cells[1] * cells[2]; }
};

// Layout for a volume: cells of `cellVoxels` (0: 4 voxels, larger for big
// volumes so the cell table stays under ~300,000 cells).
BlockStoreLayout blockStoreLayout(const VolumeHeader& header, int64_t cellVoxels = 0);

// The cell (linear index, x fastest) holding point p, clamped to the grid.
int64_t cellOfPoint(const BlockStoreLayout& layout, const VolumeHeader& header, const Vec3& p);

struct BlockCellInfo {
  int64_t triangles = 0;
  uint32_t nextChunk = 0;  // sequence number of the cell's next chunk
  Vec3 lo{}, hi{};         // bounding box of the cell's triangles (when triangles > 0)
};

struct BlockStoreOptions {
  uint64_t mapSizeBytes = uint64_t{1} << 40;  // reserved address space (sparse file)
};

class BlockStore {
 public:
  // Opens (creating if needed) the store in `folder`. Throws ResourceError.
  explicit BlockStore(const std::filesystem::path& folder, const BlockStoreOptions& options = {});
  ~BlockStore();
  BlockStore(const BlockStore&) = delete;
  BlockStore& operator=(const BlockStore&) = delete;

  // Empties the store and sets its layout (one transaction).
  void reset(const BlockStoreLayout& layout);
  // cellVoxels == 0 until reset.
  const BlockStoreLayout& layout() const;
  const std::vector<BlockCellInfo>& cells() const;
  int64_t triangleCount() const;

  // Chunks (meshes with vertexIds) of one cell, in order.
  void forEachChunk(int64_t cell, const std::function<void(const SurfaceMesh& chunk)>& visit) const;
  // Every chunk, by cell then order.
  void forEachChunk(const std::function<void(int64_t cell, const SurfaceMesh& chunk)>& visit) const;
  // One transaction: removes every chunk of the `replaced` cells, appends
  // `chunks` (cell, mesh with vertexIds) and writes `meta`.
  void update(std::span<const int64_t> replaced, std::span<const std::pair<int64_t, SurfaceMesh>> chunks,
              std::span<const std::pair<std::string, std::string>> meta = {});
  std::optional<std::string> getMeta(const std::string& key) const;

  // Drops the store's file pages from this process's resident set (they stay
  // in the page cache): reading the store through LMDB's map would otherwise
  // count all of it against the memory budget.
  void releaseMappedPages() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Serialised chunk (docs/formats.md). Decode throws InputError when corrupt.
std::vector<uint8_t> encodeBlockChunk(const SurfaceMesh& chunk);
SurfaceMesh decodeBlockChunk(std::span<const uint8_t> bytes);


struct BlockBuildOptions {
  BlockStoreLayout layout;
  int64_t bufferTriangles = int64_t{1} << 21;  // triangles buffered between store transactions
};

struct BlockBuildStats {
  int64_t facets = 0, triangles = 0, chunks = 0, flushes = 0;
  double seconds = 0;
};

// Resets `store` and fills it with every facet of `facets` (ascending id).
BlockBuildStats buildBlockStore(const FacetStore& facets, const VolumeHeader& header, BlockStore& store,
                                const BlockBuildOptions& options);

// Memory model of one block (bytes), calibrated on measured runs.
int64_t blockMemoryBytes(int64_t loadedTriangles, int64_t domainVoxels);

struct BlockPlanOptions {
  int64_t memoryBytes = 0;   // budget for one block
  int64_t blockVoxels = 0;   // fixed block edge (0: the largest that fits)
  int64_t marginVoxels = 16;
  int64_t minBlockVoxels = 16;
};

struct BlockPlan {
  int64_t blockCells = 0;
  int64_t marginVoxels = 0;
  std::array<std::array<int64_t, 3>, 2> blocks{};  // per pass and axis
  int64_t blockCount() const;
  // Estimates for the worst block (upper bounds from the cell table).
  int64_t maxLoadedTriangles = 0, maxDomainVoxels = 0, maxBlockBytes = 0;
};

// The largest block whose worst case fits options.memoryBytes (or the fixed
// one). Throws ResourceError naming the budget when even the smallest block
// does not fit.
BlockPlan planBlocks(const BlockStore& store, const VolumeHeader& header, const BlockPlanOptions& options);

struct BlockStageOptions {
  BlockPlan plan;
  SimplifyOptions simplifyOptions;  // lockedVertices/lockedTriangles are set per block
  // The second pass frees only vertices within this many voxels of a face
  // between two first-pass blocks (the seams it is there for); 0: all.
  int64_t seamVoxels = 8;
  // Called after every committed block (a unit boundary); may throw
  // InterruptedError.
  std::function<void()> checkpoint;
};

// Where a block's time went: reading the cells, the labels, simplifying
// (every attempt; of it, the serial phases and the final sweeps, see
// SimplifyStats), writing the result back. Sums over blocks and rounds.
struct BlockTimes {
  double loadSeconds = 0, domainSeconds = 0, simplifySeconds = 0, storeSeconds = 0;
  double serialSeconds = 0, sweepSeconds = 0;
  int64_t sweepCollapses = 0;
  BlockTimes& operator+=(const BlockTimes& other);
};

struct BlockResult {
  int pass = 0;
  int64_t block = 0;
  int64_t loadedTriangles = 0, freeVertices = 0, outputTriangles = 0, collapses = 0, domainVoxels = 0;
  int attempts = 0;     // simplifications run (a failed containment check retries)
  bool changed = false; // false: nothing free, or left as it was
  BlockTimes times;
  double seconds = 0;
};

struct BlockPassStats {
  int64_t blocks = 0, blocksFromStore = 0;  // resumed: done before
  int64_t inputTriangles = 0, outputTriangles = 0;  // of the whole store, before and after
  int64_t collapses = 0, retries = 0, unchangedBlocks = 0;
  int64_t maxLoadedTriangles = 0, maxDomainVoxels = 0;
  BlockTimes times;
  double seconds = 0;
};

// Runs (or continues, from the store's recorded progress) both passes.
BlockPassStats runBlockPasses(VolumeReader& volume, BlockStore& store, const BlockStageOptions& options,
                              ProgressSink& progress = nullProgress(),
                              const std::function<void(const BlockResult&)>& blockDone = {});

// The whole stored surface as one mesh (cells in order, vertices merged by id).
SurfaceMesh assembleBlockSurface(const BlockStore& store);

}  // namespace grainmesh
