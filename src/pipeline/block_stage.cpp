#include "grainmesh/pipeline/block_stage.hpp"

#include <fmt/format.h>
#include <lmdb.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <sstream>
#include <unordered_map>

#include "grainmesh/errors.hpp"
#include "grainmesh/util/memory.hpp"
#include "pipeline/lmdb_records.hpp"
#include "grainmesh/simplify/collision.hpp"

namespace grainmesh {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

constexpr uint32_t kChunkMagic = 0x47424331;  // "GBC1"
constexpr double kInfinity = std::numeric_limits<double>::infinity();

constexpr const char* kStoreName = "block store";
void check(int rc, const std::string& what) { lmdb_records::check(rc, kStoreName, what); }

using lmdb_records::getBigEndian;
using lmdb_records::PageReleaseCadence;
using lmdb_records::putBigEndian;
std::array<uint8_t, 8> cellKey(int64_t cell) {
  std::array<uint8_t, 8> key{};
  putBigEndian(key.data(), static_cast<uint64_t>(cell), 8);
  return key;
}
std::array<uint8_t, 12> chunkKey(int64_t cell, uint32_t sequence) {
  std::array<uint8_t, 12> key{};
  putBigEndian(key.data(), static_cast<uint64_t>(cell), 8);
  putBigEndian(key.data() + 8, sequence, 4);
  return key;
}

using lmdb_records::append;
using lmdb_records::Reader;
using lmdb_records::Txn;

// The per-cell record of the cells table: triangles, next chunk, box.
constexpr size_t kCellInfoBytes = 8 + 4 + 4 + 48;
std::array<uint8_t, kCellInfoBytes> encodeCellInfo(const BlockCellInfo& info) {
  std::array<uint8_t, kCellInfoBytes> out{};
  std::memcpy(out.data(), &info.triangles, 8);
  std::memcpy(out.data() + 8, &info.nextChunk, 4);
  std::memcpy(out.data() + 16, info.lo.data(), 24);
  std::memcpy(out.data() + 40, info.hi.data(), 24);
  return out;
}
BlockCellInfo decodeCellInfo(const MDB_val& value) {
  if (value.mv_size != kCellInfoBytes) throw InputError("block store: corrupt cell record");
  BlockCellInfo info;
  const auto* bytes = static_cast<const uint8_t*>(value.mv_data);
  std::memcpy(&info.triangles, bytes, 8);
  std::memcpy(&info.nextChunk, bytes + 8, 4);
  std::memcpy(info.lo.data(), bytes + 16, 24);
  std::memcpy(info.hi.data(), bytes + 40, 24);
  return info;
}

void includeTriangleBox(const SurfaceMesh& mesh, BlockCellInfo& info) {
  for (const auto& tri : mesh.triangles) {
    for (int32_t v : tri) {
      const Vec3& p = mesh.vertices[static_cast<size_t>(v)];
      for (int a = 0; a < 3; ++a) {
        info.lo[a] = std::min(info.lo[a], p[a]);
        info.hi[a] = std::max(info.hi[a], p[a]);
      }
    }
  }
}

BlockCellInfo emptyCell() {
  BlockCellInfo info;
  info.lo = {kInfinity, kInfinity, kInfinity};
  info.hi = {-kInfinity, -kInfinity, -kInfinity};
  return info;
}

std::string layoutText(const BlockStoreLayout& layout) {
  return fmt::format("{} {} {} {}", layout.cellVoxels, layout.cells[0], layout.cells[1], layout.cells[2]);
}

}  // namespace

BlockStoreLayout blockStoreLayout(const VolumeHeader& header, int64_t cellVoxels) {
  const Dims& d = header.dims;
  if (cellVoxels <= 0) {
    cellVoxels = 4;
    const double padded = double(d.nx + 2) * double(d.ny + 2) * double(d.nz + 2);
    while (padded / std::pow(double(cellVoxels), 3) > 300000) ++cellVoxels;
  }
  BlockStoreLayout layout;
  layout.cellVoxels = cellVoxels;
  const std::array<int64_t, 3> n{d.nx, d.ny, d.nz};
  for (int a = 0; a < 3; ++a) layout.cells[a] = (n[a] + 2 + cellVoxels - 1) / cellVoxels;
  return layout;
}

int64_t cellOfPoint(const BlockStoreLayout& layout, const VolumeHeader& header, const Vec3& p) {
  std::array<int64_t, 3> c{};
  for (int a = 0; a < 3; ++a) {
    const double index = (p[a] - header.origin[a]) / header.spacing[a] + 1;
    const double cell = std::floor(index / static_cast<double>(layout.cellVoxels));
    c[a] = std::clamp<int64_t>(std::isfinite(cell) ? static_cast<int64_t>(std::clamp(cell, -1.0, 1e15)) : 0, 0,
                               layout.cells[a] - 1);
  }
  return (c[2] * layout.cells[1] + c[1]) * layout.cells[0] + c[0];
}

std::vector<uint8_t> encodeBlockChunk(const SurfaceMesh& chunk) {
  if (chunk.vertexIds.size() != chunk.vertices.size() || chunk.triangleLabels.size() != chunk.triangles.size()) {
    throw std::invalid_argument("encodeBlockChunk: inconsistent chunk");
  }
  std::vector<uint8_t> out;
  const uint64_t vertices = chunk.vertices.size(), triangles = chunk.triangles.size();
  out.reserve(20 + vertices * 32 + triangles * 20);
  append(out, &kChunkMagic, 1);
  append(out, &vertices, 1);
  append(out, &triangles, 1);
  lmdb_records::appendMeshArrays(out, chunk);
  return out;
}

SurfaceMesh decodeBlockChunk(std::span<const uint8_t> bytes) {
  Reader reader(bytes, kStoreName);
  if (reader.value<uint32_t>() != kChunkMagic) throw InputError("block store: not a chunk (bad magic)");
  const auto vertices = reader.value<uint64_t>();
  const auto triangles = reader.value<uint64_t>();
  if (vertices > bytes.size() || triangles > bytes.size()) throw InputError("block store: corrupt chunk");
  SurfaceMesh chunk;
  lmdb_records::readMeshArrays(reader, vertices, triangles, chunk, kStoreName);
  if (!reader.atEnd()) throw InputError("block store: trailing bytes in a chunk");
  return chunk;
}

