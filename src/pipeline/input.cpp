#include "grainmesh/pipeline/input.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <filesystem>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/tiff_stack.hpp"
#include "grainmesh/util/hash.hpp"

namespace grainmesh {
namespace {

// A folder (a TIFF stack); false where it cannot be told (the reader then
// reports the path).
bool isDirectory(const std::string& path) {
  std::error_code error;
  return std::filesystem::is_directory(path, error);
}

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

namespace {

// The configuration file a key came from ("run.toml:12" -> "run.toml"), or
// empty for defaults and --set.
std::filesystem::path originFile(const std::string& origin) {
  const size_t colon = origin.rfind(':');
  if (colon == std::string::npos || colon + 1 == origin.size() ||
      origin.find_first_not_of("0123456789", colon + 1) != std::string::npos) {
    return {};
  }
  return origin.substr(0, colon);
}

// A folder/glob of TIFF slices names its files by '*' and '?' (listTiffFiles).
// Where `key` was set ("FILE:LINE" or "--set KEY"), or "" for its default.
std::string setAt(const Config& config, const std::string& key) {
  const std::string origin = config.origin(key);
  return origin == "default" ? std::string() : origin;
}

bool isPattern(const std::string& path) { return path.find_first_of("*?") != std::string::npos; }

std::string inputPath(const Config& config) {
  const std::string path = config.getString("input.path");
  if (path.empty()) {
    throw ConfigError("no input: set input.path in the configuration (" + config.origin("input.path") +
                      ") or pass the input file on the command line");
  }
  // A relative path is taken from the current folder, which surprises a run
  // started elsewhere than its configuration: say so, and where it is.
  std::error_code error;
  const std::filesystem::path given(path);
  if (given.is_relative() && !isPattern(path) && !std::filesystem::exists(given, error)) {
    const std::string origin = config.origin("input.path");
    const std::filesystem::path configFolder = originFile(origin).parent_path();
    const std::string here = std::filesystem::current_path(error).string();
    // Only a path from a configuration file needs the note on relative paths.
    std::string message =
        originFile(origin).empty()
            ? fmt::format("{}: no such file or folder in the current folder {}", path, here)
            : fmt::format("input.path \"{}\" ({}): no such file or folder in the current folder {}; relative paths "
                          "of a configuration are taken from the folder grainmesh runs in",
                          path, origin, here);
    if (!configFolder.empty() && std::filesystem::exists(configFolder / given, error)) {
      message += fmt::format(" ({} exists: run from {} or give an absolute path)", (configFolder / given).string(),
                             configFolder.string());
    }
    throw InputError(message);
  }
  return path;
}

bool isTiffStackInput(const std::string& path, VolumeFormat format) {
  return format == VolumeFormat::kTiffStack ||
         (format == VolumeFormat::kAuto && (isDirectory(path) || isPattern(path) ||
                                            formatFromPath(path) == VolumeFormat::kTiffStack));
}

}  // namespace

std::vector<std::filesystem::path> inputFiles(const Config& config) {
  const std::string path = inputPath(config);
  if (!isTiffStackInput(path, parseFormat(config.getString("input.format")))) return {path};
  std::vector<std::filesystem::path> files = listTiffFiles(path);
  const std::string grey = config.getString("input.grey");
  if (!grey.empty() && config.getBool("input.read_optical")) {
    for (auto& file : listTiffFiles(grey)) files.push_back(std::move(file));
  }
  return files;
}

std::string inputIdentity(const Config& config) { return inputIdentity(inputFiles(config)); }

std::string inputIdentity(const std::vector<std::filesystem::path>& files) {
  std::string text;
  for (const auto& file : files) {
    // A file that cannot be read is recorded as such: opening the input
    // reports it with the reader's own message.
    std::error_code sizeError, timeError;
    const auto size = std::filesystem::file_size(file, sizeError);
    const auto modified = std::filesystem::last_write_time(file, timeError);
    if (sizeError || timeError) {
      text += file.string() + "\tunreadable\n";
    } else {
      text += fmt::format("{}\t{}\t{}\n", file.string(), size, modified.time_since_epoch().count());
    }
  }
  return fmt::format("{:016x}", hashBytes(text));
}

std::unique_ptr<VolumeReader> openInput(const Config& config) {
  const std::string path = inputPath(config);
  VolumeReadOptions options;
  options.format = parseFormat(config.getString("input.format"));
  options.labelsDataset = config.getString("input.labels_dataset");
  options.opticalDataset = config.getString("input.optical_dataset");
  options.dream3dFeatureIds = config.getString("input.dream3d_feature_ids");
  options.readOptical = config.getBool("input.read_optical");
  std::unique_ptr<VolumeReader> reader;
  if (isTiffStackInput(path, options.format)) {
    TiffStackOptions stack;
    // The TIFF keys named in their messages (file:line or --set): the stack
    // reader only sees numbers and paths.
    auto keyError = [&](const std::string& key, const std::string& problem) {
      const std::string origin = setAt(config, key);
      return ConfigError(fmt::format("{}key '{}': {}", origin.empty() ? "" : origin + ": ", key, problem));
    };
    auto listed = [&](const std::string& key, const std::string& pattern) {
      try {
        return listTiffFiles(pattern);
      } catch (const InputError& error) {
        throw InputError(fmt::format("input.{} = \"{}\": {}", key, pattern, error.what()));
      }
    };
    std::string extension = std::filesystem::path(path).extension().string();
    for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    const bool stackLike = std::filesystem::is_directory(path) || isPattern(path) || extension == ".tif" ||
                           extension == ".tiff";
    if (options.format == VolumeFormat::kTiffStack && !stackLike) {
      throw keyError("input.format", fmt::format("\"tiff\", but input.path {} is not a folder, a pattern or a "
                                                 ".tif/.tiff file",
                                                 path));
    }
    stack.labelFiles = listed("path", path);
    for (int64_t index : config.getIntArray("input.slice_indices")) stack.sliceIndices.push_back(static_cast<int32_t>(index));
    const std::string grey = config.getString("input.grey");
    if (!grey.empty() && options.readOptical) {
      stack.greyFiles = listed("grey", grey);
      for (int64_t index : config.getIntArray("input.grey_slice_indices")) {
        stack.greySliceIndices.push_back(static_cast<int32_t>(index));
      }
    }
    stack.sliceSpacing = config.getFloat("input.slice_spacing");
    const std::vector<double> pixel = config.getFloatArray("input.pixel_spacing");
    const std::vector<double> origin = config.getFloatArray("input.origin");
    if (!(stack.sliceSpacing > 0)) {
      throw keyError("input.slice_spacing", fmt::format("is {}; expected a positive distance", stack.sliceSpacing));
    }
    for (double p : pixel) {
      if (!(p > 0)) throw keyError("input.pixel_spacing", fmt::format("holds {}; expected positive sizes", p));
    }
    if (pixel.size() != 2) throw ConfigError("input.pixel_spacing (" + config.origin("input.pixel_spacing") + "): expected two numbers [x, y]");
    if (origin.size() != 3) throw ConfigError("input.origin (" + config.origin("input.origin") + "): expected three numbers [x, y, z]");
    stack.pixelSpacingX = pixel[0];
    stack.pixelSpacingY = pixel[1];
    stack.origin = {origin[0], origin[1], origin[2]};
    reader = openTiffStackReader(stack);
  } else {
    reader = openVolumeReader(path, options);
    for (const char* key : {"input.grey", "input.slice_indices", "input.grey_slice_indices", "input.slice_spacing",
                            "input.pixel_spacing", "input.origin"}) {
      const std::string origin = setAt(config, key);
      if (!origin.empty()) {
        spdlog::warn("{}: {} applies to TIFF stacks only; {} carries its own, so it is ignored", origin, key, path);
      }
    }
    // A grey guide asked for by name must be there: a typo would otherwise
    // run without it, with other results and no word of it.
    const std::string opticalSetAt = setAt(config, "input.optical_dataset");
    if (!opticalSetAt.empty() && options.readOptical && !reader->header().hasOptical) {
      throw ConfigError(fmt::format("{}: input.optical_dataset = \"{}\": {} has no such dataset (set "
                                    "input.read_optical = false to run without a grey guide)",
                                    opticalSetAt, options.opticalDataset, path));
    }
  }
  const int64_t background = config.getInt("input.background_label");
  if (background >= 0) reader = mapBackgroundToVoid(std::move(reader), static_cast<int32_t>(background));
  return reader;
}

}  // namespace grainmesh
