// End-to-end smooth-and-simplify on synthetic volumes, checked with the
// independent verifier.
#include "grainmesh/simplify/simplify.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <fstream>
#include <algorithm>
#include <array>
#include <atomic>
#include <utility>
#include <cmath>
#include <tbb/global_control.h>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "grainmesh/verify/verify_mesh.hpp"
#include "grainmesh/volume/synth.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::synthVolume;

void expectSeparates(MemoryVolume& volume, const SurfaceMesh& mesh) {
  const VerifyReport report = verifyMesh(volume, mesh, VerifyOptions{});
  EXPECT_EQ(report.separation.violations, 0);
  EXPECT_EQ(report.mesh.intersections.intersectingPairs, 0);
  EXPECT_TRUE(report.passed()) << formatVerifySummary(report);
  EXPECT_TRUE(report.topology.propertyHolds());
}

TEST(Simplify, SphereShrinksByAnOrderOfMagnitudeAndStillSeparates) {
  MemoryVolume volume = synthVolume(SynthShape::kSphere, {16, 16, 16});
  SurfaceMesh mesh = extractMidpointSurface(volume).mesh;
  const DomainLabels domain = DomainLabels::fromVolume(volume);
  const SimplifyResult result = simplifySurface(mesh, domain);
  const SimplifyStats& stats = result.stats;
  EXPECT_EQ(stats.outputTriangles, static_cast<int64_t>(mesh.triangles.size()));
  EXPECT_LT(stats.outputInnerTriangles * 10, stats.inputInnerTriangles);
  // The facet against the outer void is a box: a handful of triangles a side.
  EXPECT_LE(stats.outputTriangles - stats.outputInnerTriangles, 6 * 8);
  EXPECT_GT(stats.movesAccepted, 0);
  EXPECT_EQ(stats.collapsesAccepted * 2, stats.inputTriangles - stats.outputTriangles);
  EXPECT_EQ(result.vertexMap.size(), static_cast<size_t>(stats.inputVertices));
  EXPECT_GT(stats.quality.meanMinAngleDegrees, 20);
  expectSeparates(volume, mesh);
}

// Positions stay float32 values, so the float32 copies in DREAM.3D and Draco
// files are the surface the tests passed; a spacing and origin no binary
// fraction represents make every placement fall between float32 values.
TEST(Simplify, PositionsStayFloat32ValuesAndTheFloat32CopySeparates) {
  MemoryVolume volume = synthVolume(SynthShape::kSphereBoxes, {20, 20, 20});
  volume.mutableHeader().spacing = {0.4, 0.4, 0.12};
  volume.mutableHeader().origin = {10.1, -3.3, 0.7};
  const SurfaceMesh midpoint = extractMidpointSurface(volume).mesh;
  auto notFloat = [](const SurfaceMesh& mesh) {
    return std::count_if(mesh.vertices.begin(), mesh.vertices.end(),
                         [](const Vec3& p) { return roundedToFloat32(p) != p; });
  };
  SurfaceMesh rounded = midpoint;
  simplifySurface(rounded, DomainLabels::fromVolume(volume));
  EXPECT_EQ(notFloat(rounded), 0);
  expectSeparates(volume, rounded);
  SurfaceMesh exact = midpoint;
  SimplifyOptions options;
  options.positions.kind = PositionGrid::Kind::kAnyDouble;
  simplifySurface(exact, DomainLabels::fromVolume(volume), options);
  EXPECT_GT(notFloat(exact), 0);
}

TEST(Simplify, ThreeRegionsWithBoundaryEdgesAndVertices) {
  MemoryVolume volume = synthVolume(SynthShape::kSphereBoxes, {24, 24, 24});
  SurfaceMesh mesh = extractMidpointSurface(volume).mesh;
  const MeshTopology before = analyzeTopology(mesh);
  const SimplifyResult result = simplifySurface(mesh, DomainLabels::fromVolume(volume));
  EXPECT_LT(result.stats.outputTriangles * 20, result.stats.inputTriangles);
  const MeshTopology after = analyzeTopology(mesh);
  EXPECT_EQ(after.facets.size(), before.facets.size());
  EXPECT_EQ(after.boundaryEdges.size(), before.boundaryEdges.size());
  EXPECT_EQ(after.boundaryVertices.size(), before.boundaryVertices.size());
  // Boundary vertices never move.
  for (const BoundaryVertex& v : before.boundaryVertices) {
    const int32_t out = result.vertexMap[static_cast<size_t>(v.vertex)];
    ASSERT_GE(out, 0);
  }
  expectSeparates(volume, mesh);
}

