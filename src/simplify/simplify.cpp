// Smooth-and-simplify (paper sections 5.1-5.2). See simplify.hpp for the
// contract; the structure here:
//  - Shared: the mesh, the domain, the triangle index, per-vertex kind, lock,
//    queue stamp and (per phase) owning slab.
//  - Worker: one slab's priority queue; pops edges, tests and applies
//    collapses and smoothing moves on what the slab owns, defers the rest.
//  - simplifySurface: builds the shared state and runs the phases.
#include "grainmesh/simplify/simplify.hpp"

#include "grainmesh/simplify/confine.hpp"

#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>

#include "grainmesh/errors.hpp"
#include "grainmesh/mesh/predicates.hpp"
#include "grainmesh/simplify/collapse.hpp"
#include "grainmesh/simplify/filters.hpp"
#include "grainmesh/simplify/placement.hpp"
#include "grainmesh/simplify/topology_test.hpp"
#include "grainmesh/simplify/triangle_index.hpp"

namespace grainmesh {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kTestCount = static_cast<int>(SimplifyTest::kCount);

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double length2(const Vec3& a, const Vec3& b) {
  const Vec3 d = sub(a, b);
  return dot(d, d);
}
void boxOf(const Vec3& p0, const Vec3& p1, const Vec3& p2, Vec3& lo, Vec3& hi) {
  for (int k = 0; k < 3; ++k) {
    lo[k] = std::min({p0[k], p1[k], p2[k]});
    hi[k] = std::max({p0[k], p1[k], p2[k]});
  }
}
bool boxesOverlap(const Vec3& lo0, const Vec3& hi0, const Vec3& lo1, const Vec3& hi1) {
  for (int k = 0; k < 3; ++k) {
    if (hi0[k] < lo1[k] || hi1[k] < lo0[k]) return false;
  }
  return true;
}
// A box in floats rounded outward: a conservative stand-in for the double box.
using FloatBox = std::array<float, 6>;  // lo xyz, hi xyz
float floatBelow(double x) {
  const auto f = static_cast<float>(x);
  return static_cast<double>(f) > x ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}
float floatAbove(double x) {
  const auto f = static_cast<float>(x);
  return static_cast<double>(f) < x ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}
FloatBox floatBox(const Vec3& lo, const Vec3& hi) {
  return {floatBelow(lo[0]), floatBelow(lo[1]), floatBelow(lo[2]), floatAbove(hi[0]), floatAbove(hi[1]), floatAbove(hi[2])};
}
bool floatBoxesOverlap(const FloatBox& a, const FloatBox& b) {
  // Branch-free: all six comparisons, then one test.
  return (a[3] >= b[0]) & (b[3] >= a[0]) & (a[4] >= b[1]) & (b[4] >= a[1]) & (a[5] >= b[2]) & (b[5] >= a[2]);
}
bool contains(const std::array<int32_t, 3>& tri, int32_t v) { return tri[0] == v || tri[1] == v || tri[2] == v; }

// Closed triangles A and B (vertex ids and positions) meet anywhere beyond
// the vertices and edge they share by id.
bool trianglesCollide(const std::array<int32_t, 3>& ia, const std::array<const Vec3*, 3>& pa,
                      const std::array<int32_t, 3>& ib, const std::array<const Vec3*, 3>& pb) {
  int shared = 0;
  int sharedA[3], sharedB[3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (ia[i] == ib[j]) {
        sharedA[shared] = i;
        sharedB[shared] = j;
        ++shared;
      }
    }
  }
  if (shared == 0) return trianglesIntersect(*pa[0], *pa[1], *pa[2], *pb[0], *pb[1], *pb[2]);
  if (shared == 1) {
    const int i = sharedA[0], j = sharedB[0];
    // Cheap exact rejections first: one triangle strictly on one side of the
    // other's plane touches it only at the shared vertex.
    const Vec3 &v = *pa[i], &a1 = *pa[(i + 1) % 3], &a2 = *pa[(i + 2) % 3];
    const Vec3 &b1 = *pb[(j + 1) % 3], &b2 = *pb[(j + 2) % 3];
    const int s1 = orient3d(v, a1, a2, b1);
    if (s1 != 0 && s1 == orient3d(v, a1, a2, b2)) return false;
    const int s2 = orient3d(v, b1, b2, a1);
    if (s2 != 0 && s2 == orient3d(v, b1, b2, a2)) return false;
    return trianglesOverlapBeyondSharedVertex(*pa[i], *pa[(i + 1) % 3], *pa[(i + 2) % 3], *pb[(j + 1) % 3],
                                              *pb[(j + 2) % 3]);
  }
  if (shared == 2) {
    const int otherA = 3 - sharedA[0] - sharedA[1], otherB = 3 - sharedB[0] - sharedB[1];
    return trianglesOverlapBeyondSharedEdge(*pa[sharedA[0]], *pa[sharedA[1]], *pa[otherA], *pb[otherB]);
  }
  return true;  // the same triangle twice
}

// Which vertices of B are shared with A (by id), as a bit mask over B's
// corners, and which corners of A they are.
struct Sharing {
  int count = 0;
  int maskB = 0;  // bit j: B's corner j is shared
  int maskA = 0;  // bit i: A's corner i is shared
};
Sharing sharedVertices(const std::array<int32_t, 3>& ia, const std::array<int32_t, 3>& ib) {
  Sharing s;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (ia[i] == ib[j]) {
        ++s.count;
        s.maskA |= 1 << i;
        s.maskB |= 1 << j;
      }
    }
  }
  return s;
}

// Certain separation of B from A (beyond what they share) by A's plane or
// one of A's edge planes containing every shared vertex: B's other corners
// strictly on the far side. False means "not proven".
bool separatedBy(const TriangleFilter& a, const Sharing& sharing, const std::array<const Vec3*, 3>& pb) {
  int positive = 0, negative = 0, others = 0;
  for (int j = 0; j < 3; ++j) {
    if (sharing.maskB & (1 << j)) continue;
    ++others;
    const int side = a.side(*pb[j]);
    positive += side > 0;
    negative += side < 0;
  }
  if (others == 0) return false;
  if (positive == others || negative == others) return true;
  for (int e = 0; e < 3; ++e) {
    // Edge e runs from corner e to e + 1; the shared corners must lie on it.
    const int edgeMask = (1 << e) | (1 << ((e + 1) % 3));
    if ((sharing.maskA & ~edgeMask) != 0) continue;
    int outside = 0;
    for (int j = 0; j < 3; ++j) {
      if (!(sharing.maskB & (1 << j)) && a.outside(e, *pb[j])) ++outside;
    }
    if (outside == others) return true;
  }
  return false;
}

struct QueueEntry {
  float length2;
  int32_t a, b;
  uint32_t stamp;  // stamp[a] + stamp[b] when queued
};
// Edges by length, shortest first: buckets of 1/16 octave of the squared
// length (the top bits of a positive float's pattern, which are monotone),
// last in first out within a bucket (so work stays near the latest change).
class EdgeQueue {
 public:
  EdgeQueue() : buckets_(kBuckets) {}
  void push(const QueueEntry& entry) {
    const size_t key = bucketOf(entry.length2);
    buckets_[key].push_back(entry);
    lowest_ = std::min(lowest_, key);
    ++size_;
  }
  bool pop(QueueEntry& entry) {
    while (lowest_ < kBuckets && buckets_[lowest_].empty()) ++lowest_;
    if (lowest_ == kBuckets) return false;
    entry = buckets_[lowest_].back();
    buckets_[lowest_].pop_back();
    --size_;
    return true;
  }
  size_t size() const { return size_; }
  // Drops the entries `stale` says are outdated, keeping the order of the rest.
  template <class Stale>
  void purge(Stale&& stale) {
    size_ = 0;
    for (auto& bucket : buckets_) {
      bucket.erase(std::remove_if(bucket.begin(), bucket.end(), stale), bucket.end());
      bucket.shrink_to_fit();
      size_ += bucket.size();
    }
  }

 private:
  static constexpr size_t kBuckets = size_t{1} << 12;
  static size_t bucketOf(float length2) {
    return std::bit_cast<uint32_t>(std::max(length2, 0.0f)) >> 19;  // sign bit clear: < 2^12
  }
  std::vector<std::vector<QueueEntry>> buckets_;
  size_t lowest_ = kBuckets;
  size_t size_ = 0;
};

struct Shared {
  EditableMesh& mesh;
  const DomainLabels& domain;
  const SimplifyOptions& options;
  TriangleIndex index;
  std::vector<FloatBox> triangleBox;  // each live triangle's box, for the index's candidates
  std::vector<uint8_t> kind;    // VertexKind
  std::vector<uint8_t> locked;  // never moves
  std::vector<uint32_t> stamp;
  std::vector<int32_t> owner;  // slab owning the vertex this phase, -1 none
  int slabAxis = 0;
  int slabCells = 0;  // 0: serial phase, everything owned by slab 0
  int slabShift = 0;
  std::atomic<int64_t> progressCollapses{0};
  ProgressSink* progress = nullptr;

