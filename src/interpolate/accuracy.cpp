#include "grainmesh/interpolate/accuracy.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

class SparseView final : public VolumeReader {
 public:
  SparseView(VolumeReader& full, std::vector<int32_t> knownSlices) : full_(full), header_(full.header()) {
    std::sort(knownSlices.begin(), knownSlices.end());
    knownSlices.erase(std::unique(knownSlices.begin(), knownSlices.end()), knownSlices.end());
    for (int32_t z : knownSlices) {
      if (z < 0 || z >= header_.dims.nz) {
        throw InputError(fmt::format("{}: kept slice {} is outside the volume (0..{})", full.source(), z,
                                     header_.dims.nz - 1));
      }
    }
    header_.knownSlices = std::move(knownSlices);
  }
  const VolumeHeader& header() const override { return header_; }
  std::string source() const override { return full_.source() + " (sparse view)"; }
  void readLabels(int64_t z, std::span<int32_t> labels) override {
    if (header_.isKnown(z)) {
      full_.readLabels(z, labels);
    } else {
      std::fill(labels.begin(), labels.end(), kUnknownLabel);
    }
  }
  void readOptical(int64_t z, std::span<float> grey) override { full_.readOptical(z, grey); }

 private:
  VolumeReader& full_;
  VolumeHeader header_;
};

struct RegionCounts {
  int64_t truth = 0, result = 0, both = 0;
};

}  // namespace

std::unique_ptr<VolumeReader> sparseView(VolumeReader& full, std::vector<int32_t> knownSlices) {
  return std::make_unique<SparseView>(full, std::move(knownSlices));
}

AccuracyScore scoreInterpolation(VolumeReader& result, VolumeReader& truth, const std::vector<int32_t>& knownSlices,
                                 const ScoreOptions& options) {
  const Dims dims = result.header().dims;
  if (!(dims == truth.header().dims)) {
    const Dims t = truth.header().dims;
    throw InputError(fmt::format("{} is {}x{}x{} but the ground truth {} is {}x{}x{}", result.source(), dims.nx,
                                 dims.ny, dims.nz, truth.source(), t.nx, t.ny, t.nz));
  }
  std::vector<int32_t> sorted = knownSlices;
  std::sort(sorted.begin(), sorted.end());
  const int64_t n = dims.sliceVoxels();
  std::vector<uint8_t> counted(static_cast<size_t>(n));
  for (int64_t y = 0; y < dims.ny; ++y) {
    for (int64_t x = 0; x < dims.nx; ++x) {
      const double r = std::hypot(double(x) - double(dims.nx - 1) / 2, double(y) - double(dims.ny - 1) / 2);
      counted[y * dims.nx + x] = r >= options.minRadius && r < options.maxRadius;
    }
  }
  const int64_t countedPerSlice = std::count(counted.begin(), counted.end(), uint8_t{1});
  std::vector<int32_t> a(n), b(n);
  std::unordered_map<int32_t, RegionCounts> regions;
  AccuracyScore score;
  for (int64_t z = 0; z < dims.nz; ++z) {
    if (std::binary_search(sorted.begin(), sorted.end(), static_cast<int32_t>(z))) continue;
    result.readLabels(z, a);
    truth.readLabels(z, b);
    ++score.scoredSlices;
    for (int64_t i = 0; i < n; ++i) {
      if (!counted[i]) continue;
      ++regions[b[i]].truth;
      ++regions[a[i]].result;
      if (a[i] == b[i]) {
        ++score.correctVoxels;
        ++regions[a[i]].both;
      }
    }
    score.scoredVoxels += countedPerSlice;
  }
  score.voxelAccuracy = score.scoredVoxels ? double(score.correctVoxels) / double(score.scoredVoxels) : 1.0;
  double diceSum = 0;
  for (const auto& [label, counts] : regions) {
    diceSum += 2.0 * double(counts.both) / double(counts.truth + counts.result);
  }
  score.regions = static_cast<int64_t>(regions.size());
  score.meanDice = regions.empty() ? 1.0 : diceSum / double(regions.size());
  return score;
}

}  // namespace grainmesh
