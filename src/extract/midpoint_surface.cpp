// Multi-label marching tetrahedra over cube layers (paper sections 3 and 5).
// Pipeline: read slices in order (serial) -> mesh each cube layer with a
// layer-local vertex table (parallel) -> stitch layers in order (serial).
#include "grainmesh/extract/midpoint_surface.hpp"

#include <fmt/format.h>
#include <sys/mman.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/info.h>
#include <tbb/parallel_pipeline.h>

#include <algorithm>
#include <chrono>
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/tet_domain.hpp"
#include "grainmesh/util/pipeline_items.hpp"

namespace grainmesh {
namespace {

// Reserves room for `count` elements and, for big arrays, asks for
// transparent huge pages before the memory is first touched: page faults on
// 4 KiB pages cost more than meshing on some virtual machines.
template <class T>
void reserveLarge(std::vector<T>& vector, size_t count) {
  if (vector.capacity() >= count) return;
  vector.reserve(count);
  constexpr uintptr_t kHugePage = uintptr_t{2} << 20;
  const size_t bytes = vector.capacity() * sizeof(T);
  if (bytes < 2 * kHugePage) return;
  const auto begin = reinterpret_cast<uintptr_t>(vector.data());
  const uintptr_t alignedBegin = (begin + kHugePage - 1) & ~(kHugePage - 1);
  const uintptr_t alignedEnd = (begin + bytes) & ~(kHugePage - 1);
  if (alignedEnd > alignedBegin) {
    ::madvise(reinterpret_cast<void*>(alignedBegin), alignedEnd - alignedBegin, MADV_HUGEPAGE);  // a hint only
  }
}

// One voxel slice with a one-voxel frame of void around it.
struct PaddedSlice {
  std::vector<int32_t> labels;  // (ny + 2) rows of (nx + 2), row y + 1 holds voxel row y
};

// A case triangle with its corners as indices into the cube's surface points.
struct RuntimeTriangle {
  std::array<uint8_t, 3> points;
  std::array<uint8_t, 2> ranks;
};

// The 39 points of a cube that can carry surface vertices (18 edge
// midpoints, 16 face and 5 tetrahedron centroids). A point on the cube's +x or
// +y side belongs to the neighbour there (its canonical cube), so every point
// of a layer has one slot in a two-row window of per-cube slots: vertices are
// found without hashing.
inline constexpr int kCubePoints = 39;

struct CubePoint {
  uint64_t offset = 0;  // id offset from the cube's base id
  uint8_t dx = 0, dy = 0;  // canonical cube = this cube + (dx, dy)
  uint16_t slot = 0;       // index among the canonical points of a cube
};

struct RuntimeCases {
  std::vector<RuntimeTriangle> triangles;
  // [parity * 5 + tet][pattern] -> [begin, end) into triangles
  std::array<std::array<std::pair<uint32_t, uint32_t>, 256>, 10> ranges{};
  std::array<std::array<CubePoint, kCubePoints>, 2> points{};
  int slotsPerCube = 0;
};

RuntimeCases buildRuntimeCases(const SurfaceVertexLattice& lattice) {
  RuntimeCases cases;
  const uint64_t strideY = lattice.sizeX(), strideZ = lattice.sizeX() * lattice.sizeY();
  std::vector<std::array<int8_t, 3>> canonical;  // over both parities
  for (int parity = 0; parity < 2; ++parity) {
    std::vector<std::array<int8_t, 3>> points;
    for (int tet = 0; tet < 5; ++tet) {
      for (int pattern = 0; pattern < 256; ++pattern) {
        const std::array<int, 4> ranks{pattern & 3, (pattern >> 2) & 3, (pattern >> 4) & 3, (pattern >> 6) & 3};
        const auto begin = static_cast<uint32_t>(cases.triangles.size());
        for (const TetCaseTriangle& triangle : tetCaseTriangles(parity, tet, ranks)) {
          RuntimeTriangle runtime{};
          for (int v = 0; v < 3; ++v) {
            auto found = std::find(points.begin(), points.end(), triangle.corners[v]);
            if (found == points.end()) found = points.insert(points.end(), triangle.corners[v]);
            runtime.points[v] = static_cast<uint8_t>(found - points.begin());
          }
          runtime.ranks = triangle.ranks;
          cases.triangles.push_back(runtime);
        }
        cases.ranges[parity * 5 + tet][pattern] = {begin, static_cast<uint32_t>(cases.triangles.size())};
      }
    }
    if (points.size() != kCubePoints) throw std::logic_error("unexpected number of cube surface points");
    for (size_t k = 0; k < points.size(); ++k) {
      const auto& c = points[k];
      CubePoint& point = cases.points[parity][k];
      point.offset = static_cast<uint64_t>(c[0]) + static_cast<uint64_t>(c[1]) * strideY +
                     static_cast<uint64_t>(c[2]) * strideZ;
      point.dx = c[0] == kLatticeScale ? 1 : 0;
      point.dy = c[1] == kLatticeScale ? 1 : 0;
      const std::array<int8_t, 3> key{static_cast<int8_t>(c[0] - kLatticeScale * point.dx),
                                      static_cast<int8_t>(c[1] - kLatticeScale * point.dy), c[2]};
      auto found = std::find(canonical.begin(), canonical.end(), key);
      if (found == canonical.end()) found = canonical.insert(canonical.end(), key);
      point.slot = static_cast<uint16_t>(found - canonical.begin());
    }
  }
  cases.slotsPerCube = static_cast<int>(canonical.size());
  return cases;
}

// Sorts (key, value) pairs by key with an LSD radix sort on key - min: the
// keys of one layer span under 2^32 values, so this takes three passes.
void radixSortByKey(std::vector<std::pair<uint64_t, int32_t>>& items, std::vector<std::pair<uint64_t, int32_t>>& buffer) {
  if (items.size() < 2) return;
  uint64_t low = items[0].first, high = items[0].first;
  for (const auto& item : items) {
    low = std::min(low, item.first);
    high = std::max(high, item.first);
  }
  const uint64_t range = high - low;
  constexpr int kBits = 11;
  constexpr size_t kBuckets = size_t{1} << kBits;
  buffer.resize(items.size());
  for (int shift = 0; shift < 64 && (range >> shift) != 0; shift += kBits) {
    std::array<size_t, kBuckets> count{};
    for (const auto& item : items) ++count[((item.first - low) >> shift) & (kBuckets - 1)];
    size_t sum = 0;
    for (auto& c : count) {
      const size_t n = c;
      c = sum;
      sum += n;
    }
    for (const auto& item : items) buffer[count[((item.first - low) >> shift) & (kBuckets - 1)]++] = item;
    items.swap(buffer);
  }
}

struct LayerJob {
  int64_t layer = 0;
  std::shared_ptr<const PaddedSlice> lower, upper;  // voxel slices layer-1 and layer
  // Results, vertices sorted by id; the first `owned` lie below the layer's
  // top plane (the rest are shared with the next layer), all of them for the
  // last layer of the range.
  std::vector<uint64_t> ids;
  size_t owned = 0;
  std::vector<std::array<int32_t, 3>> triangles;  // layer-local (sorted) indices
  std::vector<std::array<int32_t, 2>> labels;
  ExtractStats stats;
};

// Vertex slots of the canonical points of two cube rows (row & 1); a slot
// is valid when its stamp matches its row's current stamp, so rows are
// recycled without clearing.
struct VertexSlot {
  uint32_t stamp = 0;
  int32_t index = 0;
};

struct Scratch {
  std::array<std::vector<VertexSlot>, 2> rows;
  std::array<uint32_t, 2> rowStamp{};
  uint32_t nextStamp = 0;
  std::vector<uint64_t> ids;  // insertion order
  std::vector<std::pair<uint64_t, int32_t>> order, sortBuffer;
  std::vector<int32_t> newIndex;
  size_t expectedVertices = 0;
  size_t expectedTriangles = 0;
};

class LayerMesher {
 public:
  LayerMesher(const VolumeHeader& header, const ExtractOptions& options)
      : dims_(header.dims), lattice_(header), cases_(buildRuntimeCases(lattice_)), layerEnd_(options.layerEnd) {
    rect_ = options.cubeRect.value_or(std::array<int64_t, 4>{-1, -1, dims_.nx, dims_.ny});
  }

