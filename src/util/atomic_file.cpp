#include "grainmesh/util/atomic_file.hpp"

#include <unistd.h>

#include <atomic>
#include <fstream>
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
  // Appended piece by piece: a chain of operator+ trips gcc 12's -Wrestrict false positive.
  std::string name = ".";
  name += final_.filename().string();
  name += ".tmp-";
  name += std::to_string(::getpid());
  name += '-';
  name += std::to_string(counter++);
  temporary_ = directory / name;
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

void writeFileAtomically(const std::filesystem::path& path, std::string_view contents) {
  AtomicOutputPath output(path);
  {
    std::ofstream stream(output.temporaryPath(), std::ios::binary);
    stream.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    stream.flush();
    if (!stream) throw ResourceError("cannot write " + path.string() + " (disk full?)");
  }
  output.commit();
}

}  // namespace grainmesh
