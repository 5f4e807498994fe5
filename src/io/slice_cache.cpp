#include "grainmesh/io/slice_cache.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "grainmesh/errors.hpp"

namespace grainmesh {

SliceCacheReader::SliceCacheReader(VolumeReader& inner, int64_t capacitySlices)
    : inner_(inner), capacity_(capacitySlices) {
  if (capacitySlices < 1) throw ConfigError(fmt::format("slice cache: capacity {} slices, need at least 1", capacitySlices));
}

void SliceCacheReader::readLabels(int64_t z, std::span<int32_t> labels) {
  const size_t sliceVoxels = static_cast<size_t>(inner_.header().dims.sliceVoxels());
  if (labels.size() != sliceVoxels) {
    throw ConfigError(fmt::format("{}: slice buffer of {} labels, the slice has {}", source(), labels.size(),
                                  sliceVoxels));
  }
  std::lock_guard lock(mutex_);
  const auto found = std::find_if(slices_.begin(), slices_.end(), [z](const Slice& s) { return s.z == z; });
  if (found != slices_.end()) {
    ++stats_.hits;
    slices_.splice(slices_.begin(), slices_, found);
  } else {
    ++stats_.misses;
    // Reuse the least recently read slice's buffer once full.
    if (static_cast<int64_t>(slices_.size()) >= capacity_) {
      slices_.splice(slices_.begin(), slices_, std::prev(slices_.end()));
    } else {
      slices_.emplace_front();
    }
    Slice& slice = slices_.front();
    slice.z = -1;  // invalid until read: a failed read leaves no wrong slice behind
    slice.labels.resize(sliceVoxels);
    inner_.readLabels(z, slice.labels);
    slice.z = z;
  }
  std::copy(slices_.front().labels.begin(), slices_.front().labels.end(), labels.begin());
}

SliceCacheStats SliceCacheReader::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

}  // namespace grainmesh