  void mesh(LayerJob& job, Scratch& scratch) const {
    const int64_t nx = dims_.nx, ny = dims_.ny;
    const int64_t rowStride = nx + 2;
    const int64_t cz = job.layer - 1;  // z of the cubes' min corner
    const int32_t* lower = job.lower->labels.data();
    const int32_t* upper = job.upper->labels.data();
    const size_t rowSlots = static_cast<size_t>(nx + 2) * static_cast<size_t>(cases_.slotsPerCube);
    for (int r = 0; r < 2; ++r) {
      if (scratch.rows[r].size() != rowSlots) scratch.rows[r].assign(rowSlots, VertexSlot{});
    }
    // Stamps only grow within a layer; restart them (and forget every slot)
    // between layers before they could wrap.
    if (scratch.nextStamp > std::numeric_limits<uint32_t>::max() - static_cast<uint32_t>(ny + 4)) {
      for (auto& row : scratch.rows) std::fill(row.begin(), row.end(), VertexSlot{});
      scratch.nextStamp = 0;
    }
    auto freshStamp = [&scratch] { return ++scratch.nextStamp; };
    const int64_t xBegin = rect_[0], yBegin = rect_[1], xEnd = rect_[2], yEnd = rect_[3];
    scratch.rowStamp[yBegin & 1] = freshStamp();  // canonical row yBegin
    scratch.ids.reserve(scratch.expectedVertices + scratch.expectedVertices / 8);
    scratch.ids.clear();
    // Sized from earlier layers so the buffers rarely grow.
    reserveLarge(job.triangles, scratch.expectedTriangles + scratch.expectedTriangles / 8);
    reserveLarge(job.labels, scratch.expectedTriangles + scratch.expectedTriangles / 8);
    job.stats.layers = 1;
    job.stats.cubes = (xEnd - xBegin) * (yEnd - yBegin);
    const auto& tetsEven = cubeTetrahedra(0);
    const auto& tetsOdd = cubeTetrahedra(1);
    for (int64_t cy = yBegin; cy < yEnd; ++cy) {
      const int32_t* r00 = lower + (cy + 1) * rowStride;  // (y, z) = (cy, cz)
      const int32_t* r01 = r00 + rowStride;               // (cy + 1, cz)
      const int32_t* r10 = upper + (cy + 1) * rowStride;  // (cy, cz + 1)
      const int32_t* r11 = r10 + rowStride;
      scratch.rowStamp[(cy + 1) & 1] = freshStamp();  // canonical row cy + 1 starts empty
      VertexSlot* const slotRows[2] = {scratch.rows[0].data(), scratch.rows[1].data()};
      uint64_t base = lattice_.id({kLatticeScale * xBegin, kLatticeScale * cy, kLatticeScale * cz});
      for (int64_t cx = xBegin; cx < xEnd; ++cx, base += kLatticeScale) {
        const int64_t i = cx + 1;
        const std::array<int32_t, 8> corner{r00[i], r00[i + 1], r01[i], r01[i + 1],
                                            r10[i], r10[i + 1], r11[i], r11[i + 1]};
        const int32_t first = corner[0];
        if (first == corner[1] && first == corner[2] && first == corner[3] && first == corner[4] &&
            first == corner[5] && first == corner[6] && first == corner[7]) {
          continue;
        }
        ++job.stats.mixedCubes;
        const int parity = cubeParity(cx, cy, cz);
        const auto& tets = parity ? tetsOdd : tetsEven;
        const auto& points = cases_.points[parity];
        const int slotsPerCube = cases_.slotsPerCube;
        auto vertex = [&](uint8_t point) {
          const CubePoint& p = points[point];
          const auto row = static_cast<size_t>((cy + p.dy) & 1);
          VertexSlot& slot = slotRows[row][static_cast<size_t>((cx + 1 + p.dx) * slotsPerCube + p.slot)];
          if (slot.stamp != scratch.rowStamp[row]) {
            slot.stamp = scratch.rowStamp[row];
            slot.index = static_cast<int32_t>(scratch.ids.size());
            scratch.ids.push_back(base + p.offset);
          }
          return slot.index;
        };
        for (int t = 0; t < 5; ++t) {
          const std::array<int32_t, 4> label{corner[tets[t][0]], corner[tets[t][1]], corner[tets[t][2]],
                                             corner[tets[t][3]]};
          if (label[0] == label[1] && label[0] == label[2] && label[0] == label[3]) {
            ++job.stats.tetrahedra[1];
            continue;
          }
          // Distinct labels ascending, and each corner's rank among them.
          std::array<int32_t, 4> sorted = label;
          std::sort(sorted.begin(), sorted.end());
          std::array<int32_t, 4> distinct{sorted[0], 0, 0, 0};
          int count = 1;
          for (int k = 1; k < 4; ++k)
            if (sorted[k] != sorted[k - 1]) distinct[count++] = sorted[k];
          int pattern = 0;
          for (int c = 0; c < 4; ++c) {
            int rank = 0;
            for (int k = 1; k < count; ++k) rank += label[c] > distinct[k - 1] ? 1 : 0;
            pattern |= rank << (2 * c);
          }
          ++job.stats.tetrahedra[count];
          const auto [begin, end] = cases_.ranges[parity * 5 + t][pattern];
          for (uint32_t k = begin; k < end; ++k) {
            const RuntimeTriangle& triangle = cases_.triangles[k];
            job.triangles.push_back({vertex(triangle.points[0]), vertex(triangle.points[1]), vertex(triangle.points[2])});
            job.labels.push_back({distinct[triangle.ranks[0]], distinct[triangle.ranks[1]]});
          }
        }
      }
    }
    // Interior tetrahedra of the uniform cubes.
    job.stats.tetrahedra[1] += 5 * (job.stats.cubes - job.stats.mixedCubes);
    scratch.expectedVertices = std::max(scratch.expectedVertices, scratch.ids.size());
    scratch.expectedTriangles = std::max(scratch.expectedTriangles, job.triangles.size());
    sortVertices(job, scratch);
  }

