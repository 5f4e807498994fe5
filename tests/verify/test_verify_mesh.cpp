// The verifier end to end on hand-made meshes with hand-computed
// expectations, and on extracted midpoint surfaces.
#include "grainmesh/verify/verify_mesh.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <nlohmann/json.hpp>

#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/volume/synth.hpp"
#include "verify/verify_fixtures.hpp"

namespace grainmesh {
namespace {

using testing::blockSurface;
using testing::makeVolume;
using testing::voxelSplits;

// Volume 8 x 7 x 6 of label 0 with a block of label 1 at x 2..4, y 2..3, z 1..3.
bool inBlock(int64_t x, int64_t y, int64_t z) { return x >= 2 && x <= 4 && y >= 2 && y <= 3 && z >= 1 && z <= 3; }

MemoryVolume blockVolume() {
  return makeVolume({8, 7, 6}, [](int64_t x, int64_t y, int64_t z) { return inBlock(x, y, z) ? 1 : 0; });
}

// The exact surface of blockVolume: faces on the half-voxel planes.
SurfaceMesh blockMesh() {
  const std::array<std::vector<double>, 3> splits{voxelSplits(8), voxelSplits(7), voxelSplits(6)};
  return blockSurface(splits, [&](int i, int j, int k) {
    // Block centre coordinates decide the label.
    const double x = 0.5 * (splits[0][i] + splits[0][i + 1]), y = 0.5 * (splits[1][j] + splits[1][j + 1]),
                 z = 0.5 * (splits[2][k] + splits[2][k + 1]);
    return inBlock(std::lround(x), std::lround(y), std::lround(z)) ? 1 : 0;
  });
}

TEST(VerifyMesh, CorrectBoxAroundBlockPasses) {
  MemoryVolume volume = blockVolume();
  const SurfaceMesh mesh = blockMesh();
  const VerifyReport report = verifyMesh(volume, mesh, {});
  EXPECT_TRUE(report.passed()) << formatVerifySummary(report);
  EXPECT_EQ(report.separation.checkedVoxels, 10 * 9 * 8);  // with one padding layer
  EXPECT_EQ(report.separation.violations, 0);
  EXPECT_EQ(report.mesh.intersections.intersectingPairs, 0);
  EXPECT_EQ(report.facets, 2);  // block|background and background|void
  EXPECT_EQ(report.boundaryEdges, 0);
  EXPECT_EQ(report.mesh.edges.openEdges + report.mesh.edges.nonManifoldEdges + report.mesh.edges.windingErrors, 0);
  // Outer box 8x7, 8x6, 7x6 quads on two sides each, block 3x2, 3x3, 2x3 quads.
  EXPECT_EQ(report.triangles, 2 * 2 * (8 * 7 + 8 * 6 + 7 * 6) + 2 * 2 * (3 * 2 + 3 * 3 + 2 * 3));
}

TEST(VerifyMesh, CatchesShrunkBall) {
  // Label 1 where |v - (6,6,6)|^2 <= 20; the mesh ball has radius^2 12.5 and
  // its faces stay outside radius^2 12, so exactly the voxels with squared
  // distance 13..20 are outside it: 24+48+6+48+36+24+24 = 210 (no lattice
  // points at 15).
  MemoryVolume volume = makeVolume({13, 13, 13}, [](int64_t x, int64_t y, int64_t z) {
    const int64_t d = (x - 6) * (x - 6) + (y - 6) * (y - 6) + (z - 6) * (z - 6);
    return d <= 20 ? 1 : 0;
  });
  SurfaceMesh mesh = blockSurface({voxelSplits(13), voxelSplits(13), voxelSplits(13)}, [](int, int, int) { return 0; });
  const size_t firstBallTriangle = mesh.triangles.size();
  testing::appendIcosphere(mesh, {6, 6, 6}, std::sqrt(12.5), 3, 0, 1);
  // Precondition of the count: every ball face plane is farther than sqrt(12).
  for (size_t t = firstBallTriangle; t < mesh.triangles.size(); ++t) {
    const auto& v = mesh.triangles[t];
    Vec3 a = mesh.vertices[v[0]], b = mesh.vertices[v[1]], c = mesh.vertices[v[2]];
    Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    Vec3 n{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    const double norm = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    const double distance = std::fabs(n[0] * (a[0] - 6) + n[1] * (a[1] - 6) + n[2] * (a[2] - 6)) / norm;
    ASSERT_GT(distance, std::sqrt(12.0) + 0.01);
  }
  VerifyOptions options;
  options.maxListed = 1000;
  const VerifyReport report = verifyMesh(volume, mesh, options);
  EXPECT_FALSE(report.passed());
  EXPECT_EQ(report.separation.violations, 210);
  ASSERT_EQ(report.separation.listed.size(), 210u);
  for (const SeparationViolation& v : report.separation.listed) {
    const int64_t d = (v.voxel[0] - 6) * (v.voxel[0] - 6) + (v.voxel[1] - 6) * (v.voxel[1] - 6) +
                      (v.voxel[2] - 6) * (v.voxel[2] - 6);
    EXPECT_TRUE(d >= 13 && d <= 20) << d;
    EXPECT_EQ(v.expectedLabel, 1);
    EXPECT_EQ(v.seenLabel, 0);
  }
  // The mesh itself is sound: only the separation fails.
  EXPECT_EQ(report.mesh.intersections.intersectingPairs, 0);
  EXPECT_EQ(report.mesh.edges.windingErrors + report.mesh.edges.openEdges + report.mesh.edges.nonManifoldEdges, 0);
  EXPECT_EQ(report.facets, 2);

  // The same ball at radius^2 20.5 (faces beyond radius^2 20, vertices inside 21) passes.
  SurfaceMesh exact = blockSurface({voxelSplits(13), voxelSplits(13), voxelSplits(13)}, [](int, int, int) { return 0; });
  testing::appendIcosphere(exact, {6, 6, 6}, std::sqrt(20.5), 4, 0, 1);
  const VerifyReport good = verifyMesh(volume, exact, {});
  EXPECT_EQ(good.separation.violations, 0) << formatVerifySummary(good);
  EXPECT_TRUE(good.passed());
}

TEST(VerifyMesh, CatchesFlippedWinding) {
  MemoryVolume volume = blockVolume();
  SurfaceMesh mesh = blockMesh();
  std::swap(mesh.triangles[5][1], mesh.triangles[5][2]);
  const VerifyReport report = verifyMesh(volume, mesh, {});
  EXPECT_FALSE(report.passed());
  EXPECT_EQ(report.mesh.edges.windingErrors, 3);  // the flipped triangle's three edges
  EXPECT_EQ(report.mesh.edges.openEdges, 0);
  EXPECT_EQ(report.mesh.intersections.intersectingPairs, 0);
}

TEST(VerifyMesh, CatchesMovedVertexAcrossVoxelCentre) {
  // Block faces split at y = 3 and z = 3 give a vertex at (4.5, 3, 3) inside
  // the face x = 4.5 (quads 2.5 wide). Moved to x = 5.2, its tent covers
  // voxel centre (5, 3, 3) (height 5.2) but no other: one voxel away the
  // tent is at most 4.5 + 0.7 * 0.6 = 4.92.
  MemoryVolume volume = makeVolume({8, 7, 7}, [](int64_t x, int64_t y, int64_t z) {
    return x >= 2 && x <= 4 && y >= 1 && y <= 5 && z >= 1 && z <= 5 ? 1 : 0;
  });
  const std::array<std::vector<double>, 3> splits{voxelSplits(8), voxelSplits(7, {3.0}), voxelSplits(7, {3.0})};
  SurfaceMesh mesh = blockSurface(splits, [&](int i, int j, int k) {
    const double x = 0.5 * (splits[0][i] + splits[0][i + 1]), y = 0.5 * (splits[1][j] + splits[1][j + 1]),
                 z = 0.5 * (splits[2][k] + splits[2][k + 1]);
    return x > 1.5 && x < 4.5 && y > 0.5 && y < 5.5 && z > 0.5 && z < 5.5 ? 1 : 0;
  });
  {
    const VerifyReport before = verifyMesh(volume, mesh, {});
    ASSERT_TRUE(before.passed()) << formatVerifySummary(before);
  }
  int moved = 0;
  for (Vec3& p : mesh.vertices) {
    if (p == Vec3{4.5, 3.0, 3.0}) {
      p[0] = 5.2;
      ++moved;
    }
  }
  ASSERT_EQ(moved, 1);
  const VerifyReport report = verifyMesh(volume, mesh, {});
  EXPECT_FALSE(report.passed());
  ASSERT_EQ(report.separation.violations, 1);
  const SeparationViolation& violation = report.separation.listed.at(0);
  EXPECT_EQ(violation.voxel, (std::array<int64_t, 3>{5, 3, 3}));
  EXPECT_EQ(violation.expectedLabel, 0);
  EXPECT_EQ(violation.seenLabel, 1);
  EXPECT_EQ(report.mesh.intersections.intersectingPairs, 0);
}

TEST(VerifyMesh, CatchesIntersectingTriangles) {
  // A second, closed block surface (labels 0|2) pushed through the first.
  MemoryVolume volume = blockVolume();
  SurfaceMesh mesh = blockMesh();
  const SurfaceMesh intruder = blockSurface({std::vector<double>{3.9, 5.1}, std::vector<double>{2.1, 2.4},
                                             std::vector<double>{1.6, 1.9}},
                                            [](int, int, int) { return 2; });
  const auto base = static_cast<int32_t>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), intruder.vertices.begin(), intruder.vertices.end());
  for (size_t t = 0; t < intruder.triangles.size(); ++t) {
    const auto& v = intruder.triangles[t];
    mesh.triangles.push_back({base + v[0], base + v[1], base + v[2]});
    // The intruder's outside is void (-1) in blockSurface; relabel it 0|2.
    mesh.triangleLabels.push_back({0, 2});
  }
  const VerifyReport report = verifyMesh(volume, mesh, {});
  EXPECT_FALSE(report.passed());
  // The intruder crosses the plane x = 4.5 in y 2.1..2.4, z 1.6..1.9: inside
  // the block's unit quad y, z in 1.5..2.5 and below its diagonal z = y, so in
  // one block triangle. Each of the intruder's four side faces crosses there
  // with both of its triangles: 8 pairs.
  const auto blockTriangles = static_cast<int32_t>(blockMesh().triangles.size());
  EXPECT_EQ(report.mesh.intersections.intersectingPairs, 8);
  for (const TrianglePair& pair : report.mesh.intersections.listed) {
    EXPECT_LT(pair.first, blockTriangles);
    EXPECT_GE(pair.second, blockTriangles);
    for (int32_t v : mesh.triangles[pair.first]) EXPECT_EQ(mesh.vertices[v][0], 4.5);
    EXPECT_EQ(pair.first, report.mesh.intersections.listed[0].first);  // the same block triangle
  }
}

TEST(VerifyMesh, CatchesDegenerateTriangleAndOpenBorder) {
  MemoryVolume volume = blockVolume();
  {
    SurfaceMesh mesh = blockMesh();
    mesh.triangles.push_back({0, 0, 1});
    mesh.triangleLabels.push_back({0, 1});
    const VerifyReport report = verifyMesh(volume, mesh, {});
    EXPECT_FALSE(report.passed());
    EXPECT_EQ(report.mesh.degenerateTriangles, 1);
    EXPECT_EQ(report.mesh.listedDegenerate.at(0), static_cast<int32_t>(mesh.triangles.size() - 1));
  }
  {
    SurfaceMesh mesh = blockMesh();
    mesh.triangles.erase(mesh.triangles.begin() + 7);
    mesh.triangleLabels.erase(mesh.triangleLabels.begin() + 7);
    const VerifyReport report = verifyMesh(volume, mesh, {});
    EXPECT_FALSE(report.passed());
    EXPECT_EQ(report.mesh.edges.openEdges, 3);
    EXPECT_EQ(report.mesh.degenerateTriangles, 0);
  }
}

TEST(VerifyMesh, SkipsUnknownVoxelsAndChecksPadding) {
  MemoryVolume volume = blockVolume();
  for (int64_t y = 0; y < 7; ++y) {
    for (int64_t x = 0; x < 8; ++x) volume.label(x, y, 2) = kUnknownLabel;
  }
  VerifyOptions options;
  options.separation.paddingVoxels = 2;
  const VerifyReport report = verifyMesh(volume, blockMesh(), options);
  EXPECT_TRUE(report.passed());
  EXPECT_EQ(report.separation.unknownVoxels, 8 * 7);
  EXPECT_EQ(report.separation.checkedVoxels, 12 * 11 * 10 - 8 * 7);
  // Without the block's surface, exactly the block voxels outside the
  // unknown slice (3 x 2 x 3 - 3 x 2) see the background.
  SurfaceMesh outerOnly = blockMesh();
  SurfaceMesh filtered;
  filtered.vertices = outerOnly.vertices;
  for (size_t t = 0; t < outerOnly.triangles.size(); ++t) {
    if (outerOnly.triangleLabels[t][0] == kVoidLabel) {
      filtered.triangles.push_back(outerOnly.triangles[t]);
      filtered.triangleLabels.push_back(outerOnly.triangleLabels[t]);
    }
  }
  const VerifyReport missing = verifyMesh(volume, filtered, {});
  EXPECT_EQ(missing.separation.violations, 3 * 2 * 3 - 3 * 2);
  // An outer surface one voxel too large puts the padding layer inside the
  // volume's region: 10 x 9 x 8 - 8 x 7 x 6 = 384 padding voxels.
  const std::array<std::vector<double>, 3> wide{std::vector<double>{-1.5, 8.5}, std::vector<double>{-1.5, 7.5},
                                                std::vector<double>{-1.5, 6.5}};
  SurfaceMesh tooLarge = testing::blockSurface(wide, [](int, int, int) { return 0; });
  SurfaceMesh block = blockMesh();
  const auto base = static_cast<int32_t>(tooLarge.vertices.size());
  tooLarge.vertices.insert(tooLarge.vertices.end(), block.vertices.begin(), block.vertices.end());
  for (size_t t = 0; t < block.triangles.size(); ++t) {
    if (block.triangleLabels[t][0] != 0) continue;
    const auto& v = block.triangles[t];
    tooLarge.triangles.push_back({base + v[0], base + v[1], base + v[2]});
    tooLarge.triangleLabels.push_back(block.triangleLabels[t]);
  }
  MemoryVolume plain = blockVolume();
  const VerifyReport padded = verifyMesh(plain, tooLarge, {});
  EXPECT_EQ(padded.separation.violations, 10 * 9 * 8 - 8 * 7 * 6);
  for (const SeparationViolation& v : padded.separation.listed) {
    EXPECT_EQ(v.expectedLabel, kVoidLabel);
    EXPECT_EQ(v.seenLabel, 0);
  }
}

TEST(VerifyMesh, JsonReportHasTheCounts) {
  MemoryVolume volume = blockVolume();
  SurfaceMesh mesh = blockMesh();
  std::swap(mesh.triangles[0][1], mesh.triangles[0][2]);
  VerifyOptions options;
  const SurfaceMesh reference = blockMesh();
  options.reference = &reference;
  const VerifyReport report = verifyMesh(volume, mesh, options);
  const auto json = nlohmann::json::parse(verifyReportToJson(report));
  EXPECT_FALSE(json["passed"].get<bool>());
  EXPECT_EQ(json["edges"]["winding_errors"].get<int64_t>(), 3);
  EXPECT_EQ(json["mesh"]["triangles"].get<int64_t>(), static_cast<int64_t>(mesh.triangles.size()));
  EXPECT_EQ(json["separation"]["violations"].get<int64_t>(), report.separation.violations);
  EXPECT_EQ(json["quality"]["min_angle_histogram"].size(), 12u);
  EXPECT_NEAR(json["hausdorff"]["max"].get<double>(), 0.0, 1e-12);  // same geometry
  EXPECT_FALSE(json["failures"].empty());
}

TEST(VerifyMesh, ReportIsIdenticalForAnyThreadCount) {
  MemoryVolume volume = makeVolume({13, 13, 13}, [](int64_t x, int64_t y, int64_t z) {
    return (x - 6) * (x - 6) + (y - 6) * (y - 6) + (z - 6) * (z - 6) <= 20 ? 1 : 0;
  });
  SurfaceMesh mesh = blockSurface({voxelSplits(13), voxelSplits(13), voxelSplits(13)}, [](int, int, int) { return 0; });
  testing::appendIcosphere(mesh, {6.2, 5.9, 6.1}, 3.3, 3, 0, 1);
  VerifyOptions options;
  options.maxListed = 50;
  std::string serial, parallel;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    VerifyReport report = verifyMesh(volume, mesh, options);
    report.timings = {};
    report.separation.seconds = 0;
    serial = verifyReportToJson(report);
  }
  VerifyReport report = verifyMesh(volume, mesh, options);
  report.timings = {};
  report.separation.seconds = 0;
  parallel = verifyReportToJson(report);
  EXPECT_EQ(serial, parallel);
  EXPECT_GT(report.separation.violations, 0);
}

