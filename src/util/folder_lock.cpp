#include "grainmesh/util/folder_lock.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

std::string holderOf(int descriptor) {
  std::string text(512, '\0');
  const ssize_t got = ::pread(descriptor, text.data(), text.size(), 0);
  text.resize(got > 0 ? static_cast<size_t>(got) : 0);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\0')) text.pop_back();
  return text;
}

}  // namespace

FolderLock::FolderLock(const std::filesystem::path& folder, const FolderLockOptions& options) {
  const std::filesystem::path path = folder / kFileName;
  descriptor_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (descriptor_ < 0) {
    throw ResourceError(fmt::format("cannot create the lock file {}: {}", path.string(), std::strerror(errno)));
  }
  if (::flock(descriptor_, (options.shared ? LOCK_SH : LOCK_EX) | LOCK_NB) != 0) {
    const int error = errno;
    if (error == EWOULDBLOCK) {
      const std::string holder = holderOf(descriptor_);
      ::close(descriptor_);
      descriptor_ = -1;
      throw ResourceError(fmt::format("output folder {} is in use by another grainmesh run{}; wait for it to end or "
                                      "set another output.folder",
                                      folder.string(), holder.empty() ? std::string() : " (" + holder + ")"));
    }
    // No locks on this filesystem: go on without (the caller may say so).
    result_.unsupportedReason = std::strerror(error);
    return;
  }
  result_.locked = true;
  shared_ = options.shared;
  if (!options.shared && !options.holder.empty()) {
    const std::string text = options.holder + '\n';
    // Best effort: the lock holds whether or not the note is written.
    if (::ftruncate(descriptor_, 0) == 0) {
      [[maybe_unused]] const ssize_t written = ::pwrite(descriptor_, text.data(), text.size(), 0);
    }
  }
}

FolderLock::~FolderLock() {
  if (descriptor_ < 0) return;
  // The note names a live holder only; kill -9 leaves it, the next holder
  // overwrites it.
  if (result_.locked && !shared_) {
    [[maybe_unused]] const int cleared = ::ftruncate(descriptor_, 0);
  }
  ::close(descriptor_);  // closing releases the lock
}

}  // namespace grainmesh