 private:
  // Orders the layer's vertices by id and renumbers its triangles to match.
  void sortVertices(LayerJob& job, Scratch& scratch) const {
    const size_t n = scratch.ids.size();
    scratch.order.resize(n);
    for (size_t i = 0; i < n; ++i) scratch.order[i] = {scratch.ids[i], static_cast<int32_t>(i)};
    radixSortByKey(scratch.order, scratch.sortBuffer);
    scratch.newIndex.resize(n);
    job.ids.resize(n);
    for (size_t s = 0; s < n; ++s) {
      job.ids[s] = scratch.order[s].first;
      scratch.newIndex[static_cast<size_t>(scratch.order[s].second)] = static_cast<int32_t>(s);
    }
    for (auto& triangle : job.triangles)
      for (auto& v : triangle) v = scratch.newIndex[static_cast<size_t>(v)];
    const bool lastLayer = job.layer + 1 == layerEnd_;
    const uint64_t topPlane = lattice_.id({-kLatticeScale, -kLatticeScale, kLatticeScale * job.layer});
    job.owned = lastLayer ? n : static_cast<size_t>(std::lower_bound(job.ids.begin(), job.ids.end(), topPlane) -
                                                    job.ids.begin());
    for (size_t s = 0; s < job.owned; ++s) {
      const LatticePoint point = lattice_.point(job.ids[s]);
      switch (surfaceVertexKind(point)) {
        case SurfaceVertexKind::kEdgeMidpoint: ++job.stats.edgeVertices; break;
        case SurfaceVertexKind::kFaceCentroid: ++job.stats.faceVertices; break;
        case SurfaceVertexKind::kTetCentroid: ++job.stats.tetVertices; break;
      }
    }
    job.stats.triangles = static_cast<int64_t>(job.triangles.size());
  }