struct BlockStore::Impl {
  MDB_env* env = nullptr;
  MDB_dbi chunks = 0, cells = 0, meta = 0;
  std::filesystem::path folder;
  BlockStoreLayout layout;
  std::vector<BlockCellInfo> cellInfo;
  int64_t triangles = 0;
  ~Impl() {
    if (env) mdb_env_close(env);
  }
  void putMeta(MDB_txn* txn, const std::string& key, const std::string& value) {
    MDB_val k{key.size(), const_cast<char*>(key.data())};
    MDB_val v{value.size(), const_cast<char*>(value.data())};
    check(mdb_put(txn, meta, &k, &v, 0), "write meta " + key);
  }
};

BlockStore::BlockStore(const std::filesystem::path& folder, const BlockStoreOptions& options)
    : impl_(std::make_unique<Impl>()) {
  impl_->folder = folder;
  impl_->env = lmdb_records::openEnvironment(kStoreName, folder, options.mapSizeBytes);
  Txn txn(kStoreName, impl_->env, 0);
  check(mdb_dbi_open(txn.txn, "chunks", MDB_CREATE, &impl_->chunks), "open chunks table");
  check(mdb_dbi_open(txn.txn, "cells", MDB_CREATE, &impl_->cells), "open cells table");
  check(mdb_dbi_open(txn.txn, "meta", MDB_CREATE, &impl_->meta), "open meta table");
  txn.commit();
  if (const auto text = getMeta("layout")) {
    std::istringstream in(*text);
    BlockStoreLayout& layout = impl_->layout;
    in >> layout.cellVoxels >> layout.cells[0] >> layout.cells[1] >> layout.cells[2];
    if (!in || layout.cellVoxels <= 0 || layout.cellCount() <= 0 || layout.cellCount() > (int64_t{1} << 32)) {
      throw InputError(fmt::format("block store {}: corrupt layout \"{}\"", folder.string(), *text));
    }
    impl_->cellInfo.assign(static_cast<size_t>(layout.cellCount()), emptyCell());
    Txn read(kStoreName, impl_->env, MDB_RDONLY);
    MDB_cursor* cursor = nullptr;
    check(mdb_cursor_open(read.txn, impl_->cells, &cursor), "open cursor");
    MDB_val k{}, v{};
    for (int r = mdb_cursor_get(cursor, &k, &v, MDB_FIRST); r == MDB_SUCCESS;
         r = mdb_cursor_get(cursor, &k, &v, MDB_NEXT)) {
      const auto cell = static_cast<int64_t>(getBigEndian(static_cast<const uint8_t*>(k.mv_data), 8));
      if (k.mv_size != 8 || cell < 0 || cell >= layout.cellCount()) {
        mdb_cursor_close(cursor);
        throw InputError("block store: corrupt cell key");
      }
      impl_->cellInfo[static_cast<size_t>(cell)] = decodeCellInfo(v);
      impl_->triangles += impl_->cellInfo[static_cast<size_t>(cell)].triangles;
    }
    mdb_cursor_close(cursor);
    releaseMappedPages();
  }
}

BlockStore::~BlockStore() = default;

void BlockStore::reset(const BlockStoreLayout& layout) {
  if (layout.cellVoxels <= 0 || layout.cellCount() <= 0) throw ConfigError("block store: empty layout");
  Txn txn(kStoreName, impl_->env, 0);
  check(mdb_drop(txn.txn, impl_->chunks, 0), "clear chunks");
  check(mdb_drop(txn.txn, impl_->cells, 0), "clear cells");
  check(mdb_drop(txn.txn, impl_->meta, 0), "clear meta");
  impl_->putMeta(txn.txn, "layout", layoutText(layout));
  txn.commit();
  impl_->layout = layout;
  impl_->cellInfo.assign(static_cast<size_t>(layout.cellCount()), emptyCell());
  impl_->triangles = 0;
}

const BlockStoreLayout& BlockStore::layout() const { return impl_->layout; }
const std::vector<BlockCellInfo>& BlockStore::cells() const { return impl_->cellInfo; }
int64_t BlockStore::triangleCount() const { return impl_->triangles; }

void BlockStore::forEachChunk(int64_t cell, const std::function<void(const SurfaceMesh&)>& visit) const {
  const BlockCellInfo& info = impl_->cellInfo.at(static_cast<size_t>(cell));
  Txn txn(kStoreName, impl_->env, MDB_RDONLY);
  for (uint32_t s = 0; s < info.nextChunk; ++s) {
    auto key = chunkKey(cell, s);
    MDB_val k{key.size(), key.data()}, v{};
    const int rc = mdb_get(txn.txn, impl_->chunks, &k, &v);
    if (rc == MDB_NOTFOUND) throw InputError(fmt::format("block store: chunk {} of cell {} is missing", s, cell));
    check(rc, fmt::format("read cell {}", cell));
    visit(decodeBlockChunk({static_cast<const uint8_t*>(v.mv_data), v.mv_size}));
  }
}

void BlockStore::forEachChunk(const std::function<void(int64_t, const SurfaceMesh&)>& visit) const {
  Txn txn(kStoreName, impl_->env, MDB_RDONLY);
  MDB_cursor* cursor = nullptr;
  check(mdb_cursor_open(txn.txn, impl_->chunks, &cursor), "open cursor");
  MDB_val k{}, v{};
  // A whole read faulted in about 1.1 GB of a 1.9 GB store holding 2 M
  // live triangles.
  PageReleaseCadence release(1024);
  try {
    for (int rc = mdb_cursor_get(cursor, &k, &v, MDB_FIRST); rc == MDB_SUCCESS;
         rc = mdb_cursor_get(cursor, &k, &v, MDB_NEXT)) {
      if (release.tick()) releaseMappedPages();
      if (k.mv_size != 12) throw InputError("block store: corrupt chunk key");
      const auto cell = static_cast<int64_t>(getBigEndian(static_cast<const uint8_t*>(k.mv_data), 8));
      visit(cell, decodeBlockChunk({static_cast<const uint8_t*>(v.mv_data), v.mv_size}));
    }
  } catch (...) {
    mdb_cursor_close(cursor);
    throw;
  }
  mdb_cursor_close(cursor);
}