  int slabOfCell(int64_t cell) const {
    return slabCells == 0 ? 0 : static_cast<int>((cell + slabShift) / slabCells);
  }
  int slabOfPosition(const Vec3& p) const {
    return slabCells == 0 ? 0 : slabOfCell(index.cellCoordinate(p[slabAxis], slabAxis));
  }
  VertexKind kindOf(int32_t v) const { return static_cast<VertexKind>(kind[static_cast<size_t>(v)]); }
};

// One modification under test: vertex `moved` goes to `target`; for a
// collapse, `removed` merges into it. `triangles` are the old stars (sorted);
// `corners[i]` the new corners of triangles[i] (alive[i] false: it vanishes).
struct Modification {
  int32_t moved = -1, removed = -1;
  Vec3 target{}, movedFrom{};
  std::vector<int32_t> triangles;
  std::vector<std::array<int32_t, 3>> corners;
  std::vector<uint8_t> alive, changed;
  std::vector<std::array<int32_t, 2>> segments;  // new boundary-edge segments (moved, other)
};

enum class Outcome { kAccepted, kRefused, kDeferred };

class Worker {
 public:
  Worker(Shared& shared, int slab) : s_(shared), mesh_(shared.mesh), slab_(slab) {}

  // Consumes `initial` (freed once queued).
  void run(std::vector<QueueEntry>& initial);

  SimplifyStats stats;
  CollisionScratch collision;
  std::vector<std::array<int32_t, 2>> deferred;

 private:
  bool owns(int32_t v) const { return s_.owner[static_cast<size_t>(v)] == slab_; }
  // A target as the mesh will store it (SimplifyOptions::positions), before
  // it is deduplicated, assigned a slab or tested.
  Vec3 stored(const Vec3& p) const { return s_.options.positions.snapped(p); }
  bool ownsStar(int32_t v) const {
    for (int32_t c = mesh_.firstCorner(v); c >= 0; c = mesh_.nextCorner(c)) {
      for (int32_t w : mesh_.triangle(c / 3)) {
        if (!owns(w)) return false;
      }
    }
    return true;
  }
  void defer(int32_t a, int32_t b) {
    ++stats.deferred;
    deferred.push_back({std::min(a, b), std::max(a, b)});
  }

  void tryCollapse(const QueueEntry& entry);
  void trySmooth(int32_t v);
  // Returns kCount when every test passes.
  SimplifyTest test(const Modification& m);
  bool selfIntersects(const Modification& m);
  bool newStarProjectsOnce(const Modification& m);
  struct ChangedTriangle;
  bool collides(ChangedTriangle& a, const std::array<int32_t, 3>& ia, const std::array<int32_t, 3>& ib,
                const std::array<const Vec3*, 3>& pb);
  void applyCollapse(const Modification& m);
  void applyMove(const Modification& m);
  // `stars`: the triangles of both ends, sorted, once each.
  void buildCollapse(int32_t kept, int32_t removed, const Vec3& target, const std::vector<int32_t>& stars,
                     Modification& m);
  void buildMove(int32_t v, const Vec3& target, Modification& m);
  bool bilaplacianTarget(int32_t v, Vec3& target);
  Vec3 umbrella(int32_t v, int& count);
  void pushEdgesAround(const std::vector<int32_t>& changed);
  void refreshKind(int32_t v) {
    if (s_.locked[static_cast<size_t>(v)]) return;  // stays fixed
    s_.kind[static_cast<size_t>(v)] = static_cast<uint8_t>(classifyVertex(mesh_, v, topology_));
  }

  const Vec3& newPosition(const Modification& m, int32_t v) const {
    return v == m.moved ? m.target : mesh_.position(v);
  }
  const Vec3& oldPosition(const Modification& m, int32_t v) const {
    return v == m.moved ? m.movedFrom : mesh_.position(v);
  }

  template <class F>
  bool timed(SimplifyTest which, F&& f) {
    ++stats.testCalls[static_cast<size_t>(which)];
    if (!s_.options.timeTests) return f();
    const auto start = Clock::now();
    const bool result = f();
    stats.testSeconds[static_cast<size_t>(which)] += std::chrono::duration<double>(Clock::now() - start).count();
    return result;
  }

  Shared& s_;
  EditableMesh& mesh_;
  int slab_;
  TopologyScratch topology_;
  Modification modification_;
  std::vector<int32_t> star_, killed_, candidates_, edgeTriangles_, curve_, curveB_;
  std::vector<Neighbour> neighbours_, neighbours2_;
  std::vector<Vec3> placements_;
  struct ChangedTriangle {
    size_t index;
    std::array<const Vec3*, 3> p;
    Vec3 lo, hi;
    FloatBox box;
    PlaneFilter plane;
    TriangleFilter filter;  // edge planes, built when first needed
    bool edgesBuilt;
  };
  std::vector<ChangedTriangle> changedGeometry_;
  std::vector<FanSector> fan_;
  std::vector<std::array<Vec3, 2>> oldBoxes_;
  std::vector<int32_t> linkOfEdge_;
  std::vector<int32_t> ring_, changed_;
  EdgeQueue queue_;
};

// Re-queues every edge with an end in `changed` (sorted, owned vertices):
// all their stamps move on first, so each edge gets exactly one valid entry.
void Worker::pushEdgesAround(const std::vector<int32_t>& changed) {
  for (int32_t v : changed) ++s_.stamp[static_cast<size_t>(v)];
  for (int32_t v : changed) {
    collectNeighbours(mesh_, v, neighbours_);
    for (const Neighbour& n : neighbours_) {
      const int32_t w = n.vertex;
      if (!owns(w)) {
        defer(v, w);
        continue;
      }
      if (w < v && std::binary_search(changed.begin(), changed.end(), w)) continue;  // pushed from w
      const auto a = std::min(v, w), b = std::max(v, w);
      queue_.push({static_cast<float>(length2(mesh_.position(a), mesh_.position(b))), a, b,
                   s_.stamp[static_cast<size_t>(a)] + s_.stamp[static_cast<size_t>(b)]});
    }
  }
}

void Worker::run(std::vector<QueueEntry>& initial) {
  for (const QueueEntry& entry : initial) queue_.push(entry);
  const size_t initialSize = initial.size();
  std::vector<QueueEntry>().swap(initial);
  const int64_t target = s_.options.targetTriangles;
  int64_t sinceReport = 0;
  QueueEntry entry;
  // Outdated entries pile up (every collapse re-queues its neighbourhood);
  // drop them when they dominate.
  size_t purgeAt = std::max<size_t>(4 * initialSize, 1 << 16);
  auto stale = [&](const QueueEntry& e) {
    return !mesh_.vertexAlive(e.a) || !mesh_.vertexAlive(e.b) ||
           s_.stamp[static_cast<size_t>(e.a)] + s_.stamp[static_cast<size_t>(e.b)] != e.stamp;
  };
  while (queue_.pop(entry)) {
    if (target > 0 && mesh_.liveTriangles() <= target) break;
    if (queue_.size() > purgeAt) {
      queue_.purge(stale);
      purgeAt = std::max<size_t>(4 * queue_.size(), 1 << 16);
    }
    const int64_t before = stats.collapsesAccepted;
    tryCollapse(entry);
    if (stats.collapsesAccepted != before && ++sinceReport == 4096) {
      const int64_t total = s_.progressCollapses.fetch_add(sinceReport) + sinceReport;
      if (s_.progress != nullptr) s_.progress->update(2 * total);
      sinceReport = 0;
      if (s_.options.checkpoint) s_.options.checkpoint();  // may throw to abandon the simplification
    }
  }
  s_.progressCollapses.fetch_add(sinceReport);
}

