#include "grainmesh/pipeline/facet_store.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "grainmesh/errors.hpp"
#include "pipeline/lmdb_records.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

FacetRecord sampleRecord(int32_t label, int triangles) {
  FacetRecord record;
  for (int t = 0; t < triangles; ++t) {
    for (int c = 0; c < 3; ++c) {
      record.mesh.vertices.push_back({0.5 * t, 0.25 * c, 1.0 / 3.0 + label});
      record.mesh.vertexIds.push_back(static_cast<uint64_t>(1000 * label + 3 * t + c));
    }
    record.mesh.triangles.push_back({3 * t, 3 * t + 1, 3 * t + 2});
    record.mesh.triangleLabels.push_back({label, label + 1});
    record.hookFlags.push_back(static_cast<uint8_t>(t % 2));
  }
  record.inputTriangles = 10 * triangles;
  return record;
}

void expectSame(const FacetRecord& a, const FacetRecord& b) {
  EXPECT_EQ(a.mesh.vertices, b.mesh.vertices);  // bit-exact doubles
  EXPECT_EQ(a.mesh.vertexIds, b.mesh.vertexIds);
  EXPECT_EQ(a.mesh.triangles, b.mesh.triangles);
  EXPECT_EQ(a.mesh.triangleLabels, b.mesh.triangleLabels);
  EXPECT_EQ(a.hookFlags, b.hookFlags);
  EXPECT_EQ(a.inputTriangles, b.inputTriangles);
}

TEST(FacetStore, RecordsRoundTripAcrossReopening) {
  testing::ScratchDir scratch;
  const FacetRecord r3 = sampleRecord(3, 4), r1 = sampleRecord(1, 2), empty = sampleRecord(7, 0);
  {
    FacetStore store(scratch / "store");
    std::vector<std::pair<int64_t, const FacetRecord*>> batch = {{3, &r3}, {1, &r1}, {300, &empty}};
    store.putBatch(batch);
    store.putMeta("fingerprint", "abc");
  }
  FacetStore store(scratch / "store");
  EXPECT_EQ(store.size(), 3);
  EXPECT_EQ(store.ids(), (std::vector<int64_t>{1, 3, 300}));  // numeric order, not text order
  EXPECT_TRUE(store.contains(3));
  EXPECT_FALSE(store.contains(2));
  expectSame(*store.get(3), r3);
  expectSame(*store.get(300), empty);
  EXPECT_FALSE(store.get(2).has_value());
  std::vector<int64_t> visited;
  store.forEach([&](int64_t id, const FacetRecord& record) {
    visited.push_back(id);
    if (id == 1) expectSame(record, r1);
  });
  EXPECT_EQ(visited, (std::vector<int64_t>{1, 3, 300}));
  // Summaries: counts without decoding (sampleRecord flags every odd triangle).
  std::vector<std::pair<int64_t, std::array<int64_t, 3>>> summaries;
  store.forEachSummary([&](int64_t id, const FacetRecordSummary& s) {
    summaries.push_back({id, {s.inputTriangles, s.triangles, s.hookTriangles}});
  });
  EXPECT_EQ(summaries, (std::vector<std::pair<int64_t, std::array<int64_t, 3>>>{
                           {1, {20, 2, 1}}, {3, {40, 4, 2}}, {300, {0, 0, 0}}}));
  EXPECT_EQ(store.getMeta("fingerprint"), "abc");
  EXPECT_FALSE(store.getMeta("other").has_value());
}