void BlockStore::update(std::span<const int64_t> replaced, std::span<const std::pair<int64_t, SurfaceMesh>> chunks,
                        std::span<const std::pair<std::string, std::string>> meta) {
  std::map<int64_t, BlockCellInfo> changed;  // new records of the touched cells
  const int64_t cellCount = impl_->layout.cellCount();
  auto touch = [&](int64_t cell) -> BlockCellInfo& {
    if (cell < 0 || cell >= cellCount) throw std::invalid_argument("BlockStore::update: cell out of range");
    auto found = changed.find(cell);
    if (found == changed.end()) found = changed.emplace(cell, impl_->cellInfo[static_cast<size_t>(cell)]).first;
    return found->second;
  };
  Txn txn(kStoreName, impl_->env, 0);
  // The writes read B-tree pages through the map: release them every so
  // often (the transaction's own dirty pages are in heap memory).
  PageReleaseCadence release(256);
  auto releaseNowAndThen = [&] {
    if (release.tick()) releaseMappedPages();
  };
  for (int64_t cell : replaced) {
    releaseNowAndThen();
    BlockCellInfo& info = touch(cell);
    for (uint32_t s = 0; s < info.nextChunk; ++s) {
      auto key = chunkKey(cell, s);
      MDB_val k{key.size(), key.data()};
      const int rc = mdb_del(txn.txn, impl_->chunks, &k, nullptr);
      if (rc != MDB_NOTFOUND) check(rc, fmt::format("remove chunk of cell {}", cell));
    }
    info = emptyCell();
  }
  for (const auto& [cell, chunk] : chunks) {
    if (chunk.triangles.empty()) continue;
    releaseNowAndThen();
    BlockCellInfo& info = touch(cell);
    const std::vector<uint8_t> bytes = encodeBlockChunk(chunk);
    auto key = chunkKey(cell, info.nextChunk++);
    MDB_val k{key.size(), key.data()};
    MDB_val v{bytes.size(), const_cast<uint8_t*>(bytes.data())};
    check(mdb_put(txn.txn, impl_->chunks, &k, &v, 0), fmt::format("write chunk of cell {}", cell));
    info.triangles += static_cast<int64_t>(chunk.triangles.size());
    includeTriangleBox(chunk, info);
  }
  for (const auto& [cell, info] : changed) {
    auto key = cellKey(cell);
    MDB_val k{key.size(), key.data()};
    if (info.nextChunk == 0) {
      const int rc = mdb_del(txn.txn, impl_->cells, &k, nullptr);
      if (rc != MDB_NOTFOUND) check(rc, fmt::format("remove cell {}", cell));
      continue;
    }
    auto bytes = encodeCellInfo(info);
    MDB_val v{bytes.size(), bytes.data()};
    check(mdb_put(txn.txn, impl_->cells, &k, &v, 0), fmt::format("write cell {}", cell));
  }
  for (const auto& [key, value] : meta) impl_->putMeta(txn.txn, key, value);
  txn.commit();
  for (const auto& [cell, info] : changed) {
    impl_->triangles += info.triangles - impl_->cellInfo[static_cast<size_t>(cell)].triangles;
    impl_->cellInfo[static_cast<size_t>(cell)] = info;
  }
}

std::optional<std::string> BlockStore::getMeta(const std::string& key) const {
  Txn txn(kStoreName, impl_->env, MDB_RDONLY);
  MDB_val k{key.size(), const_cast<char*>(key.data())}, v{};
  const int rc = mdb_get(txn.txn, impl_->meta, &k, &v);
  if (rc == MDB_NOTFOUND) return std::nullopt;
  check(rc, "read meta " + key);
  return std::string(static_cast<const char*>(v.mv_data), v.mv_size);
}

void BlockStore::releaseMappedPages() const { releaseFileMappings(impl_->folder / "data.mdb"); }

// ---------------------------------------------------------------------------
// Building the store from the facets (the glue).