void Worker::tryCollapse(const QueueEntry& entry) {
  const int32_t a = entry.a, b = entry.b;
  if (!owns(a) || !owns(b)) {
    defer(a, b);
    return;
  }
  if (!mesh_.vertexAlive(a) || !mesh_.vertexAlive(b)) return;
  if (s_.stamp[static_cast<size_t>(a)] + s_.stamp[static_cast<size_t>(b)] != entry.stamp) return;
  const EdgeKind edgeKind = classifyEdge(mesh_, a, b, edgeTriangles_);
  if (edgeTriangles_.empty()) return;  // no longer an edge
  ++stats.collapsesTried;
  auto refuse = [&](SimplifyTest which) { ++stats.collapseRefusals[static_cast<size_t>(which)]; };
  const Placement placement = collapsePlacement(edgeKind, s_.kindOf(a), s_.kindOf(b));
  if (placement == Placement::kNever) {
    refuse(SimplifyTest::kRule);
    return;
  }
  if (!ownsStar(a) || !ownsStar(b)) {
    --stats.collapsesTried;
    defer(a, b);
    return;
  }
  if (!timed(SimplifyTest::kTopology, [&] { return collapsePreservesTopology(mesh_, a, b, topology_); })) {
    refuse(SimplifyTest::kTopology);
    return;
  }
  // Both stars, sorted: the quadric's planes and every placement's
  // triangles (the topology test has just gathered them).
  star_.assign(topology_.star.begin(), topology_.star.end());
  star_.insert(star_.end(), topology_.starB.begin(), topology_.starB.end());
  std::sort(star_.begin(), star_.end());
  star_.erase(std::unique(star_.begin(), star_.end()), star_.end());
  // Candidate positions: the paper's, then (optionally) safe fallbacks.
  int32_t kept = a, removed = b;
  placements_.clear();
  if (placement == Placement::kKeepFirst) {
    placements_.push_back(mesh_.position(a));
  } else if (placement == Placement::kKeepSecond) {
    kept = b;
    removed = a;
    placements_.push_back(mesh_.position(b));
  } else {
    const Vec3& pa = mesh_.position(a);
    const Vec3& pb = mesh_.position(b);
    const Vec3 midpoint{(pa[0] + pb[0]) / 2, (pa[1] + pb[1]) / 2, (pa[2] + pb[2]) / 2};
    PlaneQuadric quadric;
    for (int32_t t : star_) {
      const auto& tri = mesh_.triangle(t);
      quadric.addTriangle(mesh_.position(tri[0]), mesh_.position(tri[1]), mesh_.position(tri[2]));
    }
    Vec3 optimal = minimizeQuadric(quadric, midpoint, s_.options.quadricThreshold);
    // A far-off optimum of a nearly singular quadric is no better than the midpoint.
    if (length2(optimal, midpoint) > 4 * length2(pa, pb)) optimal = midpoint;
    placements_.push_back(stored(optimal));
    if (s_.options.fallbackPlacements) {
      for (const Vec3& p : {stored(midpoint), pa, pb}) {
        if (std::find(placements_.begin(), placements_.end(), p) == placements_.end()) placements_.push_back(p);
      }
    }
  }
  SimplifyTest firstRefusal = SimplifyTest::kCount;
  bool deferredOnce = false;
  for (const Vec3& target : placements_) {
    if (s_.slabOfPosition(target) != slab_) {
      deferredOnce = true;
      continue;
    }
    ++stats.placementsTried;
    buildCollapse(kept, removed, target, star_, modification_);
    const SimplifyTest result = test(modification_);
    if (result == SimplifyTest::kCount) {
      applyCollapse(modification_);
      ++stats.collapsesAccepted;
      // Smooth around the merged vertex (paper 5.1 step 4), then re-queue
      // every edge whose length or neighbourhood changed (steps 5-6).
      // Only the merged vertex's edges changed length (and its neighbours',
      // if they were smoothed); re-queuing every edge around the ring too
      // retries many refused edges for little gain (final sweeps catch them).
      std::vector<int32_t>& ring = changed_;
      ring.clear();
      if (s_.options.smoothNeighbours || s_.options.requeueRing) {
        collectNeighbours(mesh_, kept, neighbours2_);
        for (const Neighbour& n : neighbours2_) ring.push_back(n.vertex);
      }
      if (s_.options.smoothing) {
        if (s_.options.smoothNeighbours) {
          for (int32_t v : ring) trySmooth(v);
        }
        trySmooth(kept);
      }
      ring.push_back(kept);
      std::sort(ring.begin(), ring.end());
      ring.erase(std::remove_if(ring.begin(), ring.end(), [&](int32_t v) { return !owns(v); }), ring.end());
      pushEdgesAround(ring);
      return;
    }
    if (firstRefusal == SimplifyTest::kCount) firstRefusal = result;
  }
  if (firstRefusal == SimplifyTest::kCount) {
    // Only refused for lying beyond the slab: a later phase may take it.
    if (deferredOnce) {
      --stats.collapsesTried;
      defer(a, b);
    }
    return;
  }
  if (deferredOnce) defer(a, b);
  refuse(firstRefusal);
}

void Worker::buildCollapse(int32_t kept, int32_t removed, const Vec3& target, const std::vector<int32_t>& stars,
                           Modification& m) {
  m.moved = kept;
  m.removed = removed;
  m.target = target;
  m.movedFrom = mesh_.position(kept);
  m.triangles.assign(stars.begin(), stars.end());
  m.corners.resize(m.triangles.size());
  m.alive.resize(m.triangles.size());
  m.changed.resize(m.triangles.size());
  const bool keptMoves = target != m.movedFrom;
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    auto tri = mesh_.triangle(m.triangles[i]);
    const bool hasKept = contains(tri, kept), hasRemoved = contains(tri, removed);
    m.alive[i] = !(hasKept && hasRemoved);
    for (int32_t& w : tri) {
      if (w == removed) w = kept;
    }
    m.corners[i] = tri;
    m.changed[i] = m.alive[i] && (hasRemoved || keptMoves);
  }
  // New boundary-edge segments at the merged vertex: those inherited from
  // the removed end, and all of them if the kept end moves.
  m.segments.clear();
  if (s_.kindOf(removed) == VertexKind::kCurve) {
    curveNeighbours(mesh_, removed, neighbours_, curveB_);
    for (int32_t x : curveB_) {
      if (x != kept) m.segments.push_back({kept, x});
    }
  }
  if (keptMoves && s_.kindOf(kept) == VertexKind::kCurve) {
    curveNeighbours(mesh_, kept, neighbours_, curve_);
    for (int32_t x : curve_) {
      if (x != removed) m.segments.push_back({kept, x});
    }
  }
}

void Worker::buildMove(int32_t v, const Vec3& target, Modification& m) {
  m.moved = v;
  m.removed = -1;
  m.target = target;
  m.movedFrom = mesh_.position(v);
  m.triangles.clear();
  mesh_.appendStar(v, m.triangles);
  std::sort(m.triangles.begin(), m.triangles.end());
  m.corners.resize(m.triangles.size());
  m.alive.assign(m.triangles.size(), 1);
  m.changed.assign(m.triangles.size(), 1);
  for (size_t i = 0; i < m.triangles.size(); ++i) m.corners[i] = mesh_.triangle(m.triangles[i]);
  m.segments.clear();
  if (s_.kindOf(v) == VertexKind::kCurve) {
    curveNeighbours(mesh_, v, neighbours_, curve_);
    for (int32_t x : curve_) m.segments.push_back({v, x});
  }
}

SimplifyTest Worker::test(const Modification& m) {
  const DomainLabels& domain = s_.domain;
  if (!insideDomainBox(domain, m.target)) return SimplifyTest::kDomainBox;
  // Inversion: every surviving changed triangle keeps its normal's direction
  // and a nonzero area.
  const bool inverted = timed(SimplifyTest::kInversion, [&] {
    for (size_t i = 0; i < m.triangles.size(); ++i) {
      if (!m.changed[i]) continue;
      const auto& oldTri = mesh_.triangle(m.triangles[i]);
      const auto& tri = m.corners[i];
      const Vec3 &o0 = oldPosition(m, oldTri[0]), &o1 = oldPosition(m, oldTri[1]), &o2 = oldPosition(m, oldTri[2]);
      const Vec3 &n0 = newPosition(m, tri[0]), &n1 = newPosition(m, tri[1]), &n2 = newPosition(m, tri[2]);
      if (isDegenerateTriangle(n0, n1, n2)) return true;
      if (!(dot(cross(sub(o1, o0), sub(o2, o0)), cross(sub(n1, n0), sub(n2, n0))) > 0)) return true;
    }
    return false;
  });
  if (inverted) return SimplifyTest::kInversion;
  // Shape: no changed triangle may end up below the quality floor unless it
  // already was and does not get worse (slivers help no user, and a floor
  // that refused existing slivers would freeze their neighbourhoods).
  if (s_.options.minTriangleQuality > 0) {
    for (size_t i = 0; i < m.triangles.size(); ++i) {
      if (!m.changed[i]) continue;
      const auto& oldTri = mesh_.triangle(m.triangles[i]);
      const auto& tri = m.corners[i];
      const double newQuality =
          triangleShapeQuality(newPosition(m, tri[0]), newPosition(m, tri[1]), newPosition(m, tri[2]));
      if (newQuality >= s_.options.minTriangleQuality) continue;
      const double oldQuality = triangleShapeQuality(oldPosition(m, oldTri[0]), oldPosition(m, oldTri[1]),
                                                     oldPosition(m, oldTri[2]));
      if (newQuality < oldQuality) return SimplifyTest::kQuality;
    }
  }
  const bool segmentLeaves = timed(SimplifyTest::kEdgeSegment, [&] {
    for (const auto& segment : m.segments) {
      if (segmentLeavesEdgeTetrahedra(domain, newPosition(m, segment[0]), newPosition(m, segment[1]), collision)) {
        return true;
      }
    }
    return false;
  });
  if (segmentLeaves) return SimplifyTest::kEdgeSegment;
  // Swept region: the tetrahedra between every old triangle of the stars
  // (vanishing ones too) and the target; one with the target as a corner is
  // the old triangle itself, which holds no domain vertex.
  const bool swept = timed(SimplifyTest::kSweptVertex, [&] {
    for (int32_t t : m.triangles) {
      const auto& tri = mesh_.triangle(t);
      const Vec3 &o0 = oldPosition(m, tri[0]), &o1 = oldPosition(m, tri[1]), &o2 = oldPosition(m, tri[2]);
      if (m.target == o0 || m.target == o1 || m.target == o2) continue;
      if (tetrahedronContainsDomainVertex(domain, m.target, o0, o1, o2, collision)) return true;
    }
    return false;
  });
  if (swept) return SimplifyTest::kSweptVertex;
  const bool interior = timed(SimplifyTest::kInterior, [&] {
    for (size_t i = 0; i < m.triangles.size(); ++i) {
      if (!m.changed[i]) continue;
      const auto& tri = m.corners[i];
      if (triangleMeetsInteriorElement(domain, newPosition(m, tri[0]), newPosition(m, tri[1]), newPosition(m, tri[2]),
                                       collision)) {
        return true;
      }
      if (s_.options.confineToLabels &&
          triangleMeetsForeignTetrahedron(domain, newPosition(m, tri[0]), newPosition(m, tri[1]),
                                          newPosition(m, tri[2]), *s_.options.confineToLabels)) {
        return true;
      }
    }
    return false;
  });
  if (interior) return SimplifyTest::kInterior;
  const bool crossing = timed(SimplifyTest::kSelfIntersection, [&] { return selfIntersects(m); });
  if (crossing) return SimplifyTest::kSelfIntersection;
  return SimplifyTest::kCount;
}

