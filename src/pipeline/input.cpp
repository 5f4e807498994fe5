#include "grainmesh/pipeline/input.hpp"

#include <algorithm>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

class BackgroundAsVoid final : public VolumeReader {
 public:
  BackgroundAsVoid(std::unique_ptr<VolumeReader> inner, int32_t background)
      : inner_(std::move(inner)), background_(background) {}
  const VolumeHeader& header() const override { return inner_->header(); }
  std::string source() const override { return inner_->source(); }
  void readLabels(int64_t z, std::span<int32_t> labels) override {
    inner_->readLabels(z, labels);
    std::replace(labels.begin(), labels.end(), background_, kVoidLabel);
  }
  void readOptical(int64_t z, std::span<float> grey) override { inner_->readOptical(z, grey); }

 private:
  std::unique_ptr<VolumeReader> inner_;
  int32_t background_;
};

VolumeFormat parseFormat(const std::string& name) {
  if (name == "hdf5") return VolumeFormat::kHdf5;
  if (name == "dream3d") return VolumeFormat::kDream3d;
  if (name == "vdb") return VolumeFormat::kVdb;
  if (name == "tiff") return VolumeFormat::kTiffStack;
  return VolumeFormat::kAuto;
}

}  // namespace

std::unique_ptr<VolumeReader> mapBackgroundToVoid(std::unique_ptr<VolumeReader> inner, int32_t backgroundLabel) {
  return std::make_unique<BackgroundAsVoid>(std::move(inner), backgroundLabel);
}

std::unique_ptr<VolumeReader> openInput(const Config& config) {
  const std::string path = config.getString("input.path");
  if (path.empty()) {
    throw ConfigError("no input: set input.path in the configuration (" + config.origin("input.path") +
                      ") or pass the input file on the command line");
  }
  VolumeReadOptions options;
  options.format = parseFormat(config.getString("input.format"));
  options.labelsDataset = config.getString("input.labels_dataset");
  options.opticalDataset = config.getString("input.optical_dataset");
  options.dream3dFeatureIds = config.getString("input.dream3d_feature_ids");
  options.readOptical = config.getBool("input.read_optical");
  std::unique_ptr<VolumeReader> reader = openVolumeReader(path, options);
  const int64_t background = config.getInt("input.background_label");
  if (background >= 0) reader = mapBackgroundToVoid(std::move(reader), static_cast<int32_t>(background));
  return reader;
}

}  // namespace grainmesh