namespace {

// A chunk being collected, its vertices merged by id.
struct ChunkBuilder {
  SurfaceMesh mesh;
  std::unordered_map<uint64_t, int32_t> indexOfId;
  int32_t vertex(uint64_t id, const Vec3& position) {
    const auto [found, inserted] = indexOfId.try_emplace(id, static_cast<int32_t>(mesh.vertices.size()));
    if (inserted) {
      mesh.vertexIds.push_back(id);
      mesh.vertices.push_back(position);
    }
    return found->second;
  }
};

Vec3 centroid(const Vec3& a, const Vec3& b, const Vec3& c) {
  return {(a[0] + b[0] + c[0]) / 3, (a[1] + b[1] + c[1]) / 3, (a[2] + b[2] + c[2]) / 3};
}

// Groups `mesh`'s triangles (mesh has vertexIds) into one chunk per cell of
// their centroid, ascending cell, triangles in mesh order.
std::vector<std::pair<int64_t, SurfaceMesh>> chunksByCell(const SurfaceMesh& mesh, const BlockStoreLayout& layout,
                                                          const VolumeHeader& header) {
  std::vector<std::pair<int64_t, int32_t>> keyed(mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    const Vec3 c = centroid(mesh.vertices[static_cast<size_t>(tri[0])], mesh.vertices[static_cast<size_t>(tri[1])],
                            mesh.vertices[static_cast<size_t>(tri[2])]);
    keyed[t] = {cellOfPoint(layout, header, c), static_cast<int32_t>(t)};
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<std::pair<int64_t, SurfaceMesh>> chunks;
  std::vector<int32_t> local(mesh.vertices.size(), -1);
  std::vector<int32_t> touched;
  for (size_t i = 0; i < keyed.size();) {
    const int64_t cell = keyed[i].first;
    SurfaceMesh chunk;
    for (; i < keyed.size() && keyed[i].first == cell; ++i) {
      const auto t = static_cast<size_t>(keyed[i].second);
      std::array<int32_t, 3> tri{};
      for (int k = 0; k < 3; ++k) {
        const int32_t v = mesh.triangles[t][static_cast<size_t>(k)];
        int32_t& l = local[static_cast<size_t>(v)];
        if (l < 0) {
          l = static_cast<int32_t>(chunk.vertices.size());
          chunk.vertices.push_back(mesh.vertices[static_cast<size_t>(v)]);
          chunk.vertexIds.push_back(mesh.vertexIds[static_cast<size_t>(v)]);
          touched.push_back(v);
        }
        tri[static_cast<size_t>(k)] = l;
      }
      chunk.triangles.push_back(tri);
      chunk.triangleLabels.push_back(mesh.triangleLabels[t]);
    }
    for (int32_t v : touched) local[static_cast<size_t>(v)] = -1;
    touched.clear();
    chunks.emplace_back(cell, std::move(chunk));
  }
  return chunks;
}

}  // namespace

BlockBuildStats buildBlockStore(const FacetStore& facets, const VolumeHeader& header, BlockStore& store,
                                const BlockBuildOptions& options) {
  const auto start = Clock::now();
  BlockBuildStats stats;
  store.reset(options.layout);
  std::map<int64_t, ChunkBuilder> buffer;  // ascending cell: a deterministic store
  int64_t buffered = 0;
  auto flush = [&] {
    if (buffer.empty()) return;
    std::vector<std::pair<int64_t, SurfaceMesh>> chunks;
    chunks.reserve(buffer.size());
    for (auto& [cell, builder] : buffer) chunks.emplace_back(cell, std::move(builder.mesh));
    buffer.clear();
    store.update({}, chunks);
    stats.chunks += static_cast<int64_t>(chunks.size());
    ++stats.flushes;
    buffered = 0;
    store.releaseMappedPages();
  };
  facets.forEach([&](int64_t, const FacetRecord& record) {
    const SurfaceMesh& mesh = record.mesh;
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      const auto& tri = mesh.triangles[t];
      const Vec3 c = centroid(mesh.vertices[static_cast<size_t>(tri[0])], mesh.vertices[static_cast<size_t>(tri[1])],
                              mesh.vertices[static_cast<size_t>(tri[2])]);
      ChunkBuilder& builder = buffer[cellOfPoint(options.layout, header, c)];
      std::array<int32_t, 3> local{};
      for (int k = 0; k < 3; ++k) {
        const auto v = static_cast<size_t>(tri[static_cast<size_t>(k)]);
        local[static_cast<size_t>(k)] = builder.vertex(mesh.vertexIds[v], mesh.vertices[v]);
      }
      builder.mesh.triangles.push_back(local);
      builder.mesh.triangleLabels.push_back(mesh.triangleLabels[t]);
    }
    stats.triangles += static_cast<int64_t>(mesh.triangles.size());
    buffered += static_cast<int64_t>(mesh.triangles.size());
    ++stats.facets;
    if (buffered >= options.bufferTriangles) flush();
  });
  flush();
  stats.seconds = since(start);
  return stats;
}

// ---------------------------------------------------------------------------
// Planning.

namespace {

// Measured (tests/pipeline/test_block_stage.cpp figures, docs/benchmarks.md):
// simplifySurface's working set plus the loaded mesh, its copy for a retry,
// the id map and the write-back transaction, per loaded triangle.
constexpr int64_t kBlockTriangleBytes = 420;
// Per voxel of a block's domain: its label, and the self-intersection
// index's cells (24 bytes per 2x2x2 voxels) over the same box.
constexpr int64_t kDomainVoxelBytes = 8;
// Share of the triangles whose cells may count as loaded by every block
// instead of growing every block's window by their reach (planBlocks).
constexpr double kFarShare = 0.02;

struct Range {
  int64_t lo = 0, hi = 0;  // cells [lo, hi)
  bool openLo = false, openHi = false;
};

// Blocks above this many loaded triangles are simplified in slab phases.
constexpr int64_t kBlockParallelMinTriangles = 20000;

// Block j of a pass along one axis.
Range blockRange(int64_t j, int64_t blockCells, int64_t shift, int64_t cells, int64_t count) {
  Range r;
  r.lo = std::max<int64_t>(0, j * blockCells - shift);
  r.hi = std::min<int64_t>(cells, (j + 1) * blockCells - shift);
  r.openLo = j == 0;
  r.openHi = j == count - 1;
  return r;
}

std::array<std::array<int64_t, 3>, 2> passBlocks(const BlockStoreLayout& layout, int64_t blockCells,
                                                 std::array<int64_t, 3>& shifts) {
  std::array<std::array<int64_t, 3>, 2> blocks{};
  bool anySplit = false;
  for (int a = 0; a < 3; ++a) {
    const int64_t cells = layout.cells[a];
    blocks[0][a] = (cells + blockCells - 1) / blockCells;
    shifts[a] = blocks[0][a] > 1 ? blockCells / 2 : 0;
    blocks[1][a] = (cells + shifts[a] + blockCells - 1) / blockCells;
    anySplit = anySplit || blocks[0][a] > 1;
  }
  if (!anySplit) blocks[1] = {0, 0, 0};  // one block holds everything: no borders to revisit
  return blocks;
}

}  // namespace

int64_t blockMemoryBytes(int64_t loadedTriangles, int64_t domainVoxels) {
  return loadedTriangles * kBlockTriangleBytes + domainVoxels * kDomainVoxelBytes;
}

int64_t BlockPlan::blockCount() const {
  return blocks[0][0] * blocks[0][1] * blocks[0][2] + blocks[1][0] * blocks[1][1] * blocks[1][2];
}