// Per-thread marks that dedupe the candidates of one query in O(1) each.
struct CandidateMarks {
  std::vector<uint32_t> marks;
  uint32_t epoch = 0;
  uint32_t next(size_t slots) {
    if (marks.size() < slots) marks.resize(slots, 0);
    if (++epoch == 0) {
      std::fill(marks.begin(), marks.end(), 0);
      epoch = 1;
    }
    return epoch;
  }
};

// The changed triangle A and B meet beyond their shared vertices/edge:
// plane filters first (A's plane, B's plane, then edge planes), the exact
// predicates when they cannot decide.
bool Worker::collides(ChangedTriangle& a, const std::array<int32_t, 3>& ia, const std::array<int32_t, 3>& ib,
                      const std::array<const Vec3*, 3>& pb) {
  const Sharing sharing = sharedVertices(ia, ib);
  if (sharing.count == 3) return true;
  if (sharing.count == 2) {
    // Sharing an edge: they meet off it only if B's third corner lies in A's plane.
    const int j = (sharing.maskB & 1) == 0 ? 0 : ((sharing.maskB & 2) == 0 ? 1 : 2);
    if (a.plane.side(*pb[j]) != 0) return false;
    // (Nearly) in A's plane: apart when the corners lie across the edge.
    const int i = (sharing.maskA & 1) == 0 ? 0 : ((sharing.maskA & 2) == 0 ? 1 : 2);
    const Vec3& u = *a.p[static_cast<size_t>((i + 1) % 3)];
    const Vec3& w = *a.p[static_cast<size_t>((i + 2) % 3)];
    if (projectionsMeetOnlyOnEdge(u, w, *a.p[static_cast<size_t>(i)], *pb[j], dominantAxis(a.plane.normal()))) {
      return false;
    }
    return trianglesCollide(ia, a.p, ib, pb);
  }
  if (sharing.count == 1) {
    // Sharing one vertex v: the corner cones at v overlap (the exact test's
    // logic, trianglesOverlapBeyondSharedVertex, on filtered signs).
    const int i = (sharing.maskA & 1) ? 0 : ((sharing.maskA & 2) ? 1 : 2);
    const int j = (sharing.maskB & 1) ? 0 : ((sharing.maskB & 2) ? 1 : 2);
    const Vec3& v = *a.p[static_cast<size_t>(i)];
    const Vec3& a1 = *a.p[static_cast<size_t>((i + 1) % 3)];
    const Vec3& a2 = *a.p[static_cast<size_t>((i + 2) % 3)];
    const Vec3& c = *pb[static_cast<size_t>((j + 1) % 3)];
    const Vec3& d = *pb[static_cast<size_t>((j + 2) % 3)];
    const int sc = a.plane.side(c), sd = a.plane.side(d);
    if (sc != 0 && sc == sd) return false;
    if (sc != 0 && sd != 0) {
      // cd crosses A's plane; the crossing's ray from v must lie in A's wedge.
      const int s1 = orient3dFiltered(c, d, v, a1);
      if (s1 != 0 && s1 != sd) return false;
      const int s2 = orient3dFiltered(c, d, a2, v);
      if (s1 != 0 && s2 != 0) return s2 == sd;
    }
    if (projectionsMeetOnlyAtVertex(v, a1, a2, c, d, dominantAxis(a.plane.normal()))) return false;
    return trianglesCollide(ia, a.p, ib, pb);
  }
  // B's unshared corners strictly on one side of A's plane.
  int positive = 0, negative = 0, others = 0;
  for (int j = 0; j < 3; ++j) {
    if (sharing.maskB & (1 << j)) continue;
    ++others;
    const int side = a.plane.side(*pb[j]);
    positive += side > 0;
    negative += side < 0;
  }
  if (positive == others || negative == others) return false;
  // A's unshared corners strictly on one side of B's plane.
  {
    const PlaneFilter bPlane(*pb[0], *pb[1], *pb[2]);
    int pa = 0, na = 0, oa = 0;
    for (int i = 0; i < 3; ++i) {
      if (sharing.maskA & (1 << i)) continue;
      ++oa;
      const int side = bPlane.side(*a.p[i]);
      pa += side > 0;
      na += side < 0;
    }
    if (pa == oa || na == oa) return false;
  }
  if (!a.edgesBuilt) {
    a.filter = TriangleFilter(*a.p[0], *a.p[1], *a.p[2]);
    a.edgesBuilt = true;
  }
  if (separatedBy(a.filter, sharing, pb)) return false;
  const TriangleFilter b(*pb[0], *pb[1], *pb[2]);
  const Sharing reverse{sharing.count, sharing.maskA, sharing.maskB};
  if (separatedBy(b, reverse, a.p)) return false;
  return trianglesCollide(ia, a.p, ib, pb);
}

bool Worker::selfIntersects(const Modification& m) {
  changedGeometry_.clear();
  Vec3 unionLo{}, unionHi{};
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    if (!m.changed[i]) continue;
    const auto& tri = m.corners[i];
    ChangedTriangle& c = changedGeometry_.emplace_back();
    c.index = i;
    c.p = {&newPosition(m, tri[0]), &newPosition(m, tri[1]), &newPosition(m, tri[2])};
    boxOf(*c.p[0], *c.p[1], *c.p[2], c.lo, c.hi);
    c.box = floatBox(c.lo, c.hi);
    c.plane = PlaneFilter(*c.p[0], *c.p[1], *c.p[2]);
    c.edgesBuilt = false;
    if (changedGeometry_.size() == 1) {
      unionLo = c.lo;
      unionHi = c.hi;
    } else {
      for (int k = 0; k < 3; ++k) {
        unionLo[k] = std::min(unionLo[k], c.lo[k]);
        unionHi[k] = std::max(unionHi[k], c.hi[k]);
      }
    }
  }
  if (changedGeometry_.empty()) return false;
  // Within the new star: every pair with a changed member, once, unless the
  // star is a fan that projects one-to-one (then no pair meets).
  const bool starIsFlat = newStarProjectsOnce(m);
  for (size_t ci = 0; ci < changedGeometry_.size() && !starIsFlat; ++ci) {
    ChangedTriangle& c = changedGeometry_[ci];
    for (size_t j = 0; j < m.triangles.size(); ++j) {
      if (j == c.index || !m.alive[j] || (m.changed[j] && j < c.index)) continue;
      const auto& other = m.corners[j];
      const std::array<const Vec3*, 3> q{&newPosition(m, other[0]), &newPosition(m, other[1]),
                                         &newPosition(m, other[2])};
      Vec3 lo, hi;
      boxOf(*q[0], *q[1], *q[2], lo, hi);
      if (!boxesOverlap(c.lo, c.hi, lo, hi)) continue;
      if (collides(c, m.corners[c.index], other, q)) return true;
    }
  }
  // Against every other surface triangle near the changed ones (the index
  // lists live triangles only).
  thread_local CandidateMarks marks;
  const uint32_t epoch = marks.next(static_cast<size_t>(mesh_.triangleSlots()));
  uint32_t* const markOf = marks.marks.data();
  // Gather the candidates first and prefetch their boxes and marks: the
  // loads then overlap instead of stalling one after another.
  candidates_.clear();
  s_.index.forEach(unionLo, unionHi, [&](int32_t t) { candidates_.push_back(t); });
  const FloatBox* const boxes = s_.triangleBox.data();
  for (int32_t t : candidates_) {
    __builtin_prefetch(&boxes[t]);
    __builtin_prefetch(&markOf[t]);
  }
  const FloatBox unionBox = floatBox(unionLo, unionHi);
  for (int32_t t : candidates_) {
    uint32_t& mark = markOf[t];
    if (mark == epoch) continue;
    mark = epoch;
    const FloatBox& box = boxes[t];
    if (!floatBoxesOverlap(unionBox, box)) continue;
    if (std::binary_search(m.triangles.begin(), m.triangles.end(), t)) continue;
    const std::array<int32_t, 3>* other = nullptr;
    std::array<const Vec3*, 3> q{};
    for (ChangedTriangle& c : changedGeometry_) {
      if (!floatBoxesOverlap(c.box, box)) continue;
      if (other == nullptr) {
        other = &mesh_.triangle(t);
        q = {&mesh_.position((*other)[0]), &mesh_.position((*other)[1]), &mesh_.position((*other)[2])};
      }
      if (collides(c, m.corners[c.index], *other, q)) return true;
    }
  }
  return false;
}

