#pragma once
// An advisory lock on a run's output folder (flock on OUTPUT/.grainmesh.lock),
// held while the run lives, so a second run on the same folder stops with a
// clear error instead of clearing or overwriting the first one's work. The
// kernel drops it when the process ends, kill -9 included.
#include <filesystem>
#include <string>

namespace grainmesh {

struct FolderLockOptions {
  // Shared: the tasks of a job array, which work in one folder together;
  // exclusive otherwise.
  bool shared = false;
  // What the holder writes into the lock file (an exclusive holder only),
  // shown to whoever finds the folder taken.
  std::string holder;
};

struct FolderLockResult {
  // False when the filesystem has no locks (e.g. Lustre mounted without
  // -o flock): the run goes on unprotected.
  bool locked = false;
  std::string unsupportedReason;
};

class FolderLock {
 public:
  // Throws ResourceError when another process holds a conflicting lock
  // (naming the holder) or the lock file cannot be created.
  FolderLock(const std::filesystem::path& folder, const FolderLockOptions& options);
  ~FolderLock();
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

  const FolderLockResult& result() const { return result_; }
  static constexpr const char* kFileName = ".grainmesh.lock";

 private:
  int descriptor_ = -1;
  bool shared_ = false;
  FolderLockResult result_;
};

}  // namespace grainmesh