BlockPlan planBlocks(const BlockStore& store, const VolumeHeader& header, const BlockPlanOptions& options) {
  const BlockStoreLayout& layout = store.layout();
  if (layout.cellVoxels <= 0) throw Error("planBlocks: the block store has no layout");
  const int64_t c = layout.cellVoxels;
  const auto& cells = layout.cells;
  const std::vector<BlockCellInfo>& info = store.cells();
  // How far each cell's triangles reach beyond it, in cells. A block loads
  // every cell whose box meets its window. Most cells reach a cell or two;
  // a few hold long triangles (planar sides against the void) that reach
  // across the volume, and a single global reach would grow every window by
  // theirs. So the cells beyond `nearReach`, together at most kFarShare of
  // the triangles, are counted as loaded by every block, and the rest by 3D
  // prefix sums over windows grown by nearReach: still an upper bound.
  const size_t cellCount = info.size();
  std::vector<int64_t> cellReach(cellCount, 0);
  std::vector<int64_t> trianglesByReach;
  int64_t totalTriangles = 0;
  for (int64_t z = 0; z < cells[2]; ++z) {
    for (int64_t y = 0; y < cells[1]; ++y) {
      for (int64_t x = 0; x < cells[0]; ++x) {
        const size_t i = static_cast<size_t>((z * cells[1] + y) * cells[0] + x);
        const BlockCellInfo& cell = info[i];
        if (cell.triangles == 0) continue;
        const std::array<int64_t, 3> index{x, y, z};
        int64_t reach = 0;
        for (int a = 0; a < 3; ++a) {
          const double lo = (cell.lo[a] - header.origin[a]) / header.spacing[a] + 1;
          const double hi = (cell.hi[a] - header.origin[a]) / header.spacing[a] + 1;
          const double below = double(index[a] * c) - lo, above = hi - double((index[a] + 1) * c);
          reach = std::max(reach, static_cast<int64_t>(std::ceil(std::max({below, above, 0.0}) / double(c))));
        }
        cellReach[i] = reach;
        if (static_cast<size_t>(reach) >= trianglesByReach.size()) trianglesByReach.resize(static_cast<size_t>(reach) + 1, 0);
        trianglesByReach[static_cast<size_t>(reach)] += cell.triangles;
        totalTriangles += cell.triangles;
      }
    }
  }
  int64_t nearReach = 0, farTriangles = totalTriangles;
  for (size_t r = 0; r < trianglesByReach.size(); ++r) {
    farTriangles -= trianglesByReach[r];
    nearReach = static_cast<int64_t>(r);
    if (static_cast<double>(farTriangles) <= kFarShare * static_cast<double>(totalTriangles)) break;
  }
  const int64_t sx = cells[0] + 1, sy = cells[1] + 1;
  std::vector<int64_t> prefix(static_cast<size_t>(sx * sy * (cells[2] + 1)), 0);
  auto at = [&](int64_t x, int64_t y, int64_t z) -> int64_t& { return prefix[static_cast<size_t>((z * sy + y) * sx + x)]; };
  for (int64_t z = 0; z < cells[2]; ++z) {
    for (int64_t y = 0; y < cells[1]; ++y) {
      for (int64_t x = 0; x < cells[0]; ++x) {
        const size_t i = static_cast<size_t>((z * cells[1] + y) * cells[0] + x);
        const int64_t near = cellReach[i] <= nearReach ? info[i].triangles : 0;
        at(x + 1, y + 1, z + 1) = near + at(x, y + 1, z + 1) + at(x + 1, y, z + 1) + at(x + 1, y + 1, z) -
                                  at(x, y, z + 1) - at(x, y + 1, z) - at(x + 1, y, z) + at(x, y, z);
      }
    }
  }
  auto sum = [&](const std::array<int64_t, 3>& lo, const std::array<int64_t, 3>& hi) {
    return at(hi[0], hi[1], hi[2]) - at(lo[0], hi[1], hi[2]) - at(hi[0], lo[1], hi[2]) - at(hi[0], hi[1], lo[2]) +
           at(lo[0], lo[1], hi[2]) + at(lo[0], hi[1], lo[2]) + at(hi[0], lo[1], lo[2]) - at(lo[0], lo[1], lo[2]);
  };
  const int64_t marginCells = (options.marginVoxels + c - 1) / c;
  const std::array<int64_t, 3> n{header.dims.nx, header.dims.ny, header.dims.nz};
  auto evaluate = [&](int64_t blockCells) {
    BlockPlan plan;
    plan.blockCells = blockCells;
    plan.marginVoxels = options.marginVoxels;
    std::array<int64_t, 3> shifts{};
    plan.blocks = passBlocks(layout, blockCells, shifts);
    const int64_t grow = marginCells + nearReach + 1;
    for (int pass = 0; pass < 2; ++pass) {
      const auto& count = plan.blocks[static_cast<size_t>(pass)];
      for (int64_t bz = 0; bz < count[2]; ++bz) {
        for (int64_t by = 0; by < count[1]; ++by) {
          for (int64_t bx = 0; bx < count[0]; ++bx) {
            const std::array<int64_t, 3> j{bx, by, bz};
            std::array<int64_t, 3> lo{}, hi{};
            int64_t voxels = 1;
            for (int a = 0; a < 3; ++a) {
              const Range r = blockRange(j[a], blockCells, pass == 0 ? 0 : shifts[a], cells[a], count[a]);
              lo[a] = std::max<int64_t>(0, r.lo - grow);
              hi[a] = std::min<int64_t>(cells[a], r.hi + grow);
              voxels *= std::min<int64_t>(n[a], (hi[a] - lo[a]) * c + 4);
            }
            const int64_t loaded = sum(lo, hi) + farTriangles;
            plan.maxLoadedTriangles = std::max(plan.maxLoadedTriangles, loaded);
            plan.maxDomainVoxels = std::max(plan.maxDomainVoxels, voxels);
            plan.maxBlockBytes = std::max(plan.maxBlockBytes, blockMemoryBytes(loaded, voxels));
          }
        }
      }
    }
    return plan;
  };
  const int64_t minCells = std::max<int64_t>(2, (options.minBlockVoxels + c - 1) / c);
  if (options.blockVoxels > 0) {
    const BlockPlan plan = evaluate(std::max<int64_t>(2, (options.blockVoxels + c - 1) / c));
    if (options.memoryBytes > 0 && plan.maxBlockBytes > options.memoryBytes) {
      throw ResourceError(fmt::format(
          "resources.memory_limit cannot work with simplify.block_voxels = {}: a block needs about {} (up to {} "
          "triangles) of the {} left for it; use smaller blocks or raise the limit",
          options.blockVoxels, plan.maxBlockBytes, plan.maxLoadedTriangles, options.memoryBytes));
    }
    return plan;
  }
  const int64_t maxCells = std::max({cells[0], cells[1], cells[2]});
  BlockPlan smallest;
  for (int64_t b = maxCells; b >= minCells; --b) {
    BlockPlan plan = evaluate(b);
    if (plan.maxBlockBytes <= options.memoryBytes) return plan;
    smallest = plan;
  }
  if (smallest.blockCells == 0) smallest = evaluate(minCells);
  throw ResourceError(fmt::format(
      "resources.memory_limit cannot work: even the smallest block ({} voxels) needs about {} MiB (up to {} "
      "triangles) of the {} MiB left for it; raise the limit",
      smallest.blockCells * c, smallest.maxBlockBytes >> 20, smallest.maxLoadedTriangles, options.memoryBytes >> 20));
}