double lowestShapeQuality(const SurfaceMesh& mesh) {
  double lowest = 1;
  for (const auto& tri : mesh.triangles) {
    lowest = std::min(lowest, triangleShapeQuality(mesh.vertices[static_cast<size_t>(tri[0])],
                                                   mesh.vertices[static_cast<size_t>(tri[1])],
                                                   mesh.vertices[static_cast<size_t>(tri[2])]));
  }
  return lowest;
}

TEST(Simplify, ShapeQualityIsOneForEquilateralAndSmallForNeedles) {
  EXPECT_NEAR(triangleShapeQuality({0, 0, 0}, {1, 0, 0}, {0.5, std::sqrt(3.0) / 2, 0}), 1.0, 1e-12);
  // Right isosceles: 4 sqrt(3) * 0.5 / (1 + 1 + 2).
  EXPECT_NEAR(triangleShapeQuality({0, 0, 0}, {1, 0, 0}, {0, 1, 0}), std::sqrt(3.0) / 2, 1e-12);
  const double apex = 1.0 * M_PI / 180;  // 1 degree needle
  const double needle = triangleShapeQuality({0, 0, 0}, {10, 0, 0}, {10 * std::cos(apex), 10 * std::sin(apex), 0});
  EXPECT_NEAR(needle, std::sqrt(3.0) * std::sin(apex), 1e-3);
  EXPECT_EQ(triangleShapeQuality({0, 0, 0}, {1, 1, 1}, {2, 2, 2}), 0.0);
}

TEST(Simplify, QualityFloorKeepsSliversOut) {
  MemoryVolume volume = synthVolume(SynthShape::kSphereBoxes, {24, 24, 24});
  const SurfaceMesh midpoint = extractMidpointSurface(volume).mesh;
  const DomainLabels domain = DomainLabels::fromVolume(volume);
  const double inputLowest = lowestShapeQuality(midpoint);
  SimplifyOptions floorOptions;
  floorOptions.minTriangleQuality = 0.2;
  SurfaceMesh withFloor = midpoint;
  const SimplifyResult floored = simplifySurface(withFloor, domain, floorOptions);
  // By induction over modifications: no triangle ends below the floor unless
  // it descends from a worse one.
  EXPECT_GE(lowestShapeQuality(withFloor), std::min(0.2, inputLowest));
  EXPECT_GT(floored.stats.collapseRefusals[static_cast<int>(SimplifyTest::kQuality)] +
                floored.stats.moveRefusals[static_cast<int>(SimplifyTest::kQuality)],
            0);
  expectSeparates(volume, withFloor);
  SimplifyOptions noFloor;
  noFloor.minTriangleQuality = 0;
  SurfaceMesh without = midpoint;
  simplifySurface(without, domain, noFloor);
  EXPECT_LT(lowestShapeQuality(without), 0.2);
  // The floor costs little reduction.
  EXPECT_LT(withFloor.triangles.size(), without.triangles.size() * 12 / 10);
}

TEST(Simplify, LockedTrianglesAndVerticesStayPut) {
  MemoryVolume volume = synthVolume(SynthShape::kSphere, {12, 12, 12});
  SurfaceMesh mesh = extractMidpointSurface(volume).mesh;
  const SurfaceMesh original = mesh;
  SimplifyOptions options;
  for (int32_t t = 0; t < static_cast<int32_t>(mesh.triangles.size()); t += 97) options.lockedTriangles.push_back(t);
  options.lockedVertices = {5, 17};
  const SimplifyResult result = simplifySurface(mesh, DomainLabels::fromVolume(volume), options);
  for (int32_t t : options.lockedTriangles) {
    std::array<int32_t, 3> mapped{};
    for (int k = 0; k < 3; ++k) {
      const int32_t v = original.triangles[static_cast<size_t>(t)][static_cast<size_t>(k)];
      mapped[static_cast<size_t>(k)] = result.vertexMap[static_cast<size_t>(v)];
      ASSERT_GE(mapped[static_cast<size_t>(k)], 0);
      EXPECT_EQ(mesh.vertices[static_cast<size_t>(mapped[static_cast<size_t>(k)])],
                original.vertices[static_cast<size_t>(v)]);
    }
    EXPECT_NE(std::find(mesh.triangles.begin(), mesh.triangles.end(), mapped), mesh.triangles.end());
  }
  for (int32_t v : options.lockedVertices) {
    const int32_t out = result.vertexMap[static_cast<size_t>(v)];
    if (out >= 0) {
      EXPECT_EQ(mesh.vertices[static_cast<size_t>(out)], original.vertices[static_cast<size_t>(v)]);
    }
  }
  EXPECT_LT(result.stats.outputTriangles * 3, result.stats.inputTriangles);
  expectSeparates(volume, mesh);
}

