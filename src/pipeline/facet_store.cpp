#include "grainmesh/pipeline/facet_store.hpp"

#include <fmt/format.h>
#include <lmdb.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <optional>

#include "grainmesh/errors.hpp"
#include "grainmesh/util/memory.hpp"
#include "pipeline/lmdb_records.hpp"

namespace grainmesh {

namespace {

constexpr uint32_t kRecordMagic = 0x46474d31;  // "GMF1"
constexpr size_t kHeaderBytes = 28;  // magic, vertex and triangle counts, midpoint triangles

constexpr const char* kStoreName = "facet store";
void check(int rc, const std::string& what) { lmdb_records::check(rc, kStoreName, what); }

// Big-endian keys sort numerically in LMDB's default byte order.
std::array<uint8_t, 8> facetKey(int64_t id) {
  std::array<uint8_t, 8> key{};
  const uint64_t value = static_cast<uint64_t>(id);
  for (int i = 0; i < 8; ++i) key[i] = static_cast<uint8_t>(value >> (56 - 8 * i));
  return key;
}

int64_t keyToId(const MDB_val& key) {
  uint64_t value = 0;
  const auto* bytes = static_cast<const uint8_t*>(key.mv_data);
  for (int i = 0; i < 8; ++i) value = (value << 8) | bytes[i];
  return static_cast<int64_t>(value);
}

// LMDB reads pages through its map of data.mdb: a page past the end of a
// truncated file raises SIGBUS. mdb_env_open reads only the meta pages (with
// read()), so compare the file with the last page they record first.
void checkFileSize(MDB_env* env, const std::filesystem::path& folder) {
  MDB_envinfo info{};
  MDB_stat stat{};
  check(mdb_env_info(env, &info), "read environment info");
  check(mdb_env_stat(env, &stat), "read environment stat");
  const uint64_t needed = (static_cast<uint64_t>(info.me_last_pgno) + 1) * stat.ms_psize;
  const std::filesystem::path file = folder / "data.mdb";
  std::error_code error;
  const uint64_t size = std::filesystem::file_size(file, error);
  if (error) {
    throw InputError(fmt::format("{}: {}: cannot read its size ({})", kStoreName, file.string(), error.message()));
  }
  if (size < needed) {
    throw InputError(fmt::format("{}: {} is truncated: {} bytes, the store needs {}; remove the work folder or run "
                                 "without --resume",
                                 kStoreName, file.string(), size, needed));
  }
}

using lmdb_records::append;
using lmdb_records::PageReleaseCadence;
using lmdb_records::Reader;
using lmdb_records::Txn;

}  // namespace

std::vector<uint8_t> encodeFacetRecord(const FacetRecord& record) {
  const SurfaceMesh& mesh = record.mesh;
  if (mesh.vertexIds.size() != mesh.vertices.size() || mesh.triangleLabels.size() != mesh.triangles.size() ||
      record.hookFlags.size() != mesh.triangles.size()) {
    throw std::invalid_argument("encodeFacetRecord: inconsistent record");
  }
  std::vector<uint8_t> out;
  const uint64_t vertices = mesh.vertices.size(), triangles = mesh.triangles.size();
  out.reserve(32 + vertices * 32 + triangles * 21);
  append(out, &kRecordMagic, 1);
  append(out, &vertices, 1);
  append(out, &triangles, 1);
  const int64_t input = record.inputTriangles;
  append(out, &input, 1);
  lmdb_records::appendMeshArrays(out, mesh);
  append(out, record.hookFlags.data(), triangles);
  return out;
}

FacetRecord decodeFacetRecord(std::span<const uint8_t> bytes) {
  Reader reader(bytes, kStoreName);
  if (reader.value<uint32_t>() != kRecordMagic) throw InputError("facet store: not a facet record (bad magic)");
  const auto vertices = reader.value<uint64_t>();
  const auto triangles = reader.value<uint64_t>();
  if (vertices > bytes.size() || triangles > bytes.size()) throw InputError("facet store: corrupt facet record");
  FacetRecord record;
  record.inputTriangles = reader.value<int64_t>();
  SurfaceMesh& mesh = record.mesh;
  lmdb_records::readMeshArrays(reader, vertices, triangles, mesh, kStoreName);
  record.hookFlags.resize(triangles);
  reader.read(record.hookFlags.data(), triangles);
  if (!reader.atEnd()) throw InputError("facet store: trailing bytes in a facet record");
  return record;
}

struct FacetStore::Impl {
  MDB_env* env = nullptr;
  MDB_dbi facets = 0, meta = 0;
  std::filesystem::path folder;
  ~Impl() {
    if (env) mdb_env_close(env);
  }
};

FacetStore::FacetStore(const std::filesystem::path& folder, const FacetStoreOptions& options)
    : impl_(std::make_unique<Impl>()) {
  impl_->folder = folder;
  impl_->env = lmdb_records::openEnvironment(kStoreName, folder, options.mapSizeBytes);
  checkFileSize(impl_->env, folder);
  Txn txn(kStoreName, impl_->env, 0);
  check(mdb_dbi_open(txn.txn, "facets", MDB_CREATE, &impl_->facets), "open facets table");
  check(mdb_dbi_open(txn.txn, "meta", MDB_CREATE, &impl_->meta), "open meta table");
  txn.commit();
}

FacetStore::~FacetStore() = default;

void FacetStore::putBatch(std::span<const std::pair<int64_t, const FacetRecord*>> records,
                          const FacetPutOptions& options) {
  std::optional<Txn> txn;
  int64_t pending = 0;
  for (const auto& [id, record] : records) {
    if (!txn) txn.emplace(kStoreName, impl_->env, 0);
    std::vector<uint8_t> bytes = encodeFacetRecord(*record);
    auto key = facetKey(id);
    MDB_val k{key.size(), key.data()};
    MDB_val v{bytes.size(), bytes.data()};
    check(mdb_put(txn->txn, impl_->facets, &k, &v, 0), fmt::format("write facet {}", id));
    pending += static_cast<int64_t>(bytes.size());
    if (options.transactionBytes > 0 && pending >= options.transactionBytes) {
      txn->commit();
      txn.reset();
      releaseMappedPages();
      pending = 0;
    }
  }
  if (!txn) return;  // the last record's commit released the pages already
  txn->commit();
  if (options.transactionBytes > 0) releaseMappedPages();
}

void FacetStore::releaseMappedPages() const { releaseFileMappings(impl_->folder / "data.mdb"); }

std::optional<FacetRecord> FacetStore::get(int64_t facetId) const {
  Txn txn(kStoreName, impl_->env, MDB_RDONLY);
  auto key = facetKey(facetId);
  MDB_val k{key.size(), key.data()}, v{};
  const int rc = mdb_get(txn.txn, impl_->facets, &k, &v);
  if (rc == MDB_NOTFOUND) return std::nullopt;
  check(rc, fmt::format("read facet {}", facetId));
  return decodeFacetRecord({static_cast<const uint8_t*>(v.mv_data), v.mv_size});
}

bool FacetStore::contains(int64_t facetId) const {
  Txn txn(kStoreName, impl_->env, MDB_RDONLY);
  auto key = facetKey(facetId);
  MDB_val k{key.size(), key.data()}, v{};
  const int rc = mdb_get(txn.txn, impl_->facets, &k, &v);
  if (rc == MDB_NOTFOUND) return false;
  check(rc, fmt::format("read facet {}", facetId));
  return true;
}

std::vector<int64_t> FacetStore::ids() const {
  std::vector<int64_t> result;
  Txn txn(kStoreName, impl_->env, MDB_RDONLY);
  MDB_cursor* cursor = nullptr;
  check(mdb_cursor_open(txn.txn, impl_->facets, &cursor), "open cursor");
  MDB_val k{}, v{};
  for (int rc = mdb_cursor_get(cursor, &k, &v, MDB_FIRST); rc == MDB_SUCCESS;
       rc = mdb_cursor_get(cursor, &k, &v, MDB_NEXT)) {
    result.push_back(keyToId(k));
  }
  mdb_cursor_close(cursor);
  return result;
}

int64_t FacetStore::size() const {
  Txn txn(kStoreName, impl_->env, MDB_RDONLY);
  MDB_stat stat{};
  check(mdb_stat(txn.txn, impl_->facets, &stat), "stat");
  return static_cast<int64_t>(stat.ms_entries);
}

namespace {

// Calls visit(id, value bytes) for every record, ascending id, in one read
// transaction.
void forEachValue(MDB_env* env, MDB_dbi table, const std::function<void(int64_t, std::span<const uint8_t>)>& visit) {
  Txn txn(kStoreName, env, MDB_RDONLY);
  MDB_cursor* cursor = nullptr;
  check(mdb_cursor_open(txn.txn, table, &cursor), "open cursor");
  MDB_val k{}, v{};
  try {
    for (int rc = mdb_cursor_get(cursor, &k, &v, MDB_FIRST); rc == MDB_SUCCESS;
         rc = mdb_cursor_get(cursor, &k, &v, MDB_NEXT)) {
      visit(keyToId(k), {static_cast<const uint8_t*>(v.mv_data), v.mv_size});
    }
  } catch (...) {
    mdb_cursor_close(cursor);
    throw;
  }
  mdb_cursor_close(cursor);
}

}  // namespace

void FacetStore::forEachSummary(const std::function<void(int64_t, const FacetRecordSummary&)>& visit) const {
  forEachValue(impl_->env, impl_->facets, [&](int64_t id, std::span<const uint8_t> bytes) {
    Reader reader(bytes.first(std::min<size_t>(bytes.size(), kHeaderBytes)), kStoreName);
    if (reader.value<uint32_t>() != kRecordMagic) throw InputError("facet store: not a facet record (bad magic)");
    const auto vertices = reader.value<uint64_t>();
    const auto triangles = reader.value<uint64_t>();
    FacetRecordSummary summary;
    summary.inputTriangles = reader.value<int64_t>();
    // Layout (encodeFacetRecord): header, ids, positions, corners, labels, hook flags.
    if (vertices > bytes.size() || triangles > bytes.size() ||
        bytes.size() != kHeaderBytes + vertices * 32 + triangles * 21) {
      throw InputError(fmt::format("facet store: corrupt facet record {}", id));
    }
    summary.triangles = static_cast<int64_t>(triangles);
    for (uint8_t flag : bytes.last(triangles)) summary.hookTriangles += flag != 0;
    visit(id, summary);
  });
  releaseMappedPages();
}

void FacetStore::forEach(const std::function<void(int64_t, const FacetRecord&)>& visit) const {
  // A whole read (the glue) faults the map's pages in, with their
  // neighbours: drop them every 2048 records and at the end.
  PageReleaseCadence release(2048);
  forEachValue(impl_->env, impl_->facets, [&](int64_t id, std::span<const uint8_t> bytes) {
    visit(id, decodeFacetRecord(bytes));
    if (release.tick()) releaseMappedPages();
  });
  releaseMappedPages();
}

void FacetStore::putMeta(const std::string& key, const std::string& value) {
  Txn txn(kStoreName, impl_->env, 0);
  MDB_val k{key.size(), const_cast<char*>(key.data())};
  MDB_val v{value.size(), const_cast<char*>(value.data())};
  check(mdb_put(txn.txn, impl_->meta, &k, &v, 0), "write meta " + key);
  txn.commit();
}

std::optional<std::string> FacetStore::getMeta(const std::string& key) const {
  Txn txn(kStoreName, impl_->env, MDB_RDONLY);
  MDB_val k{key.size(), const_cast<char*>(key.data())}, v{};
  const int rc = mdb_get(txn.txn, impl_->meta, &k, &v);
  if (rc == MDB_NOTFOUND) return std::nullopt;
  check(rc, "read meta " + key);
  return std::string(static_cast<const char*>(v.mv_data), v.mv_size);
}

}  // namespace grainmesh