  Dims dims_;
  SurfaceVertexLattice lattice_;
  RuntimeCases cases_;
  int64_t layerEnd_;
  std::array<int64_t, 4> rect_{};  // cube min corners [x0, x1) x [y0, y1)
};

void addStats(ExtractStats& total, const ExtractStats& layer) {
  total.layers += layer.layers;
  total.cubes += layer.cubes;
  total.mixedCubes += layer.mixedCubes;
  for (size_t k = 0; k < total.tetrahedra.size(); ++k) total.tetrahedra[k] += layer.tetrahedra[k];
  total.edgeVertices += layer.edgeVertices;
  total.faceVertices += layer.faceVertices;
  total.tetVertices += layer.tetVertices;
  total.triangles += layer.triangles;
}

// Finished layer jobs keep their buffers' capacity for the next layers, so
// meshing touches no fresh memory after the first few layers. The jobs are
// owned by `all_`, so the pipeline passes raw pointers (util/pipeline_items.hpp).
class JobPool {
 public:
  LayerJob* take() {
    std::lock_guard lock(mutex_);
    if (free_.empty()) return all_.make();
    LayerJob* job = free_.back();
    free_.pop_back();
    return job;
  }
  void give(LayerJob* job) {
    job->ids.clear();
    job->triangles.clear();
    job->labels.clear();
    job->stats = ExtractStats{};
    job->lower.reset();
    job->upper.reset();
    std::lock_guard lock(mutex_);
    free_.push_back(job);
  }

