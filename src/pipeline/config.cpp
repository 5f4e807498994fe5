// Schema-checked TOML configuration (docs/configuration.md).
#define TOML_EXCEPTIONS 1
#include "grainmesh/pipeline/config.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <toml++/toml.h>

#include "grainmesh/errors.hpp"
#include "grainmesh/util/atomic_file.hpp"

namespace grainmesh {
namespace {

const ConfigKey* findKey(const std::string& section, const std::string& name) {
  for (const ConfigKey& key : Config::schema()) {
    if (key.section == section && key.name == name) return &key;
  }
  return nullptr;
}

size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::string suggestion(const std::string& section, const std::string& name) {
  std::string best;
  size_t bestDistance = 3;  // only close misspellings
  for (const ConfigKey& key : Config::schema()) {
    if (key.section != section) continue;
    const size_t distance = editDistance(key.name, name);
    if (distance < bestDistance) {
      bestDistance = distance;
      best = key.name;
    }
  }
  return best.empty() ? "" : fmt::format(" (did you mean '{}'?)", best);
}

// The nearest section name for a misspelt one.
std::string sectionSuggestion(const std::string& section) {
  std::string best;
  size_t bestDistance = 3;
  for (const ConfigKey& key : Config::schema()) {
    if (key.section.empty()) continue;
    const size_t distance = editDistance(key.section, section);
    if (distance < bestDistance) {
      bestDistance = distance;
      best = key.section;
    }
  }
  return best.empty() ? "" : fmt::format(" (did you mean [{}]?)", best);
}

const char* typeName(ConfigType type) {
  switch (type) {
    case ConfigType::kBool: return "a boolean (true/false)";
    case ConfigType::kInt: return "an integer";
    case ConfigType::kFloat: return "a number";
    case ConfigType::kString: return "a string";
    case ConfigType::kIntArray: return "an array of integers";
    case ConfigType::kFloatArray: return "an array of numbers";
  }
  return "?";
}

std::string where(const std::string& sourceName, const toml::source_region& region) {
  if (region.begin.line == 0) return sourceName;
  return fmt::format("{}:{}", sourceName, region.begin.line);
}

// Checks `node` against `key`; returns a normalised copy (integers become
// floats where a number is expected) as the single entry "v" of a table.
toml::table checkValue(const ConfigKey& key, const toml::node& node, const std::string& location) {
  auto typeError = [&] {
    // The default shows the expected form (memory_limit = 512 -> "auto").
    const std::string example = key.defaultToml.empty() || key.defaultToml == "[]" || key.defaultToml == "\"\""
                                    ? ""
                                    : fmt::format(" (default: {})", key.defaultToml);
    return ConfigError(fmt::format("{}: key '{}' must be {}{}", location, key.path(), typeName(key.type), example));
  };
  auto checkRange = [&](double value) {
    // TOML allows nan and inf, which would pass every comparison below.
    if (!std::isfinite(value)) {
      throw ConfigError(fmt::format("{}: key '{}' is {}; expected a finite number", location, key.path(), value));
    }
    if ((key.minimum && value < *key.minimum) || (key.maximum && value > *key.maximum)) {
      std::string range = key.minimum && key.maximum && *key.minimum == *key.maximum
                              ? fmt::format("of {} (the only one this build reads)", *key.minimum)
                          : key.minimum && key.maximum ? fmt::format("between {} and {}", *key.minimum, *key.maximum)
                          : key.minimum              ? fmt::format(">= {}", *key.minimum)
                                                     : fmt::format("<= {}", *key.maximum);
      throw ConfigError(fmt::format("{}: key '{}' is {}; expected a value {}", location, key.path(), value, range));
    }
  };
  switch (key.type) {
    case ConfigType::kBool:
      if (!node.is_boolean()) throw typeError();
      return toml::table{{"v", *node.value<bool>()}};
    case ConfigType::kInt: {
      if (!node.is_integer()) throw typeError();
      const int64_t value = *node.value<int64_t>();
      checkRange(static_cast<double>(value));
      return toml::table{{"v", value}};
    }
    case ConfigType::kFloat: {
      if (!node.is_number()) throw typeError();
      const double value = *node.value<double>();
      checkRange(value);
      return toml::table{{"v", value}};
    }
    case ConfigType::kString: {
      if (!node.is_string()) throw typeError();
      const std::string value = *node.value<std::string>();
      if (!key.choices.empty() && std::find(key.choices.begin(), key.choices.end(), value) == key.choices.end()) {
        std::string allowed;
        for (const auto& choice : key.choices) allowed += (allowed.empty() ? "" : ", ") + ("\"" + choice + "\"");
        throw ConfigError(fmt::format("{}: key '{}' is \"{}\"; expected one of {}", location, key.path(), value, allowed));
      }
      return toml::table{{"v", value}};
    }
    case ConfigType::kIntArray:
    case ConfigType::kFloatArray: {
      const toml::array* array = node.as_array();
      if (!array) throw typeError();
      toml::array result;
      for (const toml::node& element : *array) {
        if (key.type == ConfigType::kIntArray) {
          if (!element.is_integer()) throw typeError();
          checkRange(static_cast<double>(*element.value<int64_t>()));
          result.push_back(*element.value<int64_t>());
        } else {
          if (!element.is_number()) throw typeError();
          checkRange(*element.value<double>());
          result.push_back(*element.value<double>());
        }
      }
      return toml::table{{"v", std::move(result)}};
    }
  }
  throw typeError();
}

toml::table parseText(const std::string& text, const std::string& sourceName) {
  try {
    return toml::parse(text, sourceName);
  } catch (const toml::parse_error& error) {
    throw ConfigError(fmt::format("{}:{}:{}: {}", sourceName, error.source().begin.line,
                                  error.source().begin.column, error.description()));
  }
}

}  // namespace

struct Config::Impl {
  // Resolved values per "section.name" path, and where each came from.
  std::map<std::string, toml::table> values;  // each holds its value as entry "v"
  std::map<std::string, std::string> origins;

