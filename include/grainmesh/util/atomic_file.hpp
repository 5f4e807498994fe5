#pragma once
// Writes go to a temporary name beside the final path and are renamed into
// place on commit, so a failed run never leaves a truncated file under the
// final name.
#include <filesystem>
#include <string_view>

namespace grainmesh {

class AtomicOutputPath {
 public:
  explicit AtomicOutputPath(std::filesystem::path finalPath);
  ~AtomicOutputPath();  // removes the temporary file unless committed
  AtomicOutputPath(const AtomicOutputPath&) = delete;
  AtomicOutputPath& operator=(const AtomicOutputPath&) = delete;

  const std::filesystem::path& temporaryPath() const { return temporary_; }
  const std::filesystem::path& finalPath() const { return final_; }
  // Renames the temporary file onto the final path (atomic on one filesystem).
  void commit();
  bool committed() const { return committed_; }

 private:
  std::filesystem::path final_;
  std::filesystem::path temporary_;
  bool committed_ = false;
};

// Writes `contents` to `path` through an AtomicOutputPath. Throws
// ResourceError when the folder is missing or the write fails (disk full).
void writeFileAtomically(const std::filesystem::path& path, std::string_view contents);

}  // namespace grainmesh
