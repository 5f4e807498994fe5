// `grainmesh verify` on files: pass, fail (exit code 6) and the JSON report.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "grainmesh/io/ply_mesh.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::runCli;
using testing::ScratchDir;

TEST(CmdVerify, PassesExtractedSphereAndFailsAShiftedOne) {
  ScratchDir dir;
  const std::string volume = (dir / "ball.h5").string(), mesh = (dir / "ball.ply").string();
  ASSERT_EQ(runCli("synth sphere --size 16x16x16 --no-optical -o " + volume).exitCode, 0);
  ASSERT_EQ(runCli("extract " + volume + " -o " + mesh).exitCode, 0);
  const std::string json = (dir / "report.json").string();
  const auto pass = runCli("verify " + volume + " " + mesh + " --json " + json + " --reference " + mesh);
  EXPECT_EQ(pass.exitCode, 0) << pass.output;
  EXPECT_NE(pass.output.find("PASS"), std::string::npos);
  std::ifstream stream(json);
  const auto report = nlohmann::json::parse(stream);
  EXPECT_TRUE(report["passed"].get<bool>());
  EXPECT_EQ(report["separation"]["violations"].get<int64_t>(), 0);
  EXPECT_EQ(report["separation"]["checked_voxels"].get<int64_t>(), 18 * 18 * 18);
  EXPECT_NEAR(report["hausdorff"]["max"].get<double>(), 0.0, 1e-12);

  // Shift every vertex by 0.6 voxels in x: voxel centres change sides.
  SurfaceMesh shifted = readPlyMesh(mesh);
  for (Vec3& p : shifted.vertices) p[0] += 0.6;
  const std::string bad = (dir / "shifted.ply").string();
  writePlyMesh(bad, shifted);
  const auto fail = runCli("verify " + volume + " " + bad + " --max-list 3");
  EXPECT_EQ(fail.exitCode, 6) << fail.output;
  EXPECT_NE(fail.output.find("FAIL"), std::string::npos);
  EXPECT_NE(fail.output.find("voxel separation violations"), std::string::npos);
}

TEST(CmdVerify, MissingInputsAreInputErrors) {
  ScratchDir dir;
  const auto result = runCli("verify " + (dir / "none.h5").string() + " " + (dir / "none.ply").string());
  EXPECT_EQ(result.exitCode, 3) << result.output;
}

}  // namespace
}  // namespace grainmesh
