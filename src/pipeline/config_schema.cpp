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
       "TIFF stacks: slice index of each label file in sorted order (empty: from the file names).", {}, 0,
       2147483647),
      key("input", "grey_slice_indices", T::kIntArray, "[]",
       "TIFF stacks: slice index of each grey file (empty: from the file names).", {}, 0, 2147483647),
      key("input", "slice_spacing", T::kFloat, "1.0", "TIFF stacks: distance between consecutive slices.", {},
       0.0, {}),
      key("input", "pixel_spacing", T::kFloatArray, "[1.0, 1.0]", "TIFF stacks: pixel size (x, y)."),
      key("input", "origin", T::kFloatArray, "[0.0, 0.0, 0.0]", "TIFF stacks: world position (x, y, z) of slice index 0."),
      key("input", "background_label", T::kInt, "-1",
       "A label to treat as the void region (-1: none; label 0 is an ordinary region).", {}, -1, 2147483647),

      key("output", "folder", T::kString, "\"grainmesh-out\"", "Folder for all outputs of a run."),
      key("output", "ply", T::kBool, "true", "Write surface.ply (binary, double vertices)."),
      key("output", "draco", T::kBool, "true", "Write surface.drc (Draco-compressed, labels as an attribute)."),
      key("output", "draco_quantization_bits", T::kInt, "-1",
       "Position grid of surface.drc: 2^bits steps over the padded volume's largest side; every output holds the "
       "grid's positions, so each file separates the voxels exactly (-1: the fewest bits giving a step of 1/1024 "
       "voxel; 0: none, float32, a larger file; 1..24: a step of at most 1/256 voxel).",
       {}, -1, 24),
      key("output", "dream3d", T::kBool, "true", "Write surface.dream3d (DREAM.3D triangle geometry) and surface.xdmf."),
      key("output", "glued_ply", T::kBool, "false", "Also write the glued per-facet surface, before the whole-surface pass, as glued.ply."),
      key("output", "interpolated", T::kBool, "true", "Keep the interpolated label volume as interpolated.h5."),

      key("interpolate", "method", T::kString, "\"potts\"", "Boundary interpolation method.",
       {"potts", "nearest", "distance"}),
      key("interpolate", "temperature", T::kFloat, "0.9", "Metropolis temperature of the constant phase.", {}, 0.0, {}),
      key("interpolate", "sweeps", T::kInt, "0", "Sweeps at constant temperature before the quench.", {}, 0, 100000),
      key("interpolate", "quench_threshold", T::kFloat, "0.001",
       "Stop the quench when this fraction of simulated voxels changed in a sweep.", {}, 0.0, 1.0),
      key("interpolate", "max_quench_sweeps", T::kInt, "100", "Upper bound on quench sweeps.", {}, 1, 100000),
      key("interpolate", "init", T::kString, "\"linear\"", "Initial labels of unknown voxels.",
       {"random", "bracket", "nearest", "distance", "linear"}),
      key("interpolate", "freeze_agreement", T::kBool, "true",
       "Keep unknown voxels whose two bracketing known slices agree."),
      key("interpolate", "init_fidelity", T::kFloat, "0.0", "Weight holding voxels to their initial label.", {}, 0.0, {}),
      key("interpolate", "neighbours", T::kString, "\"inverse-distance\"", "Weights of the 26 neighbours.",
       {"uniform", "inverse-distance", "inverse-square-distance"}),
      key("interpolate", "optical", T::kString, "\"auto\"", "Use of the grey guide.",
       {"auto", "none", "positive", "inverted", "gradient"}),
      key("interpolate", "optical_weight", T::kFloat, "1.0", "w in U = (1 - w) + w * grey.", {}, 0.0, 1.0),
      key("interpolate", "gradient_scale", T::kFloat, "0.0",
       "Gradient mode: gradient magnitude giving boundary likelihood 1 (0: 95th percentile).", {}, 0.0, {}),
      key("interpolate", "distance_margin", T::kInt, "8", "Distance method and linear init: clamp distances (voxels).",
       {}, 1, 1024),
      key("interpolate", "seed", T::kInt, "1", "Random seed.", {}, 0, {}),
      key("interpolate", "tile_size", T::kInt, "64", "x/y edge of the blocks one task sweeps (no effect on results).",
       {}, 4, 4096),

      key("simplify", "enabled", T::kBool, "true", "Run smooth-and-simplify (off: the midpoint surface is the output)."),
      key("simplify", "smoothing", T::kBool, "true", "Bilaplacian smoothing after every collapse."),
      key("simplify", "fallback_placements", T::kBool, "true",
       "Also try the edge midpoint and both ends when the quadric placement fails the tests."),
      key("simplify", "smooth_neighbours", T::kBool, "false",
       "Also smooth the merged vertex's neighbours after every collapse (the paper)."),
      key("simplify", "min_smoothing_step", T::kFloat, "0.3",
       "Skip smoothing moves shorter than this fraction of the mean edge length.", {}, 0.0, {}),
      key("simplify", "min_triangle_quality", T::kFloat, "0.2",
       "Refuse modifications leaving a triangle below this shape quality (1 equilateral, 0 off) unless it was already.",
       {}, 0.0, 1.0),
      key("simplify", "final_sweeps", T::kInt, "1",
       "When the queue runs dry, re-queue every remaining edge and run again, up to this many times.", {}, 0, 100),
      key("simplify", "per_facet", T::kBool, "true",
       "Simplify each facet alone first (hooks locked), then the glued whole surface."),
      key("simplify", "chunk_layers", T::kInt, "8", "Cube layers extracted at a time by the per-facet stage.", {}, 1,
       100000),
      key("simplify", "facet_tile_voxels", T::kInt, "0",
       "Per-facet stage: sweep xy tiles of this edge (voxels) one at a time; 0: whole slices when the open facets fit "
       "resources.memory_limit, else tiles as large as it allows.", {}, 0, 1000000),
      key("simplify", "block_voxels", T::kInt, "0",
       "Glue and simplify by spatial blocks of this edge (voxels); 0: in memory when the budget allows, else blocks "
       "planned from resources.memory_limit.", {}, 0, 1000000),
      key("simplify", "block_margin", T::kInt, "16",
       "Block path: voxels around each block whose triangles are loaded; free vertices must stay within it.", {}, 2,
       1024),

      key("verify", "enabled", T::kBool, "true", "Verify the final surface against the interpolated volume."),

      key("resources", "threads", T::kInt, "0", "Worker threads (0: all cores).", {}, 0, 4096),
      key("resources", "memory_limit", T::kString, "\"auto\"",
       "Memory budget, e.g. \"2GiB\" (auto: 80% of physical memory)."),

      key("log", "level", T::kString, "\"info\"", "Log level on stderr.", {"trace", "debug", "info", "warn", "error"}),
      key("log", "file", T::kBool, "true", "Also write run.log into the output folder."),
  };
  return keys;
}

}  // namespace grainmesh
