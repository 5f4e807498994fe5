#include "grainmesh/util/folder_lock.hpp"

#include <gtest/gtest.h>

#include <string>

#include "grainmesh/errors.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::ScratchDir;

// flock locks belong to open files, so two locks in one process conflict
// as two processes' would.
std::string conflictMessage(const std::filesystem::path& folder, const FolderLockOptions& options) {
  try {
    FolderLock second(folder, options);
  } catch (const ResourceError& error) {
    return error.what();
  }
  return "";
}

TEST(FolderLock, ASecondExclusiveLockIsRefusedNamingTheFolderAndTheHolder) {
  ScratchDir dir;
  {
    FolderLock first(dir.path(), {.holder = "pid 12 on node7"});
    EXPECT_TRUE(first.result().locked);
    const std::string message = conflictMessage(dir.path(), {.holder = "pid 13"});
    EXPECT_NE(message.find(dir.path().string()), std::string::npos) << message;
    EXPECT_NE(message.find("in use by another grainmesh run (pid 12 on node7)"), std::string::npos) << message;
    EXPECT_NE(conflictMessage(dir.path(), {.shared = true, .holder = ""}), "");
  }
  // Released with its owner, and the note with it.
  FolderLock again(dir.path(), {.holder = "pid 14"});
  EXPECT_TRUE(again.result().locked);
  EXPECT_EQ(testing::readBytes(dir / FolderLock::kFileName), "pid 14\n");
}

TEST(FolderLock, SharedLocksCoexistAndKeepExclusiveOnesOut) {
  ScratchDir dir;
  FolderLock task1(dir.path(), {.shared = true, .holder = ""});
  FolderLock task2(dir.path(), {.shared = true, .holder = ""});
  EXPECT_TRUE(task1.result().locked);
  EXPECT_TRUE(task2.result().locked);
  const std::string message = conflictMessage(dir.path(), {.holder = "pid 15"});
  EXPECT_NE(message.find("in use by another grainmesh run;"), std::string::npos) << message;
}

TEST(FolderLock, MissingFolderIsAResourceError) {
  ScratchDir dir;
  try {
    FolderLock lock(dir / "missing", {});
    FAIL() << "expected ResourceError";
  } catch (const ResourceError& error) {
    EXPECT_NE(std::string(error.what()).find(".grainmesh.lock"), std::string::npos) << error.what();
  }
}

}  // namespace
}  // namespace grainmesh