// The alive triangles of the modification all hold the moved vertex: its new star.
bool Worker::newStarProjectsOnce(const Modification& m) {
  fan_.clear();
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    if (!m.alive[i]) continue;
    const auto& tri = m.corners[i];
    const int k = tri[0] == m.moved ? 0 : (tri[1] == m.moved ? 1 : 2);
    const int32_t from = tri[static_cast<size_t>((k + 1) % 3)], to = tri[static_cast<size_t>((k + 2) % 3)];
    fan_.push_back({from, to, &newPosition(m, from), &newPosition(m, to)});
  }
  return fanProjectsOnce(m.target, fan_);
}

void Worker::applyCollapse(const Modification& m) {
  // Old boxes first (the collapse rewrites the triangles).
  oldBoxes_.resize(m.triangles.size());
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    const auto& tri = mesh_.triangle(m.triangles[i]);
    boxOf(mesh_.position(tri[0]), mesh_.position(tri[1]), mesh_.position(tri[2]), oldBoxes_[i][0], oldBoxes_[i][1]);
  }
  // Lk ab: only these vertices' edges merge; every other neighbour keeps its
  // edges (renamed), so its kind.
  linkOfEdge_.clear();
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    if (m.alive[i]) continue;
    for (int32_t w : mesh_.triangle(m.triangles[i])) {
      if (w != m.moved && w != m.removed) linkOfEdge_.push_back(w);
    }
  }
  killed_.clear();
  mesh_.collapseEdge(m.moved, m.removed, m.target, killed_);
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    const int32_t t = m.triangles[i];
    if (!mesh_.triangleAlive(t)) {
      s_.index.remove(t, oldBoxes_[i][0], oldBoxes_[i][1]);
      continue;
    }
    const auto& tri = mesh_.triangle(t);
    Vec3 lo, hi;
    boxOf(mesh_.position(tri[0]), mesh_.position(tri[1]), mesh_.position(tri[2]), lo, hi);
    s_.index.move(t, oldBoxes_[i][0], oldBoxes_[i][1], lo, hi);
    s_.triangleBox[static_cast<size_t>(t)] = floatBox(lo, hi);
  }
  // The merged vertex and the link of the edge changed their edges.
  refreshKind(m.moved);
  for (int32_t w : linkOfEdge_) refreshKind(w);
}

void Worker::applyMove(const Modification& m) {
  oldBoxes_.resize(m.triangles.size());
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    const auto& tri = mesh_.triangle(m.triangles[i]);
    boxOf(mesh_.position(tri[0]), mesh_.position(tri[1]), mesh_.position(tri[2]), oldBoxes_[i][0], oldBoxes_[i][1]);
  }
  mesh_.setPosition(m.moved, m.target);
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    const auto& tri = mesh_.triangle(m.triangles[i]);
    Vec3 lo, hi;
    boxOf(mesh_.position(tri[0]), mesh_.position(tri[1]), mesh_.position(tri[2]), lo, hi);
    s_.index.move(m.triangles[i], oldBoxes_[i][0], oldBoxes_[i][1], lo, hi);
    s_.triangleBox[static_cast<size_t>(m.triangles[i])] = floatBox(lo, hi);
  }
}

// The umbrella U(v) = mean of the neighbours that v's kind smooths over,
// minus v (zero for fixed vertices); `count` is their number (0 if fixed).
Vec3 Worker::umbrella(int32_t v, int& count) {
  count = 0;
  const VertexKind kind = s_.kindOf(v);
  if (kind == VertexKind::kFixed) return {0, 0, 0};
  Vec3 sum{0, 0, 0};
  if (kind == VertexKind::kCurve) {
    curveNeighbours(mesh_, v, neighbours_, curve_);
    for (int32_t w : curve_) {
      for (int k = 0; k < 3; ++k) sum[k] += mesh_.position(w)[k];
    }
    count = static_cast<int>(curve_.size());
  } else {
    // A manifold vertex's triangles form one closed fan: each neighbour
    // follows it in exactly one triangle.
    for (int32_t c = mesh_.firstCorner(v); c >= 0; c = mesh_.nextCorner(c)) {
      const int32_t w = mesh_.triangle(c / 3)[static_cast<size_t>((c % 3 + 1) % 3)];
      for (int k = 0; k < 3; ++k) sum[k] += mesh_.position(w)[k];
      ++count;
    }
  }
  if (count == 0) return {0, 0, 0};
  const Vec3& p = mesh_.position(v);
  return {sum[0] / count - p[0], sum[1] / count - p[1], sum[2] / count - p[2]};
}

// Kobbelt et al.'s bilaplacian step: p - U^2(p) / nu with
// U^2(p) = mean U(q) - U(p) over the neighbours q and nu = 1 + mean 1/n_q.
bool Worker::bilaplacianTarget(int32_t v, Vec3& target) {
  const VertexKind kind = s_.kindOf(v);
  if (kind == VertexKind::kFixed) return false;
  int count = 0;
  const Vec3 own = umbrella(v, count);
  if (count == 0) return false;
  std::vector<int32_t>& ring = ring_;
  ring.clear();
  if (kind == VertexKind::kCurve) {
    curveNeighbours(mesh_, v, neighbours_, curve_);
    ring = curve_;
  } else {
    for (int32_t c = mesh_.firstCorner(v); c >= 0; c = mesh_.nextCorner(c)) {
      ring.push_back(mesh_.triangle(c / 3)[static_cast<size_t>((c % 3 + 1) % 3)]);
    }
  }
  Vec3 second{0, 0, 0};
  double inverseCounts = 0, edgeLengths = 0;
  for (int32_t q : ring) {
    edgeLengths += std::sqrt(length2(mesh_.position(q), mesh_.position(v)));
    int qCount = 0;
    const Vec3 u = umbrella(q, qCount);
    for (int k = 0; k < 3; ++k) second[k] += u[k];
    if (qCount > 0) inverseCounts += 1.0 / qCount;
  }
  const double n = static_cast<double>(ring.size());
  const double nu = 1 + inverseCounts / n;
  const Vec3& p = mesh_.position(v);
  for (int k = 0; k < 3; ++k) target[k] = p[k] - (second[k] / n - own[k]) / nu;
  for (double x : target) {
    if (!std::isfinite(x)) return false;
  }
  const double minStep = s_.options.minSmoothingStep * edgeLengths / n;
  if (length2(target, p) < minStep * minStep) return false;
  const bool moves = target != p;
  target = stored(target);
  return moves;
}

void Worker::trySmooth(int32_t v) {
  if (!mesh_.vertexAlive(v) || s_.locked[static_cast<size_t>(v)] || s_.kindOf(v) == VertexKind::kFixed) return;
  if (!owns(v) || !ownsStar(v)) return;
  Vec3 target;
  if (!bilaplacianTarget(v, target)) return;
  const Vec3 start = mesh_.position(v);
  for (int attempt = 0; attempt < (s_.options.halfStepRetry ? 2 : 1); ++attempt) {
    if (attempt == 1) {
      for (int k = 0; k < 3; ++k) target[k] = (start[k] + target[k]) / 2;
      target = stored(target);
    }
    if (s_.slabOfPosition(target) != slab_) continue;
    ++stats.movesTried;
    buildMove(v, target, modification_);
    const SimplifyTest result = test(modification_);
    if (result == SimplifyTest::kCount) {
      applyMove(modification_);
      ++stats.movesAccepted;
      return;
    }
    ++stats.moveRefusals[static_cast<size_t>(result)];
  }
}

