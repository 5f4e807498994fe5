#pragma once
// A dense in-memory volume that is both a VolumeReader and a VolumeWriter:
// for tests, small inputs and stage-to-stage hand-off without files.
#include <vector>

#include "grainmesh/io/volume_io.hpp"

namespace grainmesh {

class MemoryVolume final : public VolumeReader, public VolumeWriter {
 public:
  explicit MemoryVolume(VolumeHeader header);
  // Copies every slice of `reader`.
  static MemoryVolume readAll(VolumeReader& reader);

  const VolumeHeader& header() const override { return header_; }
  VolumeHeader& mutableHeader() { return header_; }
  std::string source() const override { return "memory volume"; }
  void readLabels(int64_t z, std::span<int32_t> labels) override;
  void readOptical(int64_t z, std::span<float> grey) override;
  void writeLabels(int64_t z, std::span<const int32_t> labels) override;
  void writeOptical(int64_t z, std::span<const float> grey) override;
  void commit() override {}

  int32_t& label(int64_t x, int64_t y, int64_t z) { return labels_[index(x, y, z)]; }
  int32_t label(int64_t x, int64_t y, int64_t z) const { return labels_[index(x, y, z)]; }
  float& grey(int64_t x, int64_t y, int64_t z) { return optical_[index(x, y, z)]; }
  std::vector<int32_t>& labels() { return labels_; }
  const std::vector<int32_t>& labels() const { return labels_; }
  std::vector<float>& optical() { return optical_; }

 private:
  size_t index(int64_t x, int64_t y, int64_t z) const {
    return static_cast<size_t>((z * header_.dims.ny + y) * header_.dims.nx + x);
  }
  VolumeHeader header_;
  std::vector<int32_t> labels_;
  std::vector<float> optical_;
};

}  // namespace grainmesh
