#pragma once
// The on-disk store of the out-of-core pipeline (paper section 5): every
// facet, once extracted and simplified on its own, is kept here with its
// hooks (the triangles at triple lines, locked while the facet was simplified)
// until the glue pass joins all facets through their shared, deterministically
// numbered triple-line vertices. An LMDB environment keyed by facet id,
// crash-safe: records are written in transactions (FacetPutOptions), so
// after a crash or kill -9 the store holds whole records only.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

struct FacetRecord {
  SurfaceMesh mesh;                 // with vertexIds (ids of the midpoint surface)
  std::vector<uint8_t> hookFlags;   // per triangle: 1 = hook (locked, at a triple line)
  int64_t inputTriangles = 0;       // midpoint triangles of the facet
};

// A stored record's counts, read without decoding its mesh.
struct FacetRecordSummary {
  int64_t inputTriangles = 0;  // midpoint triangles of the facet
  int64_t triangles = 0;
  int64_t hookTriangles = 0;
};

struct FacetStoreOptions {
  // Address space reserved for the store (a sparse file grows as needed).
  uint64_t mapSizeBytes = uint64_t{1} << 40;
};

struct FacetPutOptions {
  // Commit whenever the open transaction holds this many record bytes, and
  // drop the store's mapped pages after each commit (LMDB leaves the pages
  // it writes resident). 0: one transaction for the whole batch (all or
  // nothing). Either way every record is stored whole or not at all.
  int64_t transactionBytes = 0;
};

class FacetStore {
 public:
  // Opens (creating if needed) the store in `folder`. Throws ResourceError,
  // or InputError for a data file shorter than its pages (truncated).
  explicit FacetStore(const std::filesystem::path& folder, const FacetStoreOptions& options = {});
  ~FacetStore();
  FacetStore(const FacetStore&) = delete;
  FacetStore& operator=(const FacetStore&) = delete;

  // Writes the records (see FacetPutOptions for the transactions).
  void putBatch(std::span<const std::pair<int64_t, const FacetRecord*>> records, const FacetPutOptions& options = {});
  // Drops the store file's pages from this process's resident set.
  void releaseMappedPages() const;
  std::optional<FacetRecord> get(int64_t facetId) const;
  bool contains(int64_t facetId) const;
  // Ids of every stored facet, ascending.
  std::vector<int64_t> ids() const;
  int64_t size() const;
  // Visits every record's counts in ascending id order (a resumed facet
  // stage counts what earlier runs stored); drops the pages it read.
  // Throws InputError for a corrupt record.
  void forEachSummary(const std::function<void(int64_t facetId, const FacetRecordSummary& summary)>& visit) const;
  // Visits every record in ascending id order.
  void forEach(const std::function<void(int64_t facetId, const FacetRecord& record)>& visit) const;

  // Small named values (e.g. the configuration fingerprint).
  void putMeta(const std::string& key, const std::string& value);
  std::optional<std::string> getMeta(const std::string& key) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Serialised form (docs/formats.md): little-endian counts and arrays.
std::vector<uint8_t> encodeFacetRecord(const FacetRecord& record);
// Throws InputError for a truncated or corrupt record.
FacetRecord decodeFacetRecord(std::span<const uint8_t> bytes);

}  // namespace grainmesh