void mergeStats(SimplifyStats& into, const SimplifyStats& from) {
  into.collapsesTried += from.collapsesTried;
  into.collapsesAccepted += from.collapsesAccepted;
  into.placementsTried += from.placementsTried;
  into.movesTried += from.movesTried;
  into.movesAccepted += from.movesAccepted;
  into.deferred += from.deferred;
  for (int i = 0; i < kTestCount; ++i) {
    into.collapseRefusals[static_cast<size_t>(i)] += from.collapseRefusals[static_cast<size_t>(i)];
    into.moveRefusals[static_cast<size_t>(i)] += from.moveRefusals[static_cast<size_t>(i)];
    into.testCalls[static_cast<size_t>(i)] += from.testCalls[static_cast<size_t>(i)];
    into.testSeconds[static_cast<size_t>(i)] += from.testSeconds[static_cast<size_t>(i)];
  }
}

void mergeCounters(CollisionCounters& into, const CollisionCounters& from) {
  into.cubes += from.cubes;
  into.tetrahedra += from.tetrahedra;
  into.exactTests += from.exactTests;
  into.refusedOutside += from.refusedOutside;
}

using EdgeList = std::vector<std::array<int32_t, 2>>;

// Every edge once (a < b), in vertex order.
EdgeList allEdges(const EditableMesh& mesh) {
  const int32_t n = mesh.vertexSlots();
  constexpr int32_t kChunk = 1 << 14;
  const int32_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<EdgeList> parts(static_cast<size_t>(chunks));
  tbb::parallel_for(0, chunks, [&](int32_t chunk) {
    std::vector<Neighbour> neighbours;
    EdgeList& out = parts[static_cast<size_t>(chunk)];
    for (int32_t v = chunk * kChunk; v < std::min(n, (chunk + 1) * kChunk); ++v) {
      collectNeighbours(mesh, v, neighbours);
      for (const Neighbour& w : neighbours) {
        if (w.vertex > v) out.push_back({v, w.vertex});
      }
    }
  });
  EdgeList edges;
  for (auto& part : parts) edges.insert(edges.end(), part.begin(), part.end());
  return edges;
}

// The vertices the caller locks (lockedVertices and the corners of
// lockedTriangles), in its numbering. Throws ConfigError for an entry out of
// range; corners out of range are left to validateSurface.
std::vector<uint8_t> lockedInputVertices(const SurfaceMesh& surface, const SimplifyOptions& options) {
  const size_t vertexCount = surface.vertices.size();
  std::vector<uint8_t> locked(vertexCount, 0);
  for (int32_t v : options.lockedVertices) {
    if (v < 0 || static_cast<size_t>(v) >= vertexCount) {
      throw ConfigError(fmt::format("simplify: locked vertex {} out of range 0..{}", v, vertexCount));
    }
    locked[static_cast<size_t>(v)] = 1;
  }
  for (int32_t t : options.lockedTriangles) {
    if (t < 0 || static_cast<size_t>(t) >= surface.triangles.size()) {
      throw ConfigError(fmt::format("simplify: locked triangle {} out of range 0..{}", t, surface.triangles.size()));
    }
    for (int32_t v : surface.triangles[static_cast<size_t>(t)]) {
      if (v >= 0 && static_cast<size_t>(v) < vertexCount) locked[static_cast<size_t>(v)] = 1;
    }
  }
  return locked;
}

// Confined simplification: a triangle with a corner in a closed foreign
// tetrahedron can never change (the confinement refuses it), so its corners
// are locked and no modification around it is tried. Cuts the per-facet
// stage's refused tries; the result only differs in which tries are made.
void lockForeignContacts(const SurfaceMesh& surface, const DomainLabels& domain, const std::array<int32_t, 2>& labels,
                         std::vector<uint8_t>& locked) {
  std::vector<uint8_t> touching(surface.vertices.size());
  for (size_t v = 0; v < surface.vertices.size(); ++v) {
    touching[v] = pointInForeignTetrahedron(domain, surface.vertices[v], labels);
  }
  for (const auto& triangle : surface.triangles) {
    if (!(touching[triangle[0]] | touching[triangle[1]] | touching[triangle[2]])) continue;
    for (int32_t v : triangle) locked[static_cast<size_t>(v)] = 1;
  }
}

// The checks EditableMesh makes, in the caller's numbering, plus: every
// vertex of a triangle lies in the domain the tests look at. Locked vertices
// may lie outside it: they never move, and every test of a modification near
// them that reaches beyond the domain refuses it. So a block's domain need
// only cover its window, not the far ends of long locked triangles it loads
// as context (block_stage.cpp).
void validateSurface(const SurfaceMesh& surface, const DomainLabels& domain, const std::vector<uint8_t>& locked) {
  const size_t vertexCount = surface.vertices.size();
  if (vertexCount >= static_cast<size_t>(INT32_MAX) || surface.triangles.size() * 3 >= static_cast<size_t>(INT32_MAX)) {
    throw InputError(fmt::format("simplify: mesh with {} vertices and {} triangles is too large", vertexCount,
                                 surface.triangles.size()));
  }
  if (surface.triangleLabels.size() != surface.triangles.size()) {
    throw InputError(fmt::format("simplify: mesh has {} triangles but {} label pairs", surface.triangles.size(),
                                 surface.triangleLabels.size()));
  }
  for (size_t t = 0; t < surface.triangles.size(); ++t) {
    const auto& tri = surface.triangles[t];
    for (int32_t v : tri) {
      if (v < 0 || static_cast<size_t>(v) >= vertexCount) {
        throw InputError(fmt::format("simplify: triangle {} has vertex index {} out of range 0..{}", t, v, vertexCount));
      }
      const Vec3& p = surface.vertices[static_cast<size_t>(v)];
      if (!locked[static_cast<size_t>(v)] && !insideDomainBox(domain, p)) {
        throw InputError(fmt::format("simplify: vertex {} at ({}, {}, {}) lies outside the label volume's domain; "
                                     "is the mesh from this volume?",
                                     v, p[0], p[1], p[2]));
      }
    }
  }
}

struct SpatialOrder {
  std::vector<int32_t> vertexOrder, vertexRank;      // new -> old, old -> new
  std::vector<int32_t> triangleOrder, triangleRank;
};

uint64_t spreadBits(uint64_t x) {  // 21 bits to every third of 63
  x &= 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffULL;
  x = (x | x << 16) & 0x1f0000ff0000ffULL;
  x = (x | x << 8) & 0x100f00f00f00f00fULL;
  x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
  x = (x | x << 2) & 0x1249249249249249ULL;
  return x;
}

// In the source volume's voxel indices, not the piece's: a facet's or block's
// order (and so its result) must not depend on where its crop was cut from
// (the crop's own origin rounds differently for spacings such as 0.3).
uint64_t mortonKey(const DomainLabels& domain, const Vec3& p) {
  uint64_t key = 0;
  for (int a = 0; a < 3; ++a) {
    const double index = (p[a] - domain.sourceOrigin()[a]) / domain.header().spacing[a] + 1;
    const double q = std::clamp(std::floor(index * 2), 0.0, double{(1 << 21) - 1});
    key |= spreadBits(static_cast<uint64_t>(q)) << a;
  }
  return key;
}

SpatialOrder spatialOrder(const SurfaceMesh& surface, const DomainLabels& domain) {
  SpatialOrder order;
  const auto sortByKey = [](std::vector<std::pair<uint64_t, int32_t>>& keyed, std::vector<int32_t>& forward,
                            std::vector<int32_t>& rank) {
    std::sort(keyed.begin(), keyed.end());  // unique (key, index) pairs: deterministic
    forward.resize(keyed.size());
    rank.resize(keyed.size());
    for (size_t i = 0; i < keyed.size(); ++i) {
      forward[i] = keyed[i].second;
      rank[static_cast<size_t>(keyed[i].second)] = static_cast<int32_t>(i);
    }
  };
  std::vector<std::pair<uint64_t, int32_t>> keyed(surface.vertices.size());
  tbb::parallel_for(size_t{0}, keyed.size(), [&](size_t v) {
    keyed[v] = {mortonKey(domain, surface.vertices[v]), static_cast<int32_t>(v)};
  });
  sortByKey(keyed, order.vertexOrder, order.vertexRank);
  keyed.resize(surface.triangles.size());
  tbb::parallel_for(size_t{0}, keyed.size(), [&](size_t t) {
    const auto& tri = surface.triangles[t];
    Vec3 centre{};
    for (int32_t v : tri) {
      for (int a = 0; a < 3; ++a) centre[a] += surface.vertices[static_cast<size_t>(v)][a] / 3;
    }
    keyed[t] = {mortonKey(domain, centre), static_cast<int32_t>(t)};
  });
  sortByKey(keyed, order.triangleOrder, order.triangleRank);
  return order;
}