TEST(FacetStore, BoundedTransactionsKeepTheRecordsCommittedBeforeAFailure) {
  testing::ScratchDir scratch;
  const FacetRecord r1 = sampleRecord(1, 3), r2 = sampleRecord(2, 5);
  FacetRecord broken = sampleRecord(4, 2);
  broken.hookFlags.pop_back();  // inconsistent: encoding throws
  const std::vector<std::pair<int64_t, const FacetRecord*>> batch = {{1, &r1}, {2, &r2}, {4, &broken}};
  {
    // One transaction: all or nothing.
    FacetStore store(scratch / "atomic");
    EXPECT_THROW(store.putBatch(batch), std::invalid_argument);
    EXPECT_EQ(store.size(), 0);
  }
  // A commit after every record: the two whole records before the failure stay.
  FacetStore store(scratch / "bounded");
  FacetPutOptions options;
  options.transactionBytes = 1;
  EXPECT_THROW(store.putBatch(batch, options), std::invalid_argument);
  EXPECT_EQ(store.ids(), (std::vector<int64_t>{1, 2}));
  expectSame(*store.get(2), r2);
  // Larger transactions store the same bytes.
  options.transactionBytes = 1 << 20;
  const std::vector<std::pair<int64_t, const FacetRecord*>> good = {{1, &r1}, {2, &r2}};
  FacetStore other(scratch / "large");
  other.putBatch(good, options);
  expectSame(*other.get(1), r1);
  expectSame(*other.get(2), r2);
}

TEST(FacetStore, CorruptRecordsAreInputErrors) {
  std::vector<uint8_t> bytes = encodeFacetRecord(sampleRecord(2, 3));
  EXPECT_NO_THROW(decodeFacetRecord(bytes));
  std::vector<uint8_t> truncated(bytes.begin(), bytes.end() - 5);
  EXPECT_THROW(decodeFacetRecord(truncated), InputError);
  std::vector<uint8_t> badMagic = bytes;
  badMagic[0] ^= 0xff;
  EXPECT_THROW(decodeFacetRecord(badMagic), InputError);
  std::vector<uint8_t> trailing = bytes;
  trailing.push_back(0);
  EXPECT_THROW(decodeFacetRecord(trailing), InputError);
}

// LMDB maps data.mdb: reading a page past the end of a truncated file was a
// SIGBUS (grainmesh glue, run --resume), not an error.
TEST(FacetStore, TruncatedDataFileIsAnInputError) {
  testing::ScratchDir scratch;
  const FacetRecord big = sampleRecord(5, 4000);  // about 470 KB
  {
    FacetStore store(scratch / "store");
    std::vector<std::pair<int64_t, const FacetRecord*>> batch;
    for (int64_t id = 0; id < 5; ++id) batch.push_back({id, &big});
    store.putBatch(batch);
  }
  const std::filesystem::path file = scratch / "store" / "data.mdb";
  ASSERT_GT(std::filesystem::file_size(file), 2000000u);
  std::filesystem::resize_file(file, 1000000);
  try {
    FacetStore store(scratch / "store");
    store.forEach([](int64_t, const FacetRecord&) {});
    ADD_FAILURE() << "no error for a truncated store";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(file.string() + " is truncated: 1000000 bytes, the store needs "), std::string::npos)
        << message;
    EXPECT_NE(message.find("remove the work folder"), std::string::npos) << message;
  }
}

TEST(FacetStore, UnusableFolderIsAResourceError) {
  testing::ScratchDir scratch;
  // A regular file where the store's folder should be.
  { std::ofstream(scratch / "file") << "x"; }
  EXPECT_THROW(FacetStore(scratch / "file"), ResourceError);
}

// A full disk reaches LMDB as ENOSPC, or as EIO from a commit's write-back
// (seen on a full tmpfs): the error names the store's folder and the cause.
TEST(FacetStore, DiskErrorsNameTheFolderAndTheLikelyCause) {
  testing::ScratchDir dir;
  MDB_env* env = lmdb_records::openEnvironment("facet store", dir / "store", 1 << 20);
  EXPECT_EQ(std::filesystem::path(lmdb_records::environmentPath(env)), dir / "store");
  mdb_env_close(env);
  for (int code : {EIO, ENOSPC}) {
    try {
      lmdb_records::check(code, "facet store", "commit to " + (dir / "store").string());
      ADD_FAILURE() << "no error for " << code;
    } catch (const ResourceError& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find("facet store: commit to " + (dir / "store").string()), std::string::npos) << message;
      EXPECT_NE(message.find("(disk full or not writable?)"), std::string::npos) << message;
    }
  }
  try {
    lmdb_records::check(MDB_MAP_FULL, "facet store", "write facet 7");
    ADD_FAILURE() << "no error for MDB_MAP_FULL";
  } catch (const ResourceError& e) {
    EXPECT_EQ(std::string(e.what()).find("disk full"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace grainmesh