 private:
  std::mutex mutex_;
  PipelineItems<LayerJob> all_;
  std::vector<LayerJob*> free_;
};

// Grows `vector` to hold `needed` elements, reserving `estimate` (virtual
// memory only until touched) so it rarely reallocates.
template <class T>
void ensureCapacity(std::vector<T>& vector, size_t needed, size_t estimate) {
  if (vector.capacity() >= needed) return;
  std::vector<T> grown;
  reserveLarge(grown, std::max({needed, estimate, vector.capacity() + vector.capacity() / 2}));
  grown.insert(grown.end(), vector.begin(), vector.end());
  vector.swap(grown);
}

// Joins layers in order, appending straight into the mesh: a layer's
// top-plane vertices are owned by the next layer, which generates the same
// ids on its bottom plane. Vertex positions follow from the ids at the end.
class LayerStitcher {
 public:
  LayerStitcher(SurfaceMesh& mesh, JobPool& pool, int64_t layers) : mesh_(mesh), pool_(pool), layers_(layers) {}

  void add(LayerJob* job) {
    if (pending_) {
      flush(*pending_, job);
      pool_.give(pending_);
    }
    pending_ = job;
  }
  void finish(const SurfaceVertexLattice& lattice) {
    if (pending_) {
      flush(*pending_, nullptr);
      pool_.give(pending_);
      pending_ = nullptr;
    }
    const size_t vertexCount = mesh_.vertexIds.size();
    reserveLarge(mesh_.vertices, vertexCount);
    mesh_.vertices.resize(vertexCount);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, vertexCount, 1 << 14), [&](const tbb::blocked_range<size_t>& range) {
      for (size_t v = range.begin(); v != range.end(); ++v) mesh_.vertices[v] = lattice.world(mesh_.vertexIds[v]);
    });
  }
  const ExtractStats& stats() const { return stats_; }