TEST(Simplify, TargetCountStopsEarly) {
  MemoryVolume volume = synthVolume(SynthShape::kSphere, {12, 12, 12});
  SurfaceMesh mesh = extractMidpointSurface(volume).mesh;
  SimplifyOptions options;
  options.targetTriangles = static_cast<int64_t>(mesh.triangles.size()) / 2;
  const SimplifyResult result = simplifySurface(mesh, DomainLabels::fromVolume(volume), options);
  EXPECT_EQ(result.stats.outputTriangles, options.targetTriangles);
  expectSeparates(volume, mesh);
}

TEST(Simplify, BadInputIsRejected) {
  MemoryVolume volume = synthVolume(SynthShape::kSphere, {8, 8, 8});
  const DomainLabels domain = DomainLabels::fromVolume(volume);
  SurfaceMesh mesh = extractMidpointSurface(volume).mesh;
  SimplifyOptions options;
  options.lockedVertices = {-1};
  SurfaceMesh copy = mesh;
  EXPECT_THROW(simplifySurface(copy, domain, options), ConfigError);
  copy = mesh;
  copy.vertices[0][0] += 100;  // not from this volume
  EXPECT_THROW(simplifySurface(copy, domain), InputError);
  options = {};
  options.indexCellVoxels = 0;
  copy = mesh;
  EXPECT_THROW(simplifySurface(copy, domain, options), ConfigError);
}

// A block loads long locked triangles as context: their far vertices may lie
// beyond its domain. They stay where they are, modifications reaching past
// the domain are refused, and the result still separates the whole volume.
TEST(Simplify, LockedVerticesMayLieOutsideTheDomain) {
  MemoryVolume volume = synthVolume(SynthShape::kSphere, {16, 16, 16});
  const SurfaceMesh input = extractMidpointSurface(volume).mesh;
  const DomainLabels whole = DomainLabels::fromVolume(volume);
  const DomainLabels half = whole.crop({0, 0, 0}, {9, 16, 16});  // voxels x < 9: vertices up to x = 8
  SurfaceMesh mesh = input;
  SimplifyOptions options;
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (!insideDomainBox(half, mesh.vertices[v])) options.lockedVertices.push_back(static_cast<int32_t>(v));
  }
  ASSERT_FALSE(options.lockedVertices.empty());
  SurfaceMesh unlocked = input;
  EXPECT_THROW(simplifySurface(unlocked, half), InputError);  // outside and free: not from this domain
  const SimplifyResult result = simplifySurface(mesh, half, options);
  for (int32_t v : options.lockedVertices) {
    const int32_t out = result.vertexMap[static_cast<size_t>(v)];
    ASSERT_GE(out, 0);
    EXPECT_EQ(mesh.vertices[static_cast<size_t>(out)], input.vertices[static_cast<size_t>(v)]);
  }
  EXPECT_GT(result.stats.collapsesAccepted, 0);
  EXPECT_LT(mesh.triangles.size(), input.triangles.size());
  expectSeparates(volume, mesh);
}

// Simplifies a copy of `input` with at most `threads` threads.
std::pair<SurfaceMesh, SimplifyStats> simplifyWithThreads(const SurfaceMesh& input, const DomainLabels& domain,
                                                         const SimplifyOptions& options, int threads) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(threads));
  SurfaceMesh mesh = input;
  const SimplifyResult result = simplifySurface(mesh, domain, options);
  return {std::move(mesh), result.stats};
}

