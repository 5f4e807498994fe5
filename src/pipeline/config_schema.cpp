// Every configuration key grainmesh knows, with its default. docs/configuration.md
// lists the same keys (tests/pipeline/test_config.cpp checks that).
#include "grainmesh/pipeline/config.hpp"

namespace grainmesh {

namespace {
ConfigKey key(std::string section, std::string name, ConfigType type, std::string defaultToml,
              std::string description, std::vector<std::string> choices = {},
              std::optional<double> minimum = {}, std::optional<double> maximum = {}) {
  return ConfigKey{std::move(section), std::move(name), type, std::move(defaultToml), std::move(description),
                   std::move(choices), minimum, maximum};
}
}  // namespace

const std::vector<ConfigKey>& Config::schema() {
  using T = ConfigType;
  static const std::vector<ConfigKey> keys = {
      key("", "version", T::kInt, "1", "Configuration format version (this build reads 1).", {}, 1, 1),

      key("input", "path", T::kString, "\"\"",
       "Label volume (.h5, .dream3d, .vdb), or a folder / glob of TIFF label slices."),
      key("input", "format", T::kString, "\"auto\"", "Input format; auto picks it from the path.",
       {"auto", "hdf5", "dream3d", "vdb", "tiff"}),
      key("input", "labels_dataset", T::kString, "\"/labels\"", "HDF5 dataset holding the labels."),
      key("input", "optical_dataset", T::kString, "\"/optical\"", "HDF5 dataset holding the grey guide."),
      key("input", "dream3d_feature_ids", T::kString,
       "\"/DataContainers/ImageDataContainer/CellData/FeatureIds\"",
       "DREAM.3D FeatureIds array, shape (z, y, x, 1)."),
      key("input", "read_optical", T::kBool, "true", "Use the grey guide when the input has one."),
      key("input", "grey", T::kString, "\"\"", "TIFF stacks: folder / glob of grey slices (one per slice)."),
      key("input", "slice_indices", T::kIntArray, "[]",
       "TIFF stacks: slice index of each label file in sorted order (empty: from the file names)."),
      key("input", "grey_slice_indices", T::kIntArray, "[]",
       "TIFF stacks: slice index of each grey file (empty: from the file names)."),
      key("input", "slice_spacing", T::kFloat, "1.0", "TIFF stacks: distance between consecutive slices.", {},
       0.0, {}),
      key("input", "pixel_spacing", T::kFloatArray, "[1.0, 1.0]", "TIFF stacks: pixel size (x, y)."),
      key("input", "origin", T::kFloatArray, "[0.0, 0.0, 0.0]", "TIFF stacks: world position (x, y, z) of slice index 0."),
      key("input", "background_label", T::kInt, "-1",
       "A label to treat as the void region (-1: none; label 0 is an ordinary region).", {}, -1, {}),

      key("output", "folder", T::kString, "\"grainmesh-out\"", "Folder for all outputs of a run."),

      key("resources", "threads", T::kInt, "0", "Worker threads (0: all cores).", {}, 0, 4096),
      key("resources", "memory_limit", T::kString, "\"auto\"",
       "Memory budget, e.g. \"2GiB\" (auto: 80% of physical memory)."),

      key("log", "level", T::kString, "\"info\"", "Log level on stderr.", {"trace", "debug", "info", "warn", "error"}),
      key("log", "file", T::kBool, "true", "Also write run.log into the output folder."),
  };
  return keys;
}

}  // namespace grainmesh