 private:
  void flush(const LayerJob& job, const LayerJob* next) {
    const size_t base = mesh_.vertexIds.size();
    const size_t nextBase = base + job.owned;
    if (nextBase > static_cast<size_t>(std::numeric_limits<int32_t>::max())) {
      throw ResourceError(fmt::format("midpoint surface has over {} vertices, more than 32-bit indices allow", nextBase));
    }
    shared_.resize(job.ids.size() - job.owned);
    if (!shared_.empty() && !next) throw std::logic_error("top-plane vertices without a next layer");
    for (size_t s = job.owned; s < job.ids.size(); ++s) {
      const uint64_t id = job.ids[s];
      const auto end = next->ids.begin() + static_cast<std::ptrdiff_t>(next->owned);
      const auto found = std::lower_bound(next->ids.begin(), end, id);
      if (found == end || *found != id) {
        throw std::logic_error(fmt::format("layer {} vertex {} missing from layer {}", job.layer, id, job.layer + 1));
      }
      shared_[s - job.owned] = static_cast<int32_t>(nextBase + static_cast<size_t>(found - next->ids.begin()));
    }
    // Extrapolate from the largest layer so far for the reservations.
    ++flushed_;
    maxTriangles_ = std::max(maxTriangles_, job.triangles.size());
    maxVertices_ = std::max(maxVertices_, job.owned);
    const auto remaining = static_cast<size_t>(std::max<int64_t>(0, layers_ - flushed_));
    const size_t triangles = mesh_.triangles.size() + job.triangles.size();
    ensureCapacity(mesh_.triangles, triangles, triangles + remaining * maxTriangles_ * 5 / 4);
    ensureCapacity(mesh_.triangleLabels, triangles, triangles + remaining * maxTriangles_ * 5 / 4);
    ensureCapacity(mesh_.vertexIds, nextBase, nextBase + remaining * maxVertices_ * 5 / 4);
    mesh_.vertexIds.insert(mesh_.vertexIds.end(), job.ids.begin(), job.ids.begin() + static_cast<std::ptrdiff_t>(job.owned));
    const auto owned = static_cast<int32_t>(job.owned);
    for (const auto& triangle : job.triangles) {
      std::array<int32_t, 3> global{};
      for (int k = 0; k < 3; ++k) {
        const int32_t v = triangle[k];
        global[k] = v < owned ? static_cast<int32_t>(base) + v : shared_[static_cast<size_t>(v - owned)];
      }
      mesh_.triangles.push_back(global);
    }
    mesh_.triangleLabels.insert(mesh_.triangleLabels.end(), job.labels.begin(), job.labels.end());
    addStats(stats_, job.stats);
  }

  SurfaceMesh& mesh_;
  JobPool& pool_;
  int64_t layers_;
  int64_t flushed_ = 0;
  size_t maxTriangles_ = 0, maxVertices_ = 0;
  LayerJob* pending_ = nullptr;
  std::vector<int32_t> shared_;
  ExtractStats stats_;
};

std::shared_ptr<const PaddedSlice> readPaddedSlice(VolumeReader& volume, int64_t z,
                                                   const std::shared_ptr<const PaddedSlice>& voidSlice,
                                                   std::vector<int32_t>& buffer) {
  const Dims& dims = volume.header().dims;
  if (z < 0 || z >= dims.nz) return voidSlice;
  auto slice = std::make_shared<PaddedSlice>(*voidSlice);
  buffer.resize(static_cast<size_t>(dims.sliceVoxels()));
  volume.readLabels(z, buffer);
  const int64_t rowStride = dims.nx + 2;
  for (int64_t y = 0; y < dims.ny; ++y) {
    const int32_t* row = buffer.data() + y * dims.nx;
    for (int64_t x = 0; x < dims.nx; ++x) {
      if (row[x] < kVoidLabel) {
        throw InputError(fmt::format(
            "{}: label {} at voxel ({}, {}, {}); extraction needs a fully segmented volume (labels >= -1){}",
            volume.source(), row[x], x, y, z, row[x] == kUnknownLabel ? ", interpolate unknown slices first" : ""));
      }
    }
    std::copy(row, row + dims.nx, slice->labels.begin() + (y + 1) * rowStride + 1);
  }
  return slice;
}

}  // namespace