SurfaceMesh permuted(const SurfaceMesh& surface, const SpatialOrder& order) {
  SurfaceMesh out;
  out.vertices.resize(surface.vertices.size());
  for (size_t i = 0; i < out.vertices.size(); ++i) {
    out.vertices[i] = surface.vertices[static_cast<size_t>(order.vertexOrder[i])];
  }
  out.triangles.resize(surface.triangles.size());
  out.triangleLabels.resize(surface.triangles.size());
  for (size_t i = 0; i < out.triangles.size(); ++i) {
    const auto t = static_cast<size_t>(order.triangleOrder[i]);
    for (int k = 0; k < 3; ++k) {
      out.triangles[i][static_cast<size_t>(k)] =
          order.vertexRank[static_cast<size_t>(surface.triangles[t][static_cast<size_t>(k)])];
    }
    out.triangleLabels[i] = surface.triangleLabels[t];
  }
  return out;
}

// The live mesh with the survivors in the caller's original order.
SurfaceMesh compactInInputOrder(const EditableMesh& mesh, const SpatialOrder& order,
                                const std::vector<uint64_t>& inputIds, std::vector<int32_t>& vertexMap) {
  SurfaceMesh out;
  const size_t vertexCount = order.vertexOrder.size();
  vertexMap.assign(vertexCount, -1);
  for (size_t v = 0; v < vertexCount; ++v) {
    const int32_t slot = order.vertexRank[v];
    if (!mesh.vertexAlive(slot) || mesh.firstCorner(slot) < 0) continue;
    vertexMap[v] = static_cast<int32_t>(out.vertices.size());
    out.vertices.push_back(mesh.position(slot));
    if (inputIds.size() == vertexCount) out.vertexIds.push_back(inputIds[v]);
  }
  out.triangles.reserve(static_cast<size_t>(mesh.liveTriangles()));
  out.triangleLabels.reserve(static_cast<size_t>(mesh.liveTriangles()));
  for (size_t t = 0; t < order.triangleOrder.size(); ++t) {
    const int32_t slot = order.triangleRank[t];
    if (!mesh.triangleAlive(slot)) continue;
    std::array<int32_t, 3> tri{};
    for (int k = 0; k < 3; ++k) {
      tri[static_cast<size_t>(k)] = vertexMap[static_cast<size_t>(order.vertexOrder[static_cast<size_t>(
          mesh.triangle(slot)[static_cast<size_t>(k)])])];
    }
    out.triangles.push_back(tri);
    out.triangleLabels.push_back(mesh.labels(slot));
  }
  return out;
}

}  // namespace

std::string_view simplifyTestName(SimplifyTest test) {
  switch (test) {
    case SimplifyTest::kRule: return "placement rule";
    case SimplifyTest::kTopology: return "topology";
    case SimplifyTest::kDomainBox: return "domain box";
    case SimplifyTest::kInversion: return "inversion";
    case SimplifyTest::kQuality: return "triangle quality";
    case SimplifyTest::kEdgeSegment: return "boundary-edge segment";
    case SimplifyTest::kSweptVertex: return "swept vertex";
    case SimplifyTest::kInterior: return "interior element";
    case SimplifyTest::kSelfIntersection: return "self-intersection";
    default: return "?";
  }
}

double triangleShapeQuality(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = sub(b, a), ac = sub(c, a), bc = sub(c, b);
  const double squaredEdges = dot(ab, ab) + dot(ac, ac) + dot(bc, bc);
  if (!(squaredEdges > 0)) return 0;
  const Vec3 n = cross(ab, ac);
  // 4 sqrt(3) * area, area = |n| / 2.
  return 2.0 * std::sqrt(3.0) * std::sqrt(dot(n, n)) / squaredEdges;
}

TriangleQuality measureTriangleQuality(const SurfaceMesh& mesh) {
  TriangleQuality quality;
  if (mesh.triangles.empty()) return quality;
  double minAngle = 180, sumMin = 0, maxAspect = 0;
  for (const auto& tri : mesh.triangles) {
    const Vec3& p0 = mesh.vertices[static_cast<size_t>(tri[0])];
    const Vec3& p1 = mesh.vertices[static_cast<size_t>(tri[1])];
    const Vec3& p2 = mesh.vertices[static_cast<size_t>(tri[2])];
    const double a = std::sqrt(length2(p1, p2)), b = std::sqrt(length2(p0, p2)), c = std::sqrt(length2(p0, p1));
    const Vec3 n = cross(sub(p1, p0), sub(p2, p0));
    const double area = std::sqrt(dot(n, n)) / 2;
    double smallest = 0;
    double aspect = std::numeric_limits<double>::infinity();
    if (area > 0) {
      // Angle opposite the shortest edge is the smallest.
      const double shortest = std::min({a, b, c});
      const double longest = std::max({a, b, c});
      const double middle = a + b + c - shortest - longest;
      const double cosine = std::clamp((longest * longest + middle * middle - shortest * shortest) /
                                           (2 * longest * middle), -1.0, 1.0);
      smallest = std::acos(cosine) * 180 / std::numbers::pi;
      const double inradius = 2 * area / (a + b + c);
      aspect = longest / (2 * std::sqrt(3.0) * inradius);
    }
    minAngle = std::min(minAngle, smallest);
    sumMin += smallest;
    if (smallest < 10) ++quality.below10Degrees;
    maxAspect = std::max(maxAspect, aspect);
  }
  quality.minAngleDegrees = minAngle;
  quality.meanMinAngleDegrees = sumMin / static_cast<double>(mesh.triangles.size());
  quality.maxAspectRatio = maxAspect;
  return quality;
}

