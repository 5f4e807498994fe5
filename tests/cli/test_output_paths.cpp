// Output paths of the stage commands: the format an extension names, and
// every output checked before any work (a typo costs nothing, an input is
// never overwritten).
#include <gtest/gtest.h>

#include <fstream>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/mesh_io.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

namespace fs = std::filesystem;
using testing::readBytes;
using testing::runCli;
using testing::ScratchDir;

int code(ExitCode exitCode) { return static_cast<int>(exitCode); }

class OutputPaths : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(runCli("-q synth sphere-boxes --size 16x16x16 -o " + (dir / "v.h5").string()).exitCode, 0);
    ASSERT_EQ(runCli("-q extract " + (dir / "v.h5").string() + " -o " + (dir / "m.ply").string()).exitCode, 0);
  }
  std::string path(const std::string& name) const { return (dir / name).string(); }
  ScratchDir dir;
};

TEST_F(OutputPaths, TheExtensionChoosesTheFormat) {
  const SurfaceMesh ply = readPlyMesh(dir / "m.ply");
  for (const char* name : {"m.drc", "m.dream3d"}) {
    const auto extracted = runCli("-q extract " + path("v.h5") + " -o " + path(name));
    ASSERT_EQ(extracted.exitCode, 0) << extracted.output;
    const SurfaceMesh read = readSurfaceMesh(dir / name);
    EXPECT_EQ(read.triangles.size(), ply.triangles.size()) << name;
    EXPECT_EQ(runCli("-q verify " + path("v.h5") + " " + path(name)).exitCode, 0) << name;
  }
  EXPECT_TRUE(fs::exists(dir / "m.xdmf"));
  const auto simplified = runCli("-q simplify " + path("v.h5") + " " + path("m.ply") + " -o " + path("s.drc"));
  ASSERT_EQ(simplified.exitCode, 0) << simplified.output;
  EXPECT_LT(readSurfaceMesh(dir / "s.drc").triangles.size(), ply.triangles.size());
  EXPECT_EQ(runCli("-q verify " + path("v.h5") + " " + path("s.drc")).exitCode, 0);
  // Another extension is refused before any work.
  const auto unknown = runCli("-q extract " + path("v.h5") + " -o " + path("m.txt"));
  EXPECT_EQ(unknown.exitCode, code(ExitCode::kUsage)) << unknown.output;
  EXPECT_NE(unknown.output.find("expected .ply, .drc or .dream3d"), std::string::npos) << unknown.output;
  EXPECT_FALSE(fs::exists(dir / "m.txt"));
}

TEST_F(OutputPaths, AnOutputThatIsAnInputIsRefusedAndTheInputKept) {
  const std::string volume = readBytes(dir / "v.h5"), mesh = readBytes(dir / "m.ply");
  const auto extract = runCli("-q extract " + path("v.h5") + " -o " + path("v.h5"));
  EXPECT_EQ(extract.exitCode, code(ExitCode::kUsage)) << extract.output;  // not a mesh extension
  fs::create_symlink(dir / "m.ply", dir / "link.ply");
  const auto simplify = runCli("-q simplify " + path("v.h5") + " " + path("m.ply") + " -o " + path("link.ply"));
  EXPECT_EQ(simplify.exitCode, code(ExitCode::kUsage)) << simplify.output;
  EXPECT_NE(simplify.output.find("is the input"), std::string::npos) << simplify.output;
  const auto verify = runCli("-q verify " + path("v.h5") + " " + path("m.ply") + " --json " + path("m.ply"));
  EXPECT_EQ(verify.exitCode, code(ExitCode::kUsage)) << verify.output;
  EXPECT_EQ(readBytes(dir / "v.h5"), volume);
  EXPECT_EQ(readBytes(dir / "m.ply"), mesh);
}

TEST_F(OutputPaths, AMissingFolderStopsBeforeAnyWorkAndWritesNothing) {
  const std::string simplify = "-q simplify " + path("v.h5") + " " + path("m.ply");
  const auto noFolder = runCli(simplify + " -o " + path("nodir/s.ply"));
  EXPECT_EQ(noFolder.exitCode, code(ExitCode::kResources)) << noFolder.output;
  EXPECT_NE(noFolder.output.find("does not exist"), std::string::npos) << noFolder.output;
  // A bad secondary output keeps the main one from being written too.
  const auto badReport = runCli(simplify + " -o " + path("s.ply") + " --report-json " + path("nodir/r.json"));
  EXPECT_EQ(badReport.exitCode, code(ExitCode::kResources)) << badReport.output;
  EXPECT_FALSE(fs::exists(dir / "s.ply"));
  const auto badFacets =
      runCli("-q extract " + path("v.h5") + " -o " + path("e.ply") + " --facets " + path("nodir/f.csv"));
  EXPECT_EQ(badFacets.exitCode, code(ExitCode::kResources)) << badFacets.output;
  EXPECT_FALSE(fs::exists(dir / "e.ply"));
  const auto folder = runCli(simplify + " -o " + dir.path().string());
  EXPECT_EQ(folder.exitCode, code(ExitCode::kUsage)) << folder.output;
}

// What simplify would make worse: a mesh that is not a closed surface is
// refused with the file's own triangle numbers, before any work.
TEST_F(OutputPaths, SimplifyRefusesAnOpenOrDegenerateInputMesh) {
  SurfaceMesh mesh = readPlyMesh(dir / "m.ply");
  SurfaceMesh open = mesh;
  open.triangles.pop_back();
  open.triangleLabels.pop_back();
  writePlyMesh(dir / "open.ply", open, {});
  const auto refusedOpen = runCli("-q simplify " + path("v.h5") + " " + path("open.ply") + " -o " + path("o.ply"));
  EXPECT_EQ(refusedOpen.exitCode, code(ExitCode::kInputData)) << refusedOpen.output;
  EXPECT_NE(refusedOpen.output.find("3 open edges"), std::string::npos) << refusedOpen.output;
  SurfaceMesh degenerate = mesh;
  const size_t last = degenerate.triangles.size() - 1;
  degenerate.triangles[last][2] = degenerate.triangles[last][0];
  writePlyMesh(dir / "degenerate.ply", degenerate, {});
  const auto refusedDegenerate =
      runCli("-q simplify " + path("v.h5") + " " + path("degenerate.ply") + " -o " + path("o.ply"));
  EXPECT_EQ(refusedDegenerate.exitCode, code(ExitCode::kInputData)) << refusedDegenerate.output;
  EXPECT_NE(refusedDegenerate.output.find("(first: triangle " + std::to_string(last) + ")"), std::string::npos)
      << refusedDegenerate.output;
  EXPECT_FALSE(fs::exists(dir / "o.ply"));
}

TEST_F(OutputPaths, GlobalFlagsAlsoFollowTheCommand) {
  const auto quiet = runCli("verify " + path("v.h5") + " " + path("m.ply") + " -q --no-progress");
  EXPECT_EQ(quiet.exitCode, 0) << quiet.output;
}

}  // namespace
}  // namespace grainmesh