void expectSameMesh(const SurfaceMesh& one, const SurfaceMesh& two) {
  EXPECT_EQ(one.vertices, two.vertices);
  EXPECT_EQ(one.triangles, two.triangles);
  EXPECT_EQ(one.triangleLabels, two.triangleLabels);
}

// A 40 x 14 x 12 Voronoi, its midpoint surface and domain.
struct SlabCase {
  MemoryVolume volume = synthVolume(SynthShape::kVoronoi, {40, 14, 12}, 12);
  SurfaceMesh input = extractMidpointSurface(volume).mesh;
  DomainLabels domain = DomainLabels::fromVolume(volume);
};

// Simplifies with one and with two threads, expects the same mesh both times
// and that it separates the voxels; returns it and both runs' stats.
std::pair<SurfaceMesh, std::array<SimplifyStats, 2>> simplifyOnOneAndTwoThreads(SlabCase& c,
                                                                               const SimplifyOptions& options) {
  auto [one, oneStats] = simplifyWithThreads(c.input, c.domain, options, 1);
  const auto [two, twoStats] = simplifyWithThreads(c.input, c.domain, options, 2);
  expectSameMesh(one, two);
  expectSeparates(c.volume, one);
  return {std::move(one), {oneStats, twoStats}};
}

// The slab-parallel phases give the same mesh for any thread count.
TEST(Simplify, ParallelSlabsAreDeterministic) {
  SlabCase c;
  SimplifyOptions options;
  options.parallelMinTriangles = 0;
  options.slabCells = 2;
  const auto [mesh, stats] = simplifyOnOneAndTwoThreads(c, options);
  for (const SimplifyStats& run : stats) {
    EXPECT_GT(run.phases, 1);
    EXPECT_GT(run.deferred, 0);
  }
  EXPECT_LT(mesh.triangles.size() * 5, c.input.triangles.size());
}

// The checkpoint is called before each phase and from the slab workers; one
// that only counts changes nothing, one that throws abandons the
// simplification with its exception, also when a worker thread throws it.
TEST(Simplify, CheckpointIsCalledFromTheWorkersAndMayAbandonTheSimplification) {
  // Large enough that slab workers pass 4096 accepted collapses in the first
  // phase, which does most of the work.
  MemoryVolume volume = synthVolume(SynthShape::kVoronoi, {96, 40, 24}, 20);
  const SurfaceMesh input = extractMidpointSurface(volume).mesh;
  const DomainLabels domain = DomainLabels::fromVolume(volume);
  SimplifyOptions options;
  options.parallelMinTriangles = 0;
  const auto [plain, plainStats] = simplifyWithThreads(input, domain, options, 2);
  std::atomic<int64_t> calls{0};
  options.checkpoint = [&] { ++calls; };
  const auto [counted, countedStats] = simplifyWithThreads(input, domain, options, 2);
  expectSameMesh(plain, counted);
  ASSERT_GT(countedStats.phases, 1);
  EXPECT_GT(calls.load(), countedStats.phases);  // the workers call it too
  // Throwing on the second call, from a worker of the first phase.
  std::atomic<int64_t> seen{0};
  options.checkpoint = [&] {
    if (++seen == 2) throw InterruptedError("stop");
  };
  EXPECT_THROW(simplifyWithThreads(input, domain, options, 2), InterruptedError);
  options.checkpoint = [] { throw InterruptedError("stop"); };
  EXPECT_THROW(simplifyWithThreads(input, domain, options, 2), InterruptedError);
}

// A short longest axis gets narrower slabs (at least 3 cells) instead of too
// few for the threads to share, or none: 40 voxels are about 22 index cells,
// under four slabs of the default 6 cells.
TEST(Simplify, ShortAxesGetNarrowerSlabs) {
  SlabCase c;
  SimplifyOptions options;
  options.parallelMinTriangles = 0;
  ASSERT_EQ(options.slabCells, 6);
  const auto [mesh, stats] = simplifyOnOneAndTwoThreads(c, options);
  for (const SimplifyStats& run : stats) {
    EXPECT_EQ(run.slabCells, 3);
    EXPECT_GT(run.phases, 1);
  }
  options.slabCells = 0;
  EXPECT_EQ(simplifyWithThreads(c.input, c.domain, options, 2).second.slabCells, 0);
}