SimplifyResult simplifySurface(SurfaceMesh& surface, const DomainLabels& domain, const SimplifyOptions& options,
                               ProgressSink& progress) {
  const auto start = Clock::now();
  if (!(options.indexCellVoxels > 0) || options.slabCells < 0 || !(options.quadricThreshold >= 0)) {
    throw ConfigError(fmt::format("simplify: invalid options (index cell {} voxels, slab {} cells, quadric "
                                  "threshold {})",
                                  options.indexCellVoxels, options.slabCells, options.quadricThreshold));
  }
  SimplifyResult result;
  SimplifyStats& stats = result.stats;
  stats.inputTriangles = static_cast<int64_t>(surface.triangles.size());
  stats.inputVertices = static_cast<int64_t>(surface.vertices.size());
  for (const auto& labels : surface.triangleLabels) stats.inputInnerTriangles += labels[0] != kVoidLabel;

  // Validate against the caller's numbering, then work on a copy renumbered
  // in Morton order of position: neighbours in space are neighbours in
  // memory, which the tests' many small lookups need.
  std::vector<uint8_t> lockedInput = lockedInputVertices(surface, options);
  for (Vec3& p : surface.vertices) p = options.positions.snapped(p);
  validateSurface(surface, domain, lockedInput);
  if (options.confineToLabels) lockForeignContacts(surface, domain, *options.confineToLabels, lockedInput);
  const SpatialOrder order = spatialOrder(surface, domain);
  std::vector<uint64_t> inputIds = std::move(surface.vertexIds);
  EditableMesh mesh(permuted(surface, order));
  surface = SurfaceMesh{};  // the copy above is all we need
  const int32_t vertexCount = mesh.vertexSlots();
  const auto& spacing = domain.header().spacing;
  Vec3 boxMin{}, boxMax{};
  std::array<double, 3> cellSize{};
  // The index spans the mesh's box (plus a cell), not the whole domain: a
  // facet alone in a window of whole slices would otherwise allocate every
  // slice's cells. Positions outside clamp to the border cells, and clamping
  // keeps overlapping boxes overlapping, so queries stay complete.
  Vec3 meshMin{}, meshMax{};
  for (int a = 0; a < 3; ++a) {
    meshMin[a] = std::numeric_limits<double>::infinity();
    meshMax[a] = -std::numeric_limits<double>::infinity();
  }
  for (int32_t v = 0; v < vertexCount; ++v) {
    const Vec3& p = mesh.position(v);
    for (int a = 0; a < 3; ++a) {
      meshMin[a] = std::min(meshMin[a], p[a]);
      meshMax[a] = std::max(meshMax[a], p[a]);
    }
  }
  for (int a = 0; a < 3; ++a) {
    cellSize[a] = options.indexCellVoxels * spacing[a];
    const double domainLo = domain.coordinate(a, domain.cubeBegin()[a]);
    const double domainHi = domain.coordinate(a, domain.cubeEnd()[a]);
    const double lo = std::min(domainLo, domainHi), hi = std::max(domainLo, domainHi);
    boxMin[a] = vertexCount > 0 ? std::clamp(meshMin[a] - cellSize[a], lo, hi) : lo;
    boxMax[a] = vertexCount > 0 ? std::clamp(meshMax[a] + cellSize[a], boxMin[a], hi) : hi;
  }
  Shared shared{mesh, domain, options, TriangleIndex(boxMin, boxMax, cellSize), {}, {}, {}, {}, {}};
  shared.progress = &progress;
  shared.locked.assign(static_cast<size_t>(vertexCount), 0);
  for (size_t v = 0; v < lockedInput.size(); ++v) {
    if (lockedInput[v]) shared.locked[static_cast<size_t>(order.vertexRank[v])] = 1;
  }
  shared.kind.resize(static_cast<size_t>(vertexCount));
  tbb::parallel_for(tbb::blocked_range<int32_t>(0, vertexCount, 4096), [&](const tbb::blocked_range<int32_t>& r) {
    TopologyScratch scratch;
    for (int32_t v = r.begin(); v < r.end(); ++v) {
      shared.kind[static_cast<size_t>(v)] = static_cast<uint8_t>(
          shared.locked[static_cast<size_t>(v)] ? VertexKind::kFixed : classifyVertex(mesh, v, scratch));
    }
  });
  shared.triangleBox.resize(static_cast<size_t>(mesh.triangleSlots()));
  for (int32_t t = 0; t < mesh.triangleSlots(); ++t) {
    const auto& tri = mesh.triangle(t);
    Vec3 lo, hi;
    boxOf(mesh.position(tri[0]), mesh.position(tri[1]), mesh.position(tri[2]), lo, hi);
    shared.index.insert(t, lo, hi);
    shared.triangleBox[static_cast<size_t>(t)] = floatBox(lo, hi);
  }
  shared.stamp.assign(static_cast<size_t>(vertexCount), 0);
  shared.owner.assign(static_cast<size_t>(vertexCount), 0);
  progress.begin("simplify", stats.inputTriangles);

  EdgeList pending = allEdges(mesh);
  CollisionCounters counters;
  auto runPhase = [&](int slabAxis, int slabCells, int shift, int parity) {
    if (options.checkpoint) options.checkpoint();
    const auto phaseStart = Clock::now();
    shared.slabAxis = slabAxis;
    shared.slabCells = slabCells;
    shared.slabShift = shift;
    int slabs = 1;
    if (slabCells > 0) {
      slabs = shared.slabOfCell(shared.index.cells()[static_cast<size_t>(shared.slabAxis)] - 1) + 1;
    }
    // Owners: active slabs of this parity only.
    tbb::parallel_for(tbb::blocked_range<int32_t>(0, vertexCount, 1 << 14), [&](const tbb::blocked_range<int32_t>& r) {
      for (int32_t v = r.begin(); v < r.end(); ++v) {
        const int slab = shared.slabOfPosition(mesh.position(v));
        shared.owner[static_cast<size_t>(v)] = (slabCells == 0 || slab % 2 == parity) ? slab : -1;
      }
    });
    std::vector<std::vector<QueueEntry>> queues(static_cast<size_t>(slabs));
    EdgeList keep;
    for (const auto& edge : pending) {
      const int32_t a = edge[0], b = edge[1];
      if (!mesh.vertexAlive(a) || !mesh.vertexAlive(b)) continue;
      // Two fixed ends never collapse (placement rule). A block's locked
      // margin holds most of its edges: in the first block pass on 100x100x71,
      // 13.7 M of the 15.8 M collapses tried were refused by the rule.
      if (shared.kindOf(a) == VertexKind::kFixed && shared.kindOf(b) == VertexKind::kFixed) continue;
      const int32_t owner = shared.owner[static_cast<size_t>(a)];
      if (owner < 0 || shared.owner[static_cast<size_t>(b)] != owner) {
        keep.push_back(edge);
        continue;
      }
      queues[static_cast<size_t>(owner)].push_back(
          {static_cast<float>(length2(mesh.position(a), mesh.position(b))), a, b,
           shared.stamp[static_cast<size_t>(a)] + shared.stamp[static_cast<size_t>(b)]});
    }
    EdgeList().swap(pending);  // all queued or kept
    std::vector<std::unique_ptr<Worker>> workers(static_cast<size_t>(slabs));
    std::vector<int> active;
    for (int s = 0; s < slabs; ++s) {
      if (!queues[static_cast<size_t>(s)].empty()) active.push_back(s);
    }
    tbb::parallel_for(0, static_cast<int>(active.size()), [&](int i) {
      const int s = active[static_cast<size_t>(i)];
      workers[static_cast<size_t>(s)] = std::make_unique<Worker>(shared, s);
      workers[static_cast<size_t>(s)]->run(queues[static_cast<size_t>(s)]);
    });
    for (int s : active) {
      Worker& worker = *workers[static_cast<size_t>(s)];
      mergeStats(stats, worker.stats);
      mergeCounters(counters, worker.collision.counters);
      keep.insert(keep.end(), worker.deferred.begin(), worker.deferred.end());
      if (slabCells == 0) stats.serialCollapses += worker.stats.collapsesAccepted;
    }
    std::sort(keep.begin(), keep.end());
    keep.erase(std::unique(keep.begin(), keep.end()), keep.end());
    pending.swap(keep);
    ++stats.phases;
    if (slabCells == 0) stats.serialSeconds += std::chrono::duration<double>(Clock::now() - phaseStart).count();
  };

  // Slabs along the longest axis (in index cells), then across the second
  // longest: an edge deferred at a border of the first axis's slabs lies
  // inside one of the second's, so only edges near both borders are left
  // for the serial pass. Small meshes go serial.
  std::array<int, 3> axes{0, 1, 2};
  std::stable_sort(axes.begin(), axes.end(), [&](int p, int q) {
    return shared.index.cells()[static_cast<size_t>(p)] > shared.index.cells()[static_cast<size_t>(q)];
  });
  // Slab width along an axis: the option's, narrowed on short axes (out-of-
  // core blocks) so that each phase has enough slabs to share evenly among
  // the threads; on a 96-voxel block, slabs of 6 cells left a phase four
  // slabs for two threads. The width depends on the mesh only, never on the
  // thread count, so the result does not either.
  auto slabWidth = [&](int axis) {
    if (options.slabCells <= 0) return 0;
    constexpr int64_t kMinSlabs = 12;
    constexpr int kMinWidth = 3;
    const int64_t narrowed = shared.index.cells()[static_cast<size_t>(axis)] / kMinSlabs;
    return static_cast<int>(
        std::max<int64_t>(std::min<int64_t>(options.slabCells, narrowed), std::min(options.slabCells, kMinWidth)));
  };
  const int width = slabWidth(axes[0]), crossWidth = slabWidth(axes[1]);
  auto sliceable = [&](int axis, int axisWidth) {
    return axisWidth > 0 && shared.index.cells()[static_cast<size_t>(axis)] >= 4 * axisWidth;
  };
  const bool parallel = sliceable(axes[0], width) && options.targetTriangles == 0 &&
                        stats.inputTriangles >= options.parallelMinTriangles;
  const bool crossRound = parallel && options.crossSlabRound && sliceable(axes[1], crossWidth);
  if (parallel) stats.slabCells = width;
  auto runSchedule = [&] {
    if (parallel) {
      for (int round = 0; round < 2; ++round) {
        const int shift = round == 0 ? 0 : width / 2;
        runPhase(axes[0], width, shift, 0);
        runPhase(axes[0], width, shift, 1);
      }
      if (crossRound) {
        runPhase(axes[1], crossWidth, 0, 0);
        runPhase(axes[1], crossWidth, 0, 1);
      }
    }
    runPhase(axes[0], 0, 0, 0);
  };
  runSchedule();
  // Final sweeps: every edge left gets another try (their neighbourhoods
  // changed since they were refused), while that still removes triangles.
  for (int sweep = 0; sweep < options.finalSweeps; ++sweep) {
    if (options.targetTriangles > 0 && mesh.liveTriangles() <= options.targetTriangles) break;
    const int64_t before = stats.collapsesAccepted;
    const auto sweepStart = Clock::now();
    pending = allEdges(mesh);
    runSchedule();
    ++stats.sweeps;
    stats.sweepSeconds += std::chrono::duration<double>(Clock::now() - sweepStart).count();
    stats.sweepCollapses += stats.collapsesAccepted - before;
    if (stats.collapsesAccepted == before) break;
  }
  progress.end();

  surface = compactInInputOrder(mesh, order, inputIds, result.vertexMap);
  stats.collision = counters;
  stats.outputTriangles = static_cast<int64_t>(surface.triangles.size());
  stats.outputVertices = static_cast<int64_t>(surface.vertices.size());
  for (const auto& labels : surface.triangleLabels) stats.outputInnerTriangles += labels[0] != kVoidLabel;
  stats.quality = measureTriangleQuality(surface);
  stats.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

}  // namespace grainmesh