// ---------------------------------------------------------------------------
// The passes.

namespace {

struct WorldBox {
  Vec3 lo{}, hi{};
  bool meets(const Vec3& l, const Vec3& h) const {
    for (int a = 0; a < 3; ++a) {
      if (h[a] < lo[a] || hi[a] < l[a]) return false;
    }
    return true;
  }
  bool containsClosed(const Vec3& p) const {
    for (int a = 0; a < 3; ++a) {
      if (!(p[a] >= lo[a] && p[a] <= hi[a])) return false;
    }
    return true;
  }
  bool containsOpen(const Vec3& p) const {
    for (int a = 0; a < 3; ++a) {
      if (!(p[a] > lo[a] && p[a] < hi[a])) return false;
    }
    return true;
  }
  WorldBox grown(const Vec3& by) const {
    WorldBox box;
    for (int a = 0; a < 3; ++a) {
      box.lo[a] = lo[a] - by[a];
      box.hi[a] = hi[a] + by[a];
    }
    return box;
  }
};

std::string progressText(int pass, int64_t block) { return fmt::format("{} {}", pass, block); }

class BlockRunner {
 public:
  BlockRunner(VolumeReader& volume, BlockStore& store, const BlockStageOptions& options)
      : volume_(volume), store_(store), options_(options), header_(volume.header()), layout_(store.layout()) {
    passBlocks_ = passBlocks(layout_, options.plan.blockCells, shifts_);
    for (int a = 0; a < 3; ++a) margin_[a] = header_.spacing[a] * static_cast<double>(options.plan.marginVoxels);
  }

  int64_t blocksOf(int pass) const {
    const auto& b = passBlocks_[static_cast<size_t>(pass)];
    return b[0] * b[1] * b[2];
  }

  BlockResult run(int pass, int64_t block, const std::string& nextProgress) {
    const auto start = Clock::now();
    BlockResult result;
    result.pass = pass;
    result.block = block;
    const WorldBox owned = blockBox(pass, block);
    const WorldBox window = owned.grown(margin_);
    std::vector<int64_t> loadedCells;
    SurfaceMesh input = load(window, loadedCells);
    result.times.loadSeconds = since(start);
    result.loadedTriangles = static_cast<int64_t>(input.triangles.size());
    const std::vector<std::pair<std::string, std::string>> meta{{"progress", nextProgress}};
    if (input.triangles.empty()) {
      store_.update({}, {}, meta);
      result.seconds = since(start);
      return result;
    }
    const std::array<int64_t, 3> n{header_.dims.nx, header_.dims.ny, header_.dims.nz};
    std::array<int64_t, 3> begin{}, end{};
    {
      // The labels of the loaded triangles' box, cut to the window: every
      // modification stays in the window (free vertices have all their
      // neighbours there), and long locked triangles reaching beyond it are
      // context only (simplifySurface lets locked vertices lie outside).
      Vec3 lo = input.vertices[0], hi = input.vertices[0];
      for (const Vec3& p : input.vertices) {
        for (int a = 0; a < 3; ++a) {
          lo[a] = std::min(lo[a], p[a]);
          hi[a] = std::max(hi[a], p[a]);
        }
      }
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::max(lo[a], window.lo[a]);
        hi[a] = std::min(hi[a], window.hi[a]);
      }
      result.domainVoxels = 1;
      for (int a = 0; a < 3; ++a) {
        const double l = std::floor((lo[a] - header_.origin[a]) / header_.spacing[a]) - 1;
        const double h = std::ceil((hi[a] - header_.origin[a]) / header_.spacing[a]) + 2;
        begin[a] = static_cast<int64_t>(std::clamp(l, 0.0, double(n[a] - 1)));
        end[a] = static_cast<int64_t>(std::clamp(h, double(begin[a] + 1), double(n[a])));
        result.domainVoxels *= end[a] - begin[a];
      }
    }
    std::optional<DomainLabels> domain;
    // Attempt 0: B as planned; 1: B shrunk by the margin; then leave it.
    for (int attempt = 0; attempt < 2; ++attempt) {
      WorldBox freeBox = owned;
      if (attempt == 1) {
        for (int a = 0; a < 3; ++a) {
          freeBox.lo[a] += margin_[a];
          freeBox.hi[a] -= margin_[a];
        }
      }
      std::vector<uint8_t> free = freeVertices(input, freeBox, window);
      if (pass == 1 && options_.seamVoxels > 0) {
        for (size_t v = 0; v < free.size(); ++v) free[v] = free[v] && nearFirstPassSeam(input.vertices[v]);
      }
      const int64_t freeCount = std::count(free.begin(), free.end(), uint8_t{1});
      if (attempt == 0) result.freeVertices = freeCount;
      if (freeCount == 0) break;
      if (!domain) {
        const auto domainStart = Clock::now();
        domain.emplace(DomainLabels::fromVolumeBox(volume_, begin, end));
        result.times.domainSeconds = since(domainStart);
      }
      SimplifyOptions simplifyOptions = options_.simplifyOptions;
      // Slab phases even for small blocks: blocks run one at a time, so a
      // serial block leaves the other cores idle.
      simplifyOptions.parallelMinTriangles = std::min(simplifyOptions.parallelMinTriangles, kBlockParallelMinTriangles);
      simplifyOptions.lockedTriangles.clear();
      simplifyOptions.lockedVertices.clear();
      for (size_t v = 0; v < free.size(); ++v) {
        if (!free[v]) simplifyOptions.lockedVertices.push_back(static_cast<int32_t>(v));
      }
      SurfaceMesh mesh = input;
      const auto simplifyStart = Clock::now();
      const SimplifyResult simplified = simplifySurface(mesh, *domain, simplifyOptions);
      result.times.simplifySeconds += since(simplifyStart);
      result.times.serialSeconds += simplified.stats.serialSeconds;
      result.times.sweepSeconds += simplified.stats.sweepSeconds;
      result.times.sweepCollapses += simplified.stats.sweepCollapses;
      ++result.attempts;
      if (!contained(input, mesh, simplified.vertexMap, free, window)) {
        spdlog::debug("block {}/{}: a free vertex left the window; retrying with a smaller block", pass, block);
        continue;
      }
      result.changed = true;
      result.collapses = simplified.stats.collapsesAccepted;
      result.outputTriangles = static_cast<int64_t>(mesh.triangles.size());
      const auto storeStart = Clock::now();
      const auto chunks = chunksByCell(mesh, layout_, header_);
      mesh = SurfaceMesh{};
      input = SurfaceMesh{};
      store_.update(loadedCells, chunks, meta);
      store_.releaseMappedPages();
      result.times.storeSeconds = since(storeStart);
      result.seconds = since(start);
      return result;
    }
    result.outputTriangles = result.loadedTriangles;
    store_.update({}, {}, meta);
    result.seconds = since(start);
    return result;
  }