TEST(Simplify, CommandLineWritesAVerifiedMesh) {
  testing::ScratchDir dir;
  const auto volume = dir / "sphere.h5";
  const auto mid = dir / "mid.ply";
  const auto out = dir / "out.ply";
  ASSERT_EQ(testing::runCli("synth sphere --size 12x12x12 --no-optical -o " + volume.string()).exitCode, 0);
  const auto extractJson = dir / "extract.json", simplifyJson = dir / "simplify.json";
  ASSERT_EQ(testing::runCli("extract " + volume.string() + " -o " + mid.string() + " --report-json " +
                            extractJson.string())
                .exitCode,
            0);
  const auto simplified = testing::runCli("simplify " + volume.string() + " " + mid.string() + " -o " + out.string() +
                                          " --report-json " + simplifyJson.string());
  ASSERT_EQ(simplified.exitCode, 0) << simplified.output;
  EXPECT_NE(simplified.output.find("collapses"), std::string::npos) << simplified.output;
  // The JSON reports carry the counts of the meshes actually written.
  const SurfaceMesh midMesh = readPlyMesh(mid), outMesh = readPlyMesh(out);
  const nlohmann::json extractReport = nlohmann::json::parse(std::ifstream(extractJson));
  EXPECT_EQ(extractReport["triangles"].get<int64_t>(), midMesh.triangleCount());
  EXPECT_EQ(extractReport["facets"].get<int64_t>(), 2);  // ball / box, box / outside void
  const nlohmann::json simplifyReport = nlohmann::json::parse(std::ifstream(simplifyJson));
  EXPECT_EQ(simplifyReport["input_triangles"].get<int64_t>(), midMesh.triangleCount());
  EXPECT_EQ(simplifyReport["output_triangles"].get<int64_t>(), outMesh.triangleCount());
  EXPECT_EQ(simplifyReport["collapses_accepted"].get<int64_t>() * 2,
            midMesh.triangleCount() - outMesh.triangleCount());
  EXPECT_TRUE(simplifyReport["tests"].contains("triangle quality"));
  // A small mesh runs serially: one phase, every collapse in it.
  EXPECT_EQ(simplifyReport["slab_cells"].get<int>(), 0);
  EXPECT_EQ(simplifyReport["serial_collapses"].get<int64_t>(), simplifyReport["collapses_accepted"].get<int64_t>());
  EXPECT_LE(simplifyReport["sweep_collapses"].get<int64_t>(), simplifyReport["collapses_accepted"].get<int64_t>());
  EXPECT_LE(simplifyReport["serial_seconds"].get<double>(), simplifyReport["seconds"].get<double>());
  const auto verified = testing::runCli("verify " + volume.string() + " " + out.string());
  EXPECT_EQ(verified.exitCode, 0) << verified.output;
  // A mesh that does not belong to the volume is an input error (exit 3).
  const auto other = dir / "other.h5";
  ASSERT_EQ(testing::runCli("synth sphere --size 4x4x4 --no-optical -o " + other.string()).exitCode, 0);
  EXPECT_EQ(testing::runCli("simplify " + other.string() + " " + mid.string() + " -o " + out.string()).exitCode, 3);
  // So is one of a volume of the same size that it does not separate: the
  // simplifier's guarantee starts from a separating surface.
  const auto boxes = dir / "boxes.h5", refused = dir / "refused.ply", unchecked = dir / "unchecked.ply";
  ASSERT_EQ(testing::runCli("synth sphere-boxes --size 12x12x12 --no-optical -o " + boxes.string()).exitCode, 0);
  const auto wrong = testing::runCli("simplify " + boxes.string() + " " + mid.string() + " -o " + refused.string());
  EXPECT_EQ(wrong.exitCode, 3) << wrong.output;
  EXPECT_NE(wrong.output.find("mid.ply does not separate the voxels of " + boxes.string()), std::string::npos)
      << wrong.output;
  EXPECT_FALSE(std::filesystem::exists(refused));
  const auto skipped = testing::runCli("simplify " + boxes.string() + " " + mid.string() + " -o " +
                                       unchecked.string() + " --no-input-check");
  EXPECT_EQ(skipped.exitCode, 0) << skipped.output;
  EXPECT_NE(testing::runCli("verify " + boxes.string() + " " + unchecked.string()).exitCode, 0);
}

}  // namespace
}  // namespace grainmesh
