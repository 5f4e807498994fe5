// grainmesh config: show the resolved configuration or the key reference.
#include <fmt/format.h>

#include <iostream>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"

namespace grainmesh::cli {

void addConfigOptions(CLI::App& command, ConfigOptions& options) {
  command.add_option("-c,--config", options.file, "Run configuration (TOML)");
  command.add_option("--set", options.assignments, "Override a key: section.key=value (repeatable)");
}

VolumeReadOptions labelsOnlyReadOptions(const std::string& volumePath, const std::string& dataset) {
  if (formatFromPath(volumePath) == VolumeFormat::kVdb && dataset != "/labels") {
    throw ConfigError(fmt::format("--dataset {}: {} is a VDB volume, which has no datasets (--dataset names an "
                                  "HDF5 dataset or a DREAM.3D FeatureIds path)",
                                  dataset, volumePath));
  }
  VolumeReadOptions readOptions;
  readOptions.readOptical = false;
  if (formatFromPath(volumePath) == VolumeFormat::kDream3d) {
    if (dataset != "/labels") readOptions.dream3dFeatureIds = dataset;
  } else {
    readOptions.labelsDataset = dataset;
  }
  return readOptions;
}

// `text` as a TOML basic string: any path, quotes and backslashes included.
std::string tomlBasicString(const std::string& text) {
  std::string quoted = "\"";
  for (const char c : text) {
    const auto byte = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      quoted += '\\';
      quoted += c;
    } else if (byte < 0x20 || byte == 0x7f) {
      quoted += fmt::format("\\u{:04X}", byte);
    } else {
      quoted += c;
    }
  }
  return quoted + "\"";
}

Config resolveConfig(const ConfigOptions& options) {
  Config config = options.file.empty() ? Config() : Config::load(options.file);
  for (const std::string& assignment : options.assignments) config.set(assignment);
  return config;
}

namespace {

const char* shortTypeName(ConfigType type) {
  switch (type) {
    case ConfigType::kBool: return "bool";
    case ConfigType::kInt: return "int";
    case ConfigType::kFloat: return "float";
    case ConfigType::kString: return "string";
    case ConfigType::kIntArray: return "int list";
    case ConfigType::kFloatArray: return "float list";
  }
  return "";
}

void setup(CLI::App& app, GlobalOptions&) {
  auto* command = app.add_subcommand("config", "Print the resolved configuration (defaults + file + --set)");
  auto options = std::make_shared<ConfigOptions>();
  auto positional = std::make_shared<std::string>();
  auto keys = std::make_shared<bool>(false);
  command->add_option("file", *positional, "Run configuration (TOML); same as --config");
  addConfigOptions(*command, *options);
  command->add_flag("--print", *keys, "Print the resolved configuration (the default action)")->each([keys](const std::string&) { *keys = false; });
  command->add_flag("--keys", *keys, "List every key with its type, default and description");
  command->callback([options, positional, keys] {
    if (*keys) {
      for (const ConfigKey& key : Config::schema()) {
        std::cout << fmt::format("{:32} {:10} {:24} {}\n", key.path(), shortTypeName(key.type), key.defaultToml,
                                 key.description);
      }
      return;
    }
    ConfigOptions resolved = *options;
    if (!positional->empty() && !options->file.empty() && *positional != options->file) {
      throw ConfigError(fmt::format("two configurations ({} and --config {}); give one", *positional, options->file));
    }
    if (!positional->empty()) resolved.file = *positional;
    std::cout << resolveConfig(resolved).toToml();
  });
}

GRAINMESH_REGISTER_COMMAND(90, setup);

}  // namespace
}  // namespace grainmesh::cli