 private:
  WorldBox blockBox(int pass, int64_t block) const {
    const auto& count = passBlocks_[static_cast<size_t>(pass)];
    const std::array<int64_t, 3> j{block % count[0], (block / count[0]) % count[1], block / (count[0] * count[1])};
    WorldBox box;
    for (int a = 0; a < 3; ++a) {
      const Range r = blockRange(j[a], options_.plan.blockCells, pass == 0 ? 0 : shifts_[a], layout_.cells[a], count[a]);
      const double c = static_cast<double>(layout_.cellVoxels);
      box.lo[a] = r.openLo ? -kInfinity : header_.origin[a] + header_.spacing[a] * (double(r.lo) * c - 1);
      box.hi[a] = r.openHi ? kInfinity : header_.origin[a] + header_.spacing[a] * (double(r.hi) * c - 1);
    }
    return box;
  }

  // Every cell whose triangles' box meets the window, merged by vertex id.
  SurfaceMesh load(const WorldBox& window, std::vector<int64_t>& loadedCells) {
    const std::vector<BlockCellInfo>& cells = store_.cells();
    for (size_t cell = 0; cell < cells.size(); ++cell) {
      if (cells[cell].triangles > 0 && window.meets(cells[cell].lo, cells[cell].hi)) {
        loadedCells.push_back(static_cast<int64_t>(cell));
      }
    }
    SurfaceMesh mesh;
    std::unordered_map<uint64_t, int32_t> indexOfId;
    PageReleaseCadence release(128);  // as we go, not only at the end
    for (int64_t cell : loadedCells) {
      if (release.tick()) store_.releaseMappedPages();
      store_.forEachChunk(cell, [&](const SurfaceMesh& chunk) {
        std::vector<int32_t> remap(chunk.vertices.size());
        for (size_t v = 0; v < chunk.vertices.size(); ++v) {
          const auto [found, inserted] =
              indexOfId.try_emplace(chunk.vertexIds[v], static_cast<int32_t>(mesh.vertices.size()));
          if (inserted) {
            mesh.vertices.push_back(chunk.vertices[v]);
            mesh.vertexIds.push_back(chunk.vertexIds[v]);
          } else if (mesh.vertices[static_cast<size_t>(found->second)] != chunk.vertices[v]) {
            throw InputError(fmt::format("block store: vertex {} has two positions (cell {}); the work folder is "
                                         "inconsistent, run without --resume",
                                         chunk.vertexIds[v], cell));
          }
          remap[v] = found->second;
        }
        for (size_t t = 0; t < chunk.triangles.size(); ++t) {
          const auto& tri = chunk.triangles[t];
          mesh.triangles.push_back({remap[static_cast<size_t>(tri[0])], remap[static_cast<size_t>(tri[1])],
                                    remap[static_cast<size_t>(tri[2])]});
          mesh.triangleLabels.push_back(chunk.triangleLabels[t]);
        }
      });
    }
    store_.releaseMappedPages();
    return mesh;
  }

  // Within options.seamVoxels of a face between two first-pass blocks: the
  // second pass revisits the first pass's seams; deeper vertices had their
  // whole block around them already, and retrying them refuses nearly all.
  bool nearFirstPassSeam(const Vec3& p) const {
    const double period = static_cast<double>(options_.plan.blockCells * layout_.cellVoxels);
    for (int a = 0; a < 3; ++a) {
      const int64_t blocks = passBlocks_[0][static_cast<size_t>(a)];
      if (blocks < 2) continue;
      // Voxel units from the cell grid's origin (index -1); faces at k * period.
      const double u = (p[a] - header_.origin[a]) / header_.spacing[a] + 1;
      const double k = std::clamp(std::round(u / period), 1.0, static_cast<double>(blocks - 1));
      if (std::fabs(u - k * period) < static_cast<double>(options_.seamVoxels)) return true;
    }
    return false;
  }

