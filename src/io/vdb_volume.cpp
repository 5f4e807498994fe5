#include "io/vdb_volume.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "grainmesh/errors.hpp"
#include "grainmesh/volume/label_volume.hpp"
#include "io/validate.hpp"

namespace grainmesh {
namespace {

class VdbVolumeReader final : public VolumeReader {
 public:
  VdbVolumeReader(const std::filesystem::path& path, bool readOptical)
      : source_(path.string()), volume_(LabelVolume::loadVdb(path)), header_(volume_.header()) {
    if (!readOptical) header_.hasOptical = false;
  }
  const VolumeHeader& header() const override { return header_; }
  std::string source() const override { return source_; }
  void readLabels(int64_t z, std::span<int32_t> labels) override {
    volume_.labelSlice(z, labels);
    detail::validateLabelSlice(source_, header_, z, labels);
  }
  void readOptical(int64_t z, std::span<float> grey) override {
    if (!header_.hasOptical) throw Error(source_ + ": no optical grid to read");
    volume_.opticalSlice(z, grey);
    detail::validateGreySlice(source_, z, grey, header_.dims.nx);
  }

 private:
  std::string source_;
  LabelVolume volume_;
  VolumeHeader header_;
};

// Collects slices into a sparse LabelVolume and saves it on commit.
class VdbVolumeWriter final : public VolumeWriter {
 public:
  VdbVolumeWriter(const std::filesystem::path& path, const VolumeHeader& header)
      : path_(path), volume_(header), labelsWritten_(header.dims.nz, false),
        opticalWritten_(header.hasOptical ? header.dims.nz : 0, false) {}
  void writeLabels(int64_t z, std::span<const int32_t> labels) override {
    volume_.setLabelSlice(z, labels);
    labelsWritten_.at(z) = true;
    if (++slicesSincePrune_ >= 8) {
      volume_.prune();
      slicesSincePrune_ = 0;
    }
  }
  void writeOptical(int64_t z, std::span<const float> grey) override {
    volume_.setOpticalSlice(z, grey);
    opticalWritten_.at(z) = true;
  }
  void commit() override {
    for (const auto* written : {&labelsWritten_, &opticalWritten_}) {
      auto missing = std::find(written->begin(), written->end(), false);
      if (missing != written->end()) {
        throw Error(fmt::format("{}: slice {} was never written", path_.string(), missing - written->begin()));
      }
    }
    volume_.prune();
    volume_.saveVdb(path_);
  }

 private:
  std::filesystem::path path_;
  LabelVolume volume_;
  std::vector<bool> labelsWritten_, opticalWritten_;
  int slicesSincePrune_ = 0;
};

}  // namespace

std::unique_ptr<VolumeReader> openVdbVolumeReader(const std::filesystem::path& path,
                                                  const VolumeReadOptions& options) {
  return std::make_unique<VdbVolumeReader>(path, options.readOptical);
}

std::unique_ptr<VolumeWriter> openVdbVolumeWriter(const std::filesystem::path& path,
                                                  const VolumeHeader& header, const VolumeWriteOptions&) {
  return std::make_unique<VdbVolumeWriter>(path, header);
}

}  // namespace grainmesh