ExtractResult extractMidpointSurface(VolumeReader& volume, const ExtractOptions& options, ProgressSink& progress) {
  const auto start = std::chrono::steady_clock::now();
  const VolumeHeader& header = volume.header();
  const Dims& dims = header.dims;
  ExtractOptions resolved = options;
  const int64_t layerCount = dims.nz + 1;
  if (resolved.layerEnd < 0) resolved.layerEnd = layerCount;
  if (const auto& rect = resolved.cubeRect) {
    const auto [x0, y0, x1, y1] = *rect;
    if (x0 < -1 || y0 < -1 || x1 > dims.nx || y1 > dims.ny || x0 >= x1 || y0 >= y1) {
      throw ConfigError(fmt::format("cube rect [{}, {}) x [{}, {}) outside [-1, {}) x [-1, {}) for {}", x0, x1, y0, y1,
                                    dims.nx, dims.ny, volume.source()));
    }
  }
  if (resolved.layerBegin < 0 || resolved.layerBegin > resolved.layerEnd || resolved.layerEnd > layerCount) {
    throw ConfigError(fmt::format("layer range [{}, {}) outside [0, {}] for {} (nz = {})", options.layerBegin,
                                  options.layerEnd, layerCount, volume.source(), dims.nz));
  }
  const LayerMesher mesher(header, resolved);
  auto voidSlice = std::make_shared<PaddedSlice>();
  voidSlice->labels.assign(static_cast<size_t>((dims.nx + 2) * (dims.ny + 2)), kVoidLabel);
  std::shared_ptr<const PaddedSlice> constVoid = voidSlice;

  const int tokens =
      resolved.inFlightLayers > 0 ? resolved.inFlightLayers : 2 * std::max(1, tbb::info::default_concurrency());
  tbb::enumerable_thread_specific<Scratch> scratch;
  ExtractResult result;
  JobPool pool;
  LayerStitcher stitcher(result.mesh, pool, resolved.layerEnd - resolved.layerBegin);
  std::vector<int32_t> readBuffer;
  int64_t nextLayer = resolved.layerBegin;
  std::shared_ptr<const PaddedSlice> previous;
  progress.begin("extract midpoint surface", resolved.layerEnd - resolved.layerBegin);
  int64_t done = 0;

  tbb::parallel_pipeline(
      static_cast<size_t>(tokens),
      tbb::make_filter<void, LayerJob*>(
          tbb::filter_mode::serial_in_order,
          [&](tbb::flow_control& control) -> LayerJob* {
            if (nextLayer >= resolved.layerEnd) {
              control.stop();
              return nullptr;
            }
            LayerJob* job = pool.take();
            job->layer = nextLayer;
            job->lower = previous ? previous : readPaddedSlice(volume, nextLayer - 1, constVoid, readBuffer);
            job->upper = readPaddedSlice(volume, nextLayer, constVoid, readBuffer);
            previous = job->upper;
            ++nextLayer;
            return job;
          }) &
          tbb::make_filter<LayerJob*, LayerJob*>(
              tbb::filter_mode::parallel,
              [&](LayerJob* job) {
                mesher.mesh(*job, scratch.local());
                job->lower.reset();
                job->upper.reset();
                return job;
              }) &
          tbb::make_filter<LayerJob*, void>(tbb::filter_mode::serial_in_order,
                                                            [&](LayerJob* job) {
                                                              stitcher.add(job);
                                                              progress.update(++done);
                                                            }));
  stitcher.finish(SurfaceVertexLattice(header, options.positions));
  progress.end();
  result.stats = stitcher.stats();
  result.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace grainmesh