  // Free: strictly inside `freeBox` with every neighbour inside the window.
  static std::vector<uint8_t> freeVertices(const SurfaceMesh& mesh, const WorldBox& freeBox, const WorldBox& window) {
    const size_t count = mesh.vertices.size();
    std::vector<uint8_t> inWindow(count), farNeighbour(count, 0), free(count, 0);
    for (size_t v = 0; v < count; ++v) inWindow[v] = window.containsClosed(mesh.vertices[v]);
    for (const auto& tri : mesh.triangles) {
      if (inWindow[static_cast<size_t>(tri[0])] && inWindow[static_cast<size_t>(tri[1])] &&
          inWindow[static_cast<size_t>(tri[2])]) {
        continue;
      }
      for (int32_t v : tri) farNeighbour[static_cast<size_t>(v)] = 1;
    }
    for (size_t v = 0; v < count; ++v) free[v] = !farNeighbour[v] && freeBox.containsOpen(mesh.vertices[v]);
    return free;
  }

  // Every surviving free vertex still in the window, every locked one where
  // it was.
  static bool contained(const SurfaceMesh& input, const SurfaceMesh& output, const std::vector<int32_t>& vertexMap,
                        const std::vector<uint8_t>& free, const WorldBox& window) {
    for (size_t v = 0; v < vertexMap.size(); ++v) {
      if (vertexMap[v] < 0) continue;
      const Vec3& p = output.vertices[static_cast<size_t>(vertexMap[v])];
      if (free[v]) {
        if (!window.containsClosed(p)) return false;
      } else if (p != input.vertices[v]) {
        throw Error(fmt::format("block pass: locked vertex {} moved", input.vertexIds[v]));
      }
    }
    return true;
  }

  VolumeReader& volume_;
  BlockStore& store_;
  const BlockStageOptions& options_;
  const VolumeHeader& header_;
  const BlockStoreLayout& layout_;
  std::array<std::array<int64_t, 3>, 2> passBlocks_{};
  std::array<int64_t, 3> shifts_{};
  Vec3 margin_{};
};

}  // namespace

BlockTimes& BlockTimes::operator+=(const BlockTimes& other) {
  loadSeconds += other.loadSeconds;
  domainSeconds += other.domainSeconds;
  simplifySeconds += other.simplifySeconds;
  storeSeconds += other.storeSeconds;
  serialSeconds += other.serialSeconds;
  sweepSeconds += other.sweepSeconds;
  sweepCollapses += other.sweepCollapses;
  return *this;
}

BlockPassStats runBlockPasses(VolumeReader& volume, BlockStore& store, const BlockStageOptions& options,
                              ProgressSink& progress, const std::function<void(const BlockResult&)>& blockDone) {
  const auto start = Clock::now();
  if (options.plan.blockCells < 2) throw ConfigError("block pass: a block needs at least two cells");
  if (store.layout().cellVoxels <= 0) throw Error("block pass: the block store has no layout");
  BlockRunner runner(volume, store, options);
  BlockPassStats stats;
  stats.inputTriangles = store.triangleCount();
  int startPass = 0;
  int64_t startBlock = 0;
  if (const auto text = store.getMeta("progress")) {
    std::istringstream in(*text);
    in >> startPass >> startBlock;
    if (!in || startPass < 0 || startPass > 2 || startBlock < 0) {
      throw InputError(fmt::format("block store: corrupt progress \"{}\"", *text));
    }
  }
  const int64_t total = runner.blocksOf(0) + runner.blocksOf(1);
  stats.blocks = total;
  progress.begin("blocks", total);
  int64_t done = 0;
  for (int pass = 0; pass < 2; ++pass) {
    const int64_t count = runner.blocksOf(pass);
    for (int64_t block = 0; block < count; ++block, ++done) {
      if (pass < startPass || (pass == startPass && block < startBlock)) {
        ++stats.blocksFromStore;
        continue;
      }
      const std::string next = block + 1 < count ? progressText(pass, block + 1) : progressText(pass + 1, 0);
      const BlockResult result = runner.run(pass, block, next);
      stats.collapses += result.collapses;
      stats.retries += std::max(0, result.attempts - 1);
      stats.unchangedBlocks += !result.changed;
      stats.maxLoadedTriangles = std::max(stats.maxLoadedTriangles, result.loadedTriangles);
      stats.maxDomainVoxels = std::max(stats.maxDomainVoxels, result.domainVoxels);
      stats.times += result.times;
      progress.update(done + 1);
      if (blockDone) blockDone(result);
      if (options.checkpoint) options.checkpoint();
    }
  }
  progress.end();
  stats.outputTriangles = store.triangleCount();
  stats.seconds = since(start);
  return stats;
}

SurfaceMesh assembleBlockSurface(const BlockStore& store) {
  SurfaceMesh mesh;
  mesh.triangles.reserve(static_cast<size_t>(store.triangleCount()));
  mesh.triangleLabels.reserve(static_cast<size_t>(store.triangleCount()));
  std::unordered_map<uint64_t, int32_t> indexOfId;
  store.forEachChunk([&](int64_t cell, const SurfaceMesh& chunk) {
    std::vector<int32_t> remap(chunk.vertices.size());
    for (size_t v = 0; v < chunk.vertices.size(); ++v) {
      const auto [found, inserted] = indexOfId.try_emplace(chunk.vertexIds[v], static_cast<int32_t>(mesh.vertices.size()));
      if (inserted) {
        mesh.vertices.push_back(chunk.vertices[v]);
        mesh.vertexIds.push_back(chunk.vertexIds[v]);
      } else if (mesh.vertices[static_cast<size_t>(found->second)] != chunk.vertices[v]) {
        throw InputError(fmt::format("block store: vertex {} has two positions (cell {})", chunk.vertexIds[v], cell));
      }
      remap[v] = found->second;
    }
    for (size_t t = 0; t < chunk.triangles.size(); ++t) {
      const auto& tri = chunk.triangles[t];
      mesh.triangles.push_back(
          {remap[static_cast<size_t>(tri[0])], remap[static_cast<size_t>(tri[1])], remap[static_cast<size_t>(tri[2])]});
      mesh.triangleLabels.push_back(chunk.triangleLabels[t]);
    }
  });
  store.releaseMappedPages();
  return mesh;
}

}  // namespace grainmesh