// Midpoint surfaces of the synthetic volumes separate their voxels exactly.
void expectMidpointSurfaceVerifies(const SynthOptions& synth) {
  MemoryVolume volume(synthHeader(synth));
  synthesize(synth, volume, nullptr);
  const ExtractResult extracted = extractMidpointSurface(volume);
  const VerifyReport report = verifyMesh(volume, extracted.mesh, {});
  EXPECT_TRUE(report.passed()) << formatVerifySummary(report);
  EXPECT_EQ(report.separation.violations, 0);
  EXPECT_EQ(report.mesh.intersections.intersectingPairs, 0);
  EXPECT_EQ(report.separation.unresolvedVoxels, 0);
}

TEST(VerifyMesh, MidpointSurfacesOfSynthVolumesVerify) {
  SynthOptions sphere{.shape = SynthShape::kSphere, .dims = {20, 20, 20}, .optical = false};
  expectMidpointSurfaceVerifies(sphere);
  SynthOptions boxes{.shape = SynthShape::kSphereBoxes, .dims = {24, 24, 24}, .optical = false};
  expectMidpointSurfaceVerifies(boxes);
  SynthOptions voronoi{.shape = SynthShape::kVoronoi, .dims = {24, 20, 16}, .grains = 30, .optical = false};
  expectMidpointSurfaceVerifies(voronoi);
  SynthOptions anisotropic{.shape = SynthShape::kVoronoi,
                           .dims = {20, 16, 10},
                           .grains = 12,
                           .spacing = {0.4, 0.4, 1.25},
                           .optical = false};
  expectMidpointSurfaceVerifies(anisotropic);
}

}  // namespace
}  // namespace grainmesh
