#pragma once
// A VolumeReader that keeps the label slices it read last, so a sweep that
// comes back to recent slices (the per-facet stage tile by tile: extraction,
// then each batch's window) decodes each slice once. Thread-safe.
#include <cstdint>
#include <list>
#include <mutex>
#include <vector>

#include "grainmesh/io/volume_io.hpp"

namespace grainmesh {

struct SliceCacheStats {
  int64_t hits = 0, misses = 0;
};

class SliceCacheReader final : public VolumeReader {
 public:
  // Keeps at most `capacitySlices` (>= 1) label slices of `inner`, which
  // must outlive the cache; the least recently read goes first.
  SliceCacheReader(VolumeReader& inner, int64_t capacitySlices);
  const VolumeHeader& header() const override { return inner_.header(); }
  std::string source() const override { return inner_.source(); }
  void readLabels(int64_t z, std::span<int32_t> labels) override;
  void readOptical(int64_t z, std::span<float> grey) override { inner_.readOptical(z, grey); }
  SliceCacheStats stats() const;
  int64_t capacitySlices() const { return capacity_; }

 private:
  struct Slice {
    int64_t z;
    std::vector<int32_t> labels;
  };
  VolumeReader& inner_;
  int64_t capacity_;
  std::list<Slice> slices_;  // most recently read first
  mutable std::mutex mutex_;
  SliceCacheStats stats_;
};

}  // namespace grainmesh
