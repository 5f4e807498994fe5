#include "grainmesh/mesh/position_grid.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/draco_mesh.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/mesh_io.hpp"
#include "grainmesh/verify/verify_mesh.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

bool isFloat32(double x) { return static_cast<double>(static_cast<float>(x)) == x; }

// Random labels (4 regions, every voxel drawn alone) on a spacing and origin
// that no binary fraction represents: the most triple lines and quad points
// per voxel, and every lattice point off the grid.
MemoryVolume noiseVolume(int64_t n, uint32_t seed) {
  VolumeHeader header;
  header.dims = {n, n - 1, n - 2};
  for (int32_t z = 0; z < header.dims.nz; ++z) header.knownSlices.push_back(z);
  header.spacing = {0.3, 0.37, 0.21};
  header.origin = {12.7, -4.1, 0.35};
  MemoryVolume volume(header);
  std::mt19937 random(seed);
  for (int64_t z = 0; z < header.dims.nz; ++z)
    for (int64_t y = 0; y < header.dims.ny; ++y)
      for (int64_t x = 0; x < header.dims.nx; ++x) volume.label(x, y, z) = static_cast<int32_t>(random() % 4);
  return volume;
}

// The padded volume's box, as the run takes it (positionGridFromConfig).
std::pair<Vec3, Vec3> paddedBox(const VolumeHeader& header) {
  const std::array<int64_t, 3> counts{header.dims.nx, header.dims.ny, header.dims.nz};
  Vec3 lo{}, hi{};
  for (int k = 0; k < 3; ++k) {
    lo[k] = header.origin[k] - header.spacing[k];
    hi[k] = header.origin[k] + header.spacing[k] * static_cast<double>(counts[k]);
  }
  return {lo, hi};
}

TEST(PositionGrid, Float32AndAnyDoubleKinds) {
  const Vec3 p{0.1, -1.0 / 3.0, 1e6 + 0.3};
  EXPECT_EQ(PositionGrid{}.snapped(p), roundedToFloat32(p));
  EXPECT_EQ(PositionGrid{.kind = PositionGrid::Kind::kAnyDouble}.snapped(p), p);
}

TEST(PositionGrid, DracoGridIsAPowerOfTwoStepOfFloat32PointsCoveringTheBox) {
  const Vec3 lo{-3.3, 10.1, 0.7}, hi{50.2, 17.0, 9.9};
  EXPECT_THROW(dracoGridCovering(lo, hi, 1), ConfigError);  // two points cannot straddle 0 and 50.2
  for (int bits : {2, 8, 16, 20, 24}) {
    const PositionGrid grid = dracoGridCovering(lo, hi, bits);
    int exponent = 0;
    EXPECT_EQ(std::frexp(grid.step, &exponent), 0.5) << bits;
    const double last = std::ldexp(1.0, grid.bits) - 1;
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(std::fmod(grid.origin[k], grid.step), 0.0);
      EXPECT_LE(grid.origin[k], lo[k]);
      EXPECT_GE(grid.origin[k] + last * grid.step, hi[k]);
      EXPECT_TRUE(isFloat32(grid.origin[k]) && isFloat32(grid.origin[k] + last * grid.step));
    }
    if (bits <= 20) {
      // Half the step would not span the box's largest side (53.5).
      EXPECT_EQ(grid.bits, bits);
      EXPECT_LT((last * grid.step / 2), 53.5 + grid.step) << bits;
    } else {
      // Near 2^24 steps of 50.2 the float32 limit takes over: the finest
      // grid with at most that many bits, no coarser than 20 bits give.
      EXPECT_LE(grid.bits, bits);
      EXPECT_LE(grid.step, dracoGridCovering(lo, hi, 20).step);
    }
    EXPECT_TRUE(isFloat32(grid.range()));
    std::mt19937 random(bits);
    std::uniform_real_distribution<double> unit(0, 1);
    for (int i = 0; i < 1000; ++i) {
      Vec3 p{};
      for (int k = 0; k < 3; ++k) p[k] = lo[k] + unit(random) * (hi[k] - lo[k]);
      const Vec3 s = grid.snapped(p);
      EXPECT_EQ(grid.snapped(s), s);
      for (int k = 0; k < 3; ++k) {
        EXPECT_LE(std::abs(s[k] - p[k]), grid.step / 2);
        EXPECT_TRUE(isFloat32(s[k]));
      }
    }
  }
  // Outside the box a position clamps to the grid's edge.
  const PositionGrid grid = dracoGridCovering(lo, hi, 10);
  EXPECT_EQ(grid.snapped({-1e9, 12, 1})[0], grid.origin[0]);
}

