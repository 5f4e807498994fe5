#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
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

}  // namespace grainmesh::cli
