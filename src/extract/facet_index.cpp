#include "grainmesh/extract/facet_index.hpp"

#include <fmt/format.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <unordered_map>

#include "grainmesh/errors.hpp"

namespace grainmesh {

namespace {

uint64_t pairKey(int32_t label0, int32_t label1) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(label0)) << 32) | static_cast<uint32_t>(label1);
}

using EntryMap = std::unordered_map<uint64_t, FacetIndexEntry>;

void addCube(EntryMap& map, int32_t label0, int32_t label1, int64_t x, int64_t y, int64_t z) {
  auto [it, inserted] = map.try_emplace(pairKey(label0, label1));
  FacetIndexEntry& entry = it->second;
  if (inserted) {
    entry.labels = {label0, label1};
    entry.cubeMin = {x, y, z};
    entry.cubeMax = {x, y, z};
  } else {
    entry.cubeMin = {std::min(entry.cubeMin[0], x), std::min(entry.cubeMin[1], y), std::min(entry.cubeMin[2], z)};
    entry.cubeMax = {std::max(entry.cubeMax[0], x), std::max(entry.cubeMax[1], y), std::max(entry.cubeMax[2], z)};
  }
  ++entry.cubes;
}

void mergeInto(EntryMap& total, const EntryMap& part) {
  for (const auto& [key, entry] : part) {
    auto [it, inserted] = total.try_emplace(key, entry);
    if (inserted) continue;
    FacetIndexEntry& sum = it->second;
    for (int axis = 0; axis < 3; ++axis) {
      sum.cubeMin[axis] = std::min(sum.cubeMin[axis], entry.cubeMin[axis]);
      sum.cubeMax[axis] = std::max(sum.cubeMax[axis], entry.cubeMax[axis]);
    }
    sum.cubes += entry.cubes;
  }
}

}  // namespace

int64_t FacetIndex::find(int32_t label0, int32_t label1) const {
  const auto it = std::lower_bound(entries.begin(), entries.end(), std::array<int32_t, 2>{label0, label1},
                                   [](const FacetIndexEntry& entry, const std::array<int32_t, 2>& labels) {
                                     return entry.labels < labels;
                                   });
  if (it == entries.end() || it->labels != std::array<int32_t, 2>{label0, label1}) return -1;
  return it - entries.begin();
}

FacetIndex buildFacetIndex(VolumeReader& volume, const FacetIndexOptions& options, ProgressSink& progress) {
  const auto start = std::chrono::steady_clock::now();
  const Dims dims = volume.header().dims;
  if (options.slicesPerRead < 1) throw ConfigError("facet index: slicesPerRead must be >= 1");
  // Padded slices (void ring), x fastest: (nx + 2) * (ny + 2) each.
  const int64_t px = dims.nx + 2, py = dims.ny + 2;
  const size_t paddedSlice = static_cast<size_t>(px * py);
  std::vector<int32_t> raw(static_cast<size_t>(dims.sliceVoxels()));
  auto readPadded = [&](int64_t z, int32_t* padded) {
    std::fill(padded, padded + paddedSlice, kVoidLabel);
    if (z < 0 || z >= dims.nz) return;
    volume.readLabels(z, raw);
    for (int64_t y = 0; y < dims.ny; ++y) {
      for (int64_t x = 0; x < dims.nx; ++x) {
        const int32_t label = raw[static_cast<size_t>(y * dims.nx + x)];
        if (label < kVoidLabel) {
          throw InputError(fmt::format("{}: slice {} has label {} at voxel ({}, {}); the facet index needs a fully "
                                       "segmented volume (labels >= -1): interpolate it first",
                                       volume.source(), z, label, x, y));
        }
        padded[static_cast<size_t>((y + 1) * px + x + 1)] = label;
      }
    }
  };

  tbb::enumerable_thread_specific<EntryMap> partMaps;
  tbb::enumerable_thread_specific<int64_t> partMixed(0);
  const int64_t batch = options.slicesPerRead;
  // Slices z0-1 .. z0+batch-1 in memory: the cubes of layers z0 .. z0+batch-1.
  std::vector<int32_t> slices(static_cast<size_t>(batch + 1) * paddedSlice);
  progress.begin("facet index", dims.nz + 1);
  for (int64_t z0 = 0; z0 <= dims.nz; z0 += batch) {
    const int64_t layers = std::min(batch, dims.nz + 1 - z0);
    for (int64_t i = 0; i <= layers; ++i) readPadded(z0 - 1 + i, slices.data() + static_cast<size_t>(i) * paddedSlice);
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, layers * (py - 1)), [&](const tbb::blocked_range<int64_t>& range) {
      EntryMap& map = partMaps.local();
      int64_t& mixed = partMixed.local();
      for (int64_t row = range.begin(); row != range.end(); ++row) {
        const int64_t layer = row / (py - 1), cy = row % (py - 1);
        const int32_t* lower = slices.data() + static_cast<size_t>(layer) * paddedSlice;
        const int32_t* upper = lower + paddedSlice;
        for (int64_t cx = 0; cx + 1 < px; ++cx) {
          const size_t o = static_cast<size_t>(cy * px + cx);
          std::array<int32_t, 8> corners = {lower[o], lower[o + 1], lower[o + px], lower[o + px + 1],
                                            upper[o], upper[o + 1], upper[o + px], upper[o + px + 1]};
          const int32_t first = corners[0];
          bool uniform = true;
          for (int c = 1; c < 8; ++c) uniform &= corners[c] == first;
          if (uniform) continue;
          ++mixed;
          std::sort(corners.begin(), corners.end());
          const auto end = std::unique(corners.begin(), corners.end());
          for (auto a = corners.begin(); a != end; ++a) {
            for (auto b = a + 1; b != end; ++b) addCube(map, *a, *b, cx - 1, cy - 1, z0 + layer - 1);
          }
        }
      }
    });
    progress.update(z0 + layers);
  }
  progress.end();

  EntryMap total;
  FacetIndex index;
  for (const EntryMap& part : partMaps) mergeInto(total, part);
  for (int64_t mixed : partMixed) index.mixedCubes += mixed;
  index.entries.reserve(total.size());
  for (auto& [key, entry] : total) index.entries.push_back(entry);
  std::sort(index.entries.begin(), index.entries.end(),
            [](const FacetIndexEntry& p, const FacetIndexEntry& q) { return p.labels < q.labels; });
  index.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return index;
}

}  // namespace grainmesh