TEST(PositionGrid, FarOriginCoarsensTheStepToKeepFloat32Points) {
  // 1 unit wide at 1e6: float32 steps there are 1/16, and 1/8 beyond 2^20,
  // which 2^20 - 1 grid steps of 1/16 from 1e6 would reach: fewer bits.
  const PositionGrid grid = dracoGridCovering({1e6, 0, 0}, {1e6 + 1, 1, 1}, 20);
  EXPECT_EQ(grid.step, 1.0 / 16);
  EXPECT_LT(grid.bits, 20);
  EXPECT_TRUE(isFloat32(grid.snapped({1e6 + 0.3, 0.3, 0.3})[0]));
}

TEST(PositionGrid, BadBitsOrBoxAreConfigErrors) {
  EXPECT_THROW(dracoGridCovering({0, 0, 0}, {1, 1, 1}, 0), ConfigError);
  EXPECT_THROW(dracoGridCovering({0, 0, 0}, {1, 1, 1}, 25), ConfigError);
  EXPECT_THROW(dracoGridCovering({0, 0, 0}, {1, -1, 1}, 10), ConfigError);
  EXPECT_THROW(dracoGridCovering({0, 0, 0}, {1, NAN, 1}, 10), ConfigError);
  EXPECT_EQ(dracoGridBitsFor({0, 0, 0}, {100, 1, 1}, 1.0 / 1024), 17);  // 102400 steps
  EXPECT_EQ(dracoGridBitsFor({0, 0, 0}, {1e5, 1, 1}, 1e-6), 0);
}

// A surface snapped to a grid is stored by Draco on exactly that grid:
// every decoded position is the surface's own, in one file or in parts.
TEST(PositionGrid, DracoFileOnTheGridDecodesToTheSurfacesOwnPositions) {
  MemoryVolume volume = noiseVolume(9, 3);
  const auto [lo, hi] = paddedBox(volume.header());
  ExtractOptions options;
  options.positions = dracoGridCovering(lo, hi, 12);
  const SurfaceMesh mesh = extractMidpointSurface(volume, options).mesh;
  testing::ScratchDir dir;
  for (int64_t perFile : {int64_t{0}, static_cast<int64_t>(mesh.triangles.size() / 3 + 1)}) {
    DracoWriteOptions write;
    write.grid = options.positions;
    write.maxTrianglesPerFile = perFile;
    writeDracoMesh(dir.path() / "s.drc", mesh, write);
    const SurfaceMesh decoded = readSurfaceMesh(dir.path() / "s.drc");
    std::vector<Vec3> expected = mesh.vertices, found = decoded.vertices;
    std::sort(expected.begin(), expected.end());
    std::sort(found.begin(), found.end());
    EXPECT_EQ(found, expected) << perFile;
    EXPECT_EQ(decoded.triangles.size(), mesh.triangles.size());
  }
  // A surface off the grid is refused, not written lossily.
  DracoWriteOptions write;
  write.grid = dracoGridCovering(lo, hi, 8);
  EXPECT_THROW(writeDracoMesh(dir.path() / "t.drc", mesh, write), Error);
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "t.drc"));
}

// The run's coarsest grid (a step of 1/256 of the smallest spacing) keeps the
// midpoint surface of dense random labels a correct separating surface. (On
// these volumes steps up to 1/4 of the spacing still do; 1/2 gives
// intersecting triangles.)
TEST(PositionGrid, MidpointSurfaceSnappedToTheCoarsestGridStillSeparates) {
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    MemoryVolume volume = noiseVolume(14, seed);
    const auto [lo, hi] = paddedBox(volume.header());
    const double step = 0.21 / 256;
    const int bits = dracoGridBitsFor(lo, hi, step);
    ASSERT_GT(bits, 0);
    ExtractOptions options;
    options.positions = dracoGridCovering(lo, hi, bits);
    const SurfaceMesh mesh = extractMidpointSurface(volume, options).mesh;
    const VerifyReport report = verifyMesh(volume, mesh, VerifyOptions{});
    EXPECT_EQ(report.separation.violations, 0) << seed;
    EXPECT_EQ(report.mesh.intersections.intersectingPairs, 0) << seed;
    EXPECT_TRUE(report.passed()) << formatVerifySummary(report);
  }
}

}  // namespace
}  // namespace grainmesh
