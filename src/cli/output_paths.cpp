#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <string>
#include <cstring>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"

namespace grainmesh::cli {

void checkOutputPath(const std::string& what, const std::filesystem::path& path,
                     const std::vector<std::filesystem::path>& inputs) {
  namespace fs = std::filesystem;
  std::error_code error;
  if (fs::is_directory(path, error)) {
    throw ConfigError(fmt::format("{} {}: is a folder; expected a file name", what, path.string()));
  }
  if (fs::exists(path, error)) {
    for (const fs::path& input : inputs) {
      if (fs::exists(input, error) && fs::equivalent(path, input, error)) {
        throw ConfigError(fmt::format("{} {}: is the input {}; writing it would destroy it (choose another name)",
                                      what, path.string(), input.string()));
      }
    }
  }
  const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  if (!fs::is_directory(folder, error)) {
    throw ResourceError(fmt::format("{} {}: the folder {} does not exist", what, path.string(), folder.string()));
  }
  if (::access(folder.c_str(), W_OK) != 0) {
    throw ResourceError(fmt::format("{} {}: cannot write in {}: {}", what, path.string(), folder.string(),
                                    std::strerror(errno)));
  }
}

namespace {

// A finite number for which `accepts` holds; `expected` completes the message.
CLI::Validator finiteNumber(bool (*accepts)(double), const char* expected, const std::string& name) {
  return CLI::Validator(
      [accepts, expected](std::string& text) -> std::string {
        double value = 0;
        size_t used = 0;
        try {
          value = std::stod(text, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        const bool fits = used == text.size() && std::isfinite(value) && accepts(value);
        return fits ? std::string() : fmt::format("{} is not a number {}", text, expected);
      },
      name);
}

}  // namespace

CLI::Validator nonNegativeNumber() {
  return finiteNumber([](double value) { return value >= 0; }, ">= 0", "NUMBER >= 0");
}
CLI::Validator positiveNumber() {
  return finiteNumber([](double value) { return value > 0; }, "> 0", "NUMBER > 0");
}

}  // namespace grainmesh::cli
