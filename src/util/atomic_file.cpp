#include "grainmesh/util/atomic_file.hpp"

#include <unistd.h>

#include <atomic>
#include <string>

#include "grainmesh/errors.hpp"

namespace grainmesh {

AtomicOutputPath::AtomicOutputPath(std::filesystem::path finalPath) : final_(std::move(finalPath)) {
  static std::atomic<int> counter{0};
  const auto directory = final_.has_parent_path() ? final_.parent_path() : std::filesystem::path(".");
  std::error_code ec;
  if (!std::filesystem::is_directory(directory, ec)) {
    throw ResourceError("cannot write " + final_.string() + ": folder " + directory.string() +
                        " does not exist");
  }
  temporary_ = directory / ("." + final_.filename().string() + ".tmp-" + std::to_string(::getpid()) +
                            "-" + std::to_string(counter++));
}

AtomicOutputPath::~AtomicOutputPath() {
  if (!committed_) {
    std::error_code ignored;
    std::filesystem::remove(temporary_, ignored);
  }
}

void AtomicOutputPath::commit() {
  std::error_code ec;
  std::filesystem::rename(temporary_, final_, ec);
  if (ec) throw ResourceError("cannot move " + temporary_.string() + " to " + final_.string() + ": " + ec.message());
  committed_ = true;
}

}  // namespace grainmesh
