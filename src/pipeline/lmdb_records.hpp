#pragma once
// LMDB and byte-record helpers shared by the facet store and the block
// store (private to src/pipeline). `store` names the store in error
// messages ("facet store", "block store").
#include <fmt/format.h>
#include <lmdb.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh::lmdb_records {

inline void check(int rc, const char* store, const std::string& what) {
  if (rc == MDB_SUCCESS) return;
  // A full disk shows as ENOSPC, or as EIO when the commit's write-back fails.
  const bool disk = rc == EIO || rc == ENOSPC || rc == EDQUOT;
  throw ResourceError(
      fmt::format("{}: {}: {}{}", store, what, mdb_strerror(rc), disk ? " (disk full or not writable?)" : ""));
}

// The store's folder, for error messages (empty if LMDB cannot say).
inline std::string environmentPath(MDB_env* env) {
  const char* path = nullptr;
  if (env != nullptr && mdb_env_get_path(env, &path) == MDB_SUCCESS && path != nullptr) return path;
  return {};
}

// Big-endian keys sort numerically in LMDB's default byte order.
inline void putBigEndian(uint8_t* out, uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i) out[i] = static_cast<uint8_t>(value >> (8 * (bytes - 1 - i)));
}
inline uint64_t getBigEndian(const uint8_t* in, int bytes) {
  uint64_t value = 0;
  for (int i = 0; i < bytes; ++i) value = (value << 8) | in[i];
  return value;
}

template <typename T>
void append(std::vector<uint8_t>& out, const T* data, size_t count) {
  // resize + memcpy: gcc 12 warns falsely (-Wstringop-overflow) on insert.
  const size_t size = count * sizeof(T), offset = out.size();
  if (size == 0) return;  // memcpy with a null pointer is undefined even for 0 bytes
  out.resize(offset + size);
  std::memcpy(out.data() + offset, data, size);
}

class Reader {
 public:
  Reader(std::span<const uint8_t> bytes, const char* store) : bytes_(bytes), store_(store) {}
  template <typename T>
  void read(T* data, size_t count) {
    const size_t size = count * sizeof(T);
    if (size == 0) return;
    if (size > bytes_.size() - offset_) throw InputError(fmt::format("{}: truncated record", store_));
    std::memcpy(data, bytes_.data() + offset_, size);
    offset_ += size;
  }
  template <typename T>
  T value() {
    T v{};
    read(&v, 1);
    return v;
  }
  bool atEnd() const { return offset_ == bytes_.size(); }

 private:
  std::span<const uint8_t> bytes_;
  const char* store_;
  size_t offset_ = 0;
};

// A mesh's arrays in record order: vertex ids, positions (x, y, z float64),
// triangles (3 int32), labels (2 int32). The counts are written by the caller.
inline void appendMeshArrays(std::vector<uint8_t>& out, const SurfaceMesh& mesh) {
  // reinterpret_cast, not data()->data(): the vectors may be empty.
  append(out, mesh.vertexIds.data(), mesh.vertexIds.size());
  append(out, reinterpret_cast<const double*>(mesh.vertices.data()), mesh.vertices.size() * 3);
  append(out, reinterpret_cast<const int32_t*>(mesh.triangles.data()), mesh.triangles.size() * 3);
  append(out, reinterpret_cast<const int32_t*>(mesh.triangleLabels.data()), mesh.triangleLabels.size() * 2);
}

// Reads what appendMeshArrays wrote and checks the vertex indices.
inline void readMeshArrays(Reader& reader, uint64_t vertices, uint64_t triangles, SurfaceMesh& mesh,
                           const char* store) {
  mesh.vertexIds.resize(vertices);
  mesh.vertices.resize(vertices);
  mesh.triangles.resize(triangles);
  mesh.triangleLabels.resize(triangles);
  reader.read(mesh.vertexIds.data(), vertices);
  reader.read(reinterpret_cast<double*>(mesh.vertices.data()), vertices * 3);
  reader.read(reinterpret_cast<int32_t*>(mesh.triangles.data()), triangles * 3);
  reader.read(reinterpret_cast<int32_t*>(mesh.triangleLabels.data()), triangles * 2);
  for (const auto& triangle : mesh.triangles) {
    for (int32_t v : triangle) {
      if (v < 0 || static_cast<uint64_t>(v) >= vertices) {
        throw InputError(fmt::format("{}: vertex index out of range", store));
      }
    }
  }
}

// Creates `folder` and opens an LMDB environment there (one process, several
// named tables, map of `mapSizeBytes`).
inline MDB_env* openEnvironment(const char* store, const std::filesystem::path& folder, size_t mapSizeBytes) {
  std::error_code error;
  std::filesystem::create_directories(folder, error);
  if (error) throw ResourceError(fmt::format("{}: cannot create {}: {}", store, folder.string(), error.message()));
  MDB_env* env = nullptr;
  check(mdb_env_create(&env), store, "create environment");
  auto fail = [&](int rc, const std::string& what) {
    mdb_env_close(env);
    check(rc, store, what);
  };
  if (const int rc = mdb_env_set_maxdbs(env, 4); rc != MDB_SUCCESS) fail(rc, "set max dbs");
  if (const int rc = mdb_env_set_mapsize(env, mapSizeBytes); rc != MDB_SUCCESS) fail(rc, "set map size");
  if (const int rc = mdb_env_open(env, folder.c_str(), MDB_NOTLS, 0644); rc != MDB_SUCCESS) {
    fail(rc, "cannot open " + folder.string());
  }
  return env;
}

// Reads and writes through LMDB's map fault its pages in, with their
// neighbours, far faster than a unit of work ends: loops over records drop
// them every `every` records (tick() says when).
class PageReleaseCadence {
 public:
  explicit PageReleaseCadence(int64_t every) : every_(every) {}
  bool tick() {
    if (++count_ < every_) return false;
    count_ = 0;
    return true;
  }

 private:
  int64_t every_, count_ = 0;
};

// A transaction aborted unless committed.
struct Txn {
  MDB_txn* txn = nullptr;
  const char* store;
  MDB_env* env;
  Txn(const char* storeName, MDB_env* environment, unsigned flags) : store(storeName), env(environment) {
    check(mdb_txn_begin(env, nullptr, flags, &txn), store, "begin transaction");
  }
  ~Txn() {
    if (txn) mdb_txn_abort(txn);
  }
  Txn(const Txn&) = delete;
  Txn& operator=(const Txn&) = delete;
  void commit() {
    const int rc = mdb_txn_commit(txn);
    txn = nullptr;
    if (rc != MDB_SUCCESS) check(rc, store, "commit to " + environmentPath(env));
  }
};

}  // namespace grainmesh::lmdb_records
