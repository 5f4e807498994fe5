#pragma once
// Versioned TOML run configuration. Every key is declared in one schema
// (type, default, allowed values, description); unknown keys, wrong types and
// out-of-range values are ConfigErrors naming the file, line and key.
// docs/configuration.md documents every key (a test keeps them in step).
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace grainmesh {

enum class ConfigType { kBool, kInt, kFloat, kString, kIntArray, kFloatArray };

struct ConfigKey {
  std::string section;  // e.g. "interpolate"
  std::string name;     // e.g. "temperature"
  ConfigType type;
  std::string defaultToml;  // default as a TOML value literal, e.g. "0.9", "\"auto\"", "[]"
  std::string description;
  std::vector<std::string> choices;  // allowed strings (kString); empty = any
  std::optional<double> minimum, maximum;  // numeric range (inclusive)
  std::string path() const { return section.empty() ? name : section + "." + name; }
};

inline constexpr int64_t kConfigVersion = 1;

class Config {
 public:
  // All keys at their defaults.
  Config();
  ~Config();
  Config(const Config&);
  Config& operator=(const Config&);

  // Reads `path` over the defaults. Throws ConfigError (file:line: message).
  static Config load(const std::filesystem::path& path);
  // Same, from text (for tests); `sourceName` is used in messages.
  static Config parse(const std::string& text, const std::string& sourceName);

  // Applies "section.key=value" (value as a TOML literal; bare words are strings).
  void set(const std::string& assignment);

  bool getBool(const std::string& path) const;
  int64_t getInt(const std::string& path) const;
  double getFloat(const std::string& path) const;
  std::string getString(const std::string& path) const;
  std::vector<int64_t> getIntArray(const std::string& path) const;
  std::vector<double> getFloatArray(const std::string& path) const;
  // Where a key's value came from ("default", "run.toml:12", "--set").
  std::string origin(const std::string& path) const;

  // The resolved configuration as TOML (every key, with its value).
  std::string toToml() const;
  // Writes toToml() atomically.
  void write(const std::filesystem::path& path) const;

  static const std::vector<ConfigKey>& schema();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace grainmesh