  void assign(const ConfigKey& key, const toml::node& node, const std::string& location) {
    values[key.path()] = checkValue(key, node, location);
    origins[key.path()] = location;
  }

  // Applies every key of a parsed document; unknown sections/keys are errors.
  void apply(const toml::table& document, const std::string& sourceName) {
    for (auto&& [name, node] : document) {
      const std::string section(name.str());
      if (const toml::table* table = node.as_table()) {
        bool knownSection = false;
        for (const ConfigKey& key : schema()) knownSection = knownSection || key.section == section;
        if (!knownSection || section.empty()) {
          throw ConfigError(fmt::format("{}: unknown section [{}]{}", where(sourceName, name.source()), section,
                                        sectionSuggestion(section)));
        }
        for (auto&& [keyName, value] : *table) {
          const std::string keyText(keyName.str());
          const ConfigKey* key = findKey(section, keyText);
          if (!key) {
            throw ConfigError(fmt::format("{}: unknown key '{}.{}'{}", where(sourceName, keyName.source()), section,
                                          keyText, suggestion(section, keyText)));
          }
          assign(*key, value, where(sourceName, value.source()));
        }
      } else {
        const ConfigKey* key = findKey("", section);
        bool isSection = false;
        for (const ConfigKey& known : schema()) isSection = isSection || (!section.empty() && known.section == section);
        if (!key && isSection && node.is_array()) {
          throw ConfigError(fmt::format("{}: [[{}]] is an array of tables; expected one [{}] section",
                                        where(sourceName, name.source()), section, section));
        }
        if (!key) {
          throw ConfigError(fmt::format("{}: unknown key '{}'{}", where(sourceName, name.source()), section,
                                        suggestion("", section)));
        }
        assign(*key, node, where(sourceName, node.source()));
      }
    }
  }

  const toml::node& get(const std::string& path, ConfigType type) const {
    auto it = values.find(path);
    const ConfigKey* key = nullptr;
    const auto dot = path.find('.');
    key = dot == std::string::npos ? findKey("", path) : findKey(path.substr(0, dot), path.substr(dot + 1));
    if (it == values.end() || !key || key->type != type) {
      throw Error("configuration key '" + path + "' is not declared with that type");
    }
    return *it->second.get("v");
  }
};

Config::Config() : impl_(std::make_unique<Impl>()) {
  for (const ConfigKey& key : schema()) {
    const toml::table parsed = parseText("v = " + key.defaultToml, "schema");
    impl_->assign(key, *parsed.get("v"), "default");
  }
}

Config::~Config() = default;
Config::Config(const Config& other) : impl_(std::make_unique<Impl>(*other.impl_)) {}
Config& Config::operator=(const Config& other) {
  if (this != &other) impl_ = std::make_unique<Impl>(*other.impl_);
  return *this;
}

Config Config::parse(const std::string& text, const std::string& sourceName) {
  Config config;
  const toml::table document = parseText(text, sourceName);
  if (!document.contains("version")) {
    throw ConfigError(fmt::format("{}: missing 'version = {}' at the top (the configuration format version)",
                                  sourceName, kConfigVersion));
  }
  config.impl_->apply(document, sourceName);
  return config;
}

Config Config::load(const std::filesystem::path& path) {
  std::error_code error;
  if (std::filesystem::is_directory(path, error)) {
    throw ConfigError(path.string() + ": is a folder; expected a configuration file (TOML)");
  }
  std::ifstream stream(path, std::ios::binary);
  if (!stream) throw ConfigError(path.string() + ": cannot read the configuration file");
  std::stringstream text;
  text << stream.rdbuf();
  return parse(text.str(), path.string());
}

void Config::set(const std::string& assignment) {
  const auto equals = assignment.find('=');
  if (equals == std::string::npos || equals == 0) {
    throw ConfigError("--set '" + assignment + "': expected section.key=value");
  }
  const std::string path = assignment.substr(0, equals);
  const std::string valueText = assignment.substr(equals + 1);
  const auto dot = path.find('.');
  const std::string section = dot == std::string::npos ? "" : path.substr(0, dot);
  const std::string name = dot == std::string::npos ? path : path.substr(dot + 1);
  const ConfigKey* key = findKey(section, name);
  if (!key) throw ConfigError("--set: unknown key '" + path + "'" + suggestion(section, name));
  // One value: a line break would let a second assignment ride along unseen.
  if (valueText.find_first_of("\n\r") != std::string::npos) {
    throw ConfigError("--set " + path + ": the value holds a line break; expected one value");
  }
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + valueText);
  } catch (const toml::parse_error&) {
    // A bare word is taken as a string, so --set input.format=vdb works unquoted.
    parsed = toml::table{{"v", valueText}};
  }
  impl_->assign(*key, *parsed.get("v"), "--set " + path);
}

bool Config::getBool(const std::string& path) const { return *impl_->get(path, ConfigType::kBool).value<bool>(); }
int64_t Config::getInt(const std::string& path) const { return *impl_->get(path, ConfigType::kInt).value<int64_t>(); }
double Config::getFloat(const std::string& path) const { return *impl_->get(path, ConfigType::kFloat).value<double>(); }
std::string Config::getString(const std::string& path) const {
  return *impl_->get(path, ConfigType::kString).value<std::string>();
}
std::vector<int64_t> Config::getIntArray(const std::string& path) const {
  std::vector<int64_t> result;
  for (const auto& element : *impl_->get(path, ConfigType::kIntArray).as_array()) result.push_back(*element.value<int64_t>());
  return result;
}
std::vector<double> Config::getFloatArray(const std::string& path) const {
  std::vector<double> result;
  for (const auto& element : *impl_->get(path, ConfigType::kFloatArray).as_array()) result.push_back(*element.value<double>());
  return result;
}

std::string Config::origin(const std::string& path) const {
  auto it = impl_->origins.find(path);
  return it == impl_->origins.end() ? "" : it->second;
}

std::string Config::toToml() const {
  toml::table document;
  for (const ConfigKey& key : schema()) {
    const toml::node& value = *impl_->values.at(key.path()).get("v");
    if (key.section.empty()) {
      document.insert_or_assign(key.name, value);
    } else {
      if (!document.contains(key.section)) document.insert(key.section, toml::table{});
      document.get_as<toml::table>(key.section)->insert_or_assign(key.name, value);
    }
  }
  std::ostringstream text;
  text << "# grainmesh resolved configuration\n" << document << "\n";
  return text.str();
}

void Config::write(const std::filesystem::path& path) const {
  AtomicOutputPath output(path);
  {
    std::ofstream stream(output.temporaryPath(), std::ios::binary | std::ios::trunc);
    stream << toToml();
    stream.flush();
    if (!stream) throw ResourceError(path.string() + ": cannot write the configuration (disk full?)");
  }
  output.commit();
}

}  // namespace grainmesh
