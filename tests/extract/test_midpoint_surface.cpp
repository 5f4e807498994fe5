#include "grainmesh/extract/midpoint_surface.hpp"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <functional>
#include <map>
#include <numbers>
#include <set>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/tet_domain.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/mesh/mesh_merge.hpp"
#include "grainmesh/mesh/region_volume.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "grainmesh/volume/synth.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using LabelFunction = std::function<int32_t(int64_t x, int64_t y, int64_t z)>;
using LabelPair = std::array<int32_t, 2>;

MemoryVolume makeVolume(Dims dims, const LabelFunction& label) {
  VolumeHeader header;
  header.dims = dims;
  for (int64_t z = 0; z < dims.nz; ++z) header.knownSlices.push_back(static_cast<int32_t>(z));
  MemoryVolume volume(header);
  for (int64_t z = 0; z < dims.nz; ++z)
    for (int64_t y = 0; y < dims.ny; ++y)
      for (int64_t x = 0; x < dims.nx; ++x) volume.label(x, y, z) = label(x, y, z);
  return volume;
}

// Label at a voxel, the void padding included.
int32_t labelAt(const MemoryVolume& volume, const VoxelIndex& v) {
  const Dims& d = volume.header().dims;
  if (v[0] < 0 || v[1] < 0 || v[2] < 0 || v[0] >= d.nx || v[1] >= d.ny || v[2] >= d.nz) return kVoidLabel;
  return volume.label(v[0], v[1], v[2]);
}

ExtractResult extract(MemoryVolume& volume, const ExtractOptions& options = {}) {
  return extractMidpointSurface(volume, options);
}

std::map<LabelPair, int> facetsByPair(const MeshTopology& topology) {
  std::map<LabelPair, int> count;
  for (const auto& facet : topology.facets) ++count[{facet.label0, facet.label1}];
  return count;
}

std::multiset<std::vector<int32_t>> edgeLabelSets(const MeshTopology& topology) {
  std::multiset<std::vector<int32_t>> sets;
  for (const auto& edge : topology.boundaryEdges) sets.insert(edge.labels);
  return sets;
}

std::multiset<std::vector<int32_t>> vertexLabelSets(const MeshTopology& topology) {
  std::multiset<std::vector<int32_t>> sets;
  for (const auto& vertex : topology.boundaryVertices) sets.insert(vertex.labels);
  return sets;
}

// V - E + F of one facet's triangles.
int64_t eulerCharacteristic(const SurfaceMesh& mesh, const MeshTopology& topology, int32_t facet) {
  std::set<int32_t> vertices;
  std::set<std::pair<int32_t, int32_t>> edges;
  int64_t faces = 0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (topology.triangleFacet[t] != facet) continue;
    ++faces;
    const auto& tri = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      vertices.insert(tri[k]);
      edges.insert({std::min(tri[k], tri[(k + 1) % 3]), std::max(tri[k], tri[(k + 1) % 3])});
    }
  }
  return static_cast<int64_t>(vertices.size()) - static_cast<int64_t>(edges.size()) + faces;
}

// Winding number of `point` with respect to region `region`'s shell, each
// triangle oriented out of the region (solid angles, Van Oosterom-Strackee).
double windingNumber(const SurfaceMesh& mesh, int32_t region, const Vec3& point) {
  double total = 0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& labels = mesh.triangleLabels[t];
    if (labels[0] != region && labels[1] != region) continue;
    std::array<Vec3, 3> r;
    for (int k = 0; k < 3; ++k) {
      const Vec3& p = mesh.vertices[static_cast<size_t>(mesh.triangles[t][k])];
      r[k] = {p[0] - point[0], p[1] - point[1], p[2] - point[2]};
    }
    if (labels[1] == region) std::swap(r[1], r[2]);
    auto dot = [](const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
    auto norm = [&](const Vec3& a) { return std::sqrt(dot(a, a)); };
    const Vec3 bc{r[1][1] * r[2][2] - r[1][2] * r[2][1], r[1][2] * r[2][0] - r[1][0] * r[2][2],
                  r[1][0] * r[2][1] - r[1][1] * r[2][0]};
    const double a = norm(r[0]), b = norm(r[1]), c = norm(r[2]);
    total += 2 * std::atan2(dot(r[0], bc), a * b * c + dot(r[0], r[1]) * c + dot(r[0], r[2]) * b + dot(r[1], r[2]) * a);
  }
  return total / (4 * std::numbers::pi);
}

// The separation property of the conventions, checked by winding numbers:
// every voxel centre is inside its own region's shell and outside all others.
void expectSeparatesVoxels(const MemoryVolume& volume, const SurfaceMesh& mesh) {
  std::set<int32_t> regions;
  for (const auto& labels : mesh.triangleLabels) {
    regions.insert(labels[0]);
    regions.insert(labels[1]);
  }
  regions.erase(kVoidLabel);
  const Dims& d = volume.header().dims;
  int64_t wrong = 0;
  for (int64_t z = 0; z < d.nz; ++z) {
    for (int64_t y = 0; y < d.ny; ++y) {
      for (int64_t x = 0; x < d.nx; ++x) {
        const Vec3 centre{static_cast<double>(x), static_cast<double>(y), static_cast<double>(z)};
        for (int32_t region : regions) {
          const double expected = volume.label(x, y, z) == region ? 1.0 : 0.0;
          const double winding = windingNumber(mesh, region, centre);
          if (std::fabs(winding - expected) > 1e-6) {
            if (++wrong <= 5) ADD_FAILURE() << "voxel (" << x << ", " << y << ", " << z << ") label "
                                            << volume.label(x, y, z) << ": winding " << winding << " for region " << region;
          }
        }
      }
    }
  }
  EXPECT_EQ(wrong, 0);
}

// Each triangle lies in one domain tetrahedron carrying both its labels, and
// its edge-midpoint vertices sit on edges between exactly those two labels.
void expectLabelsFromGeneratingCells(const MemoryVolume& volume, const SurfaceMesh& mesh) {
  const SurfaceVertexLattice lattice(volume.header());
  ASSERT_EQ(mesh.vertexIds.size(), mesh.vertices.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const LabelPair pair = mesh.triangleLabels[t];
    std::set<VoxelIndex> voxels;
    for (int32_t v : mesh.triangles[t]) {
      const auto generating = generatingVoxels(lattice.point(mesh.vertexIds[static_cast<size_t>(v)]));
      voxels.insert(generating.begin(), generating.end());
      if (generating.size() == 2) {
        std::set<int32_t> ends{labelAt(volume, generating[0]), labelAt(volume, generating[1])};
        ASSERT_EQ(ends, (std::set<int32_t>{pair[0], pair[1]})) << "triangle " << t;
      }
    }
    ASSERT_LE(voxels.size(), 4u) << "triangle " << t << " spans more than one tetrahedron";
    std::set<int32_t> labels;
    for (const auto& voxel : voxels) labels.insert(labelAt(volume, voxel));
    ASSERT_TRUE(labels.count(pair[0]) && labels.count(pair[1])) << "triangle " << t;
  }
}

void expectStatsConsistent(const ExtractResult& result) {
  const ExtractStats& s = result.stats;
  EXPECT_EQ(s.tetrahedra[1] + s.tetrahedra[2] + s.tetrahedra[3] + s.tetrahedra[4], 5 * s.cubes);
  EXPECT_EQ(s.edgeVertices + s.faceVertices + s.tetVertices, static_cast<int64_t>(result.mesh.vertexCount()));
  EXPECT_EQ(s.triangles, static_cast<int64_t>(result.mesh.triangleCount()));
  EXPECT_EQ(s.tetVertices, s.tetrahedra[4]);
}

// Distributed facet units mesh a rect of cubes (issue 8): exactly the whole
// mesh's triangles from those cubes, in the same order, with the same ids.
TEST(MidpointSurface, ACubeRectGivesTheWholeMeshsTrianglesOfItsCubesInOrder) {
  MemoryVolume volume = testing::synthVolume(SynthShape::kVoronoi, {14, 12, 6}, 9, 3);
  ExtractOptions layers;
  layers.layerBegin = 2;
  layers.layerEnd = 5;
  const ExtractResult whole = extractMidpointSurface(volume, layers);
  ExtractOptions rect = layers;
  rect.cubeRect = std::array<int64_t, 4>{3, -1, 9, 7};
  const ExtractResult part = extractMidpointSurface(volume, rect);
  // A triangle lies in its cube: its centroid is within the cube's span.
  auto centroid = [](const SurfaceMesh& mesh, size_t t, int axis) {
    double sum = 0;
    for (int c = 0; c < 3; ++c) sum += mesh.vertices[mesh.triangles[t][c]][axis];
    return sum / 3.0;
  };
  auto key = [](const SurfaceMesh& mesh, size_t t) {
    return std::array<uint64_t, 5>{mesh.vertexIds[mesh.triangles[t][0]], mesh.vertexIds[mesh.triangles[t][1]],
                                   mesh.vertexIds[mesh.triangles[t][2]],
                                   static_cast<uint64_t>(static_cast<uint32_t>(mesh.triangleLabels[t][0])),
                                   static_cast<uint64_t>(static_cast<uint32_t>(mesh.triangleLabels[t][1]))};
  };
  // Cubes x in [3, 9), y in [-1, 7) span x in [3, 10], y in [-1, 8].
  std::vector<std::array<uint64_t, 5>> got;
  for (size_t t = 0; t < part.mesh.triangles.size(); ++t) {
    got.push_back(key(part.mesh, t));
    EXPECT_GE(centroid(part.mesh, t, 0), 3.0);
    EXPECT_LE(centroid(part.mesh, t, 0), 10.0);
    EXPECT_LE(centroid(part.mesh, t, 1), 8.0);
  }
  // In the whole mesh's order (a subsequence of it), and nothing of the
  // rect's interior is missing.
  size_t next = 0, inside = 0;
  for (size_t t = 0; t < whole.mesh.triangles.size(); ++t) {
    const double x = centroid(whole.mesh, t, 0), y = centroid(whole.mesh, t, 1);
    const bool strictlyInside = x > 3.0 && x < 9.0 && y < 7.0;
    if (next < got.size() && got[next] == key(whole.mesh, t)) {
      ++next;
      inside += strictlyInside;
    } else {
      EXPECT_FALSE(strictlyInside) << "triangle " << t << " missing";
    }
  }
  EXPECT_EQ(next, got.size());
  EXPECT_GT(inside, 100u);
  EXPECT_LT(got.size(), whole.mesh.triangles.size());
  for (size_t v = 0; v < part.mesh.vertices.size(); ++v) {
    EXPECT_EQ(part.mesh.vertices[v], SurfaceVertexLattice(volume.header()).world(part.mesh.vertexIds[v]));
  }
  rect.cubeRect = std::array<int64_t, 4>{3, -2, 9, 7};
  EXPECT_THROW(extractMidpointSurface(volume, rect), ConfigError);
}

TEST(MidpointSurface, SingleVoxelInVoidIsAClosedShellOfThirtyTwoTriangles) {
  // Voxel (0,0,0) is even: it is a corner of the central tetrahedron and of
  // three corner tetrahedra in each of its 8 cubes, 32 tetrahedra with one
  // triangle each, through the midpoints of its 6 axis and 12 diagonal edges.
  MemoryVolume volume = makeVolume({1, 1, 1}, [](int64_t, int64_t, int64_t) { return 7; });
  volume.mutableHeader().spacing = {2.0, 1.0, 0.5};
  volume.mutableHeader().origin = {10.0, 20.0, 30.0};
  const ExtractResult result = extract(volume);
  EXPECT_EQ(result.mesh.triangleCount(), 32u);
  EXPECT_EQ(result.mesh.vertexCount(), 18u);
  expectStatsConsistent(result);
  for (const auto& labels : result.mesh.triangleLabels) EXPECT_EQ(labels, (LabelPair{-1, 7}));
  // Each triangle cuts 1/8 of its tetrahedron: 8 * (1/3 + 3/6) / 8 = 5/6 of a voxel.
  EXPECT_NEAR(regionVolumes(result.mesh).at(7), 5.0 / 6.0 * 2.0 * 1.0 * 0.5, 1e-12);
  const MeshTopology topology = analyzeTopology(result.mesh);
  ASSERT_EQ(topology.facets.size(), 1u);
  EXPECT_EQ(eulerCharacteristic(result.mesh, topology, 0), 2);
  EXPECT_EQ(topology.facets[0].boundsMin, (Vec3{9.0, 19.5, 29.75}));
  EXPECT_EQ(topology.facets[0].boundsMax, (Vec3{11.0, 20.5, 30.25}));
  EXPECT_TRUE(topology.checks.propertyHolds());
}

TEST(MidpointSurface, OneVoxelRegionIsAnOctahedronOrAThirtyTwoFaceShellByParity) {
  // An odd voxel is only the apex of one corner tetrahedron per cube: an
  // octahedron of 8 triangles and volume 1/6.
  MemoryVolume odd = makeVolume({3, 3, 3}, [](int64_t x, int64_t y, int64_t z) { return x == 1 && y == 1 && z == 1 ? 1 : 0; });
  ExtractResult result = extract(odd);
  MeshTopology topology = analyzeTopology(result.mesh);
  EXPECT_EQ(facetsByPair(topology), (std::map<LabelPair, int>{{{-1, 0}, 1}, {{0, 1}, 1}}));
  for (const auto& facet : topology.facets) {
    if (facet.label0 == 0) {
      EXPECT_EQ(facet.triangleCount, 8);
    }
  }
  EXPECT_NEAR(regionVolumes(result.mesh).at(1), 1.0 / 6.0, 1e-12);
  EXPECT_TRUE(topology.boundaryEdges.empty());
  EXPECT_TRUE(topology.checks.propertyHolds());
  expectSeparatesVoxels(odd, result.mesh);

  MemoryVolume even = makeVolume({4, 4, 4}, [](int64_t x, int64_t y, int64_t z) { return x == 1 && y == 1 && z == 2 ? 1 : 0; });
  result = extract(even);
  topology = analyzeTopology(result.mesh);
  for (const auto& facet : topology.facets) {
    if (facet.label0 == 0) {
      EXPECT_EQ(facet.triangleCount, 32);
    }
  }
  EXPECT_NEAR(regionVolumes(result.mesh).at(1), 5.0 / 6.0, 1e-12);
  EXPECT_TRUE(topology.checks.propertyHolds());
  expectSeparatesVoxels(even, result.mesh);
}

TEST(MidpointSurface, SingleBallIsOneSphereInsideItsSurroundings) {
  const double radius = 4.5;
  auto ball = [&](int64_t x, int64_t y, int64_t z) {
    const double dx = x - 6.5, dy = y - 6.5, dz = z - 6.5;
    return dx * dx + dy * dy + dz * dz <= radius * radius;
  };
  MemoryVolume volume = makeVolume({14, 14, 14}, [&](int64_t x, int64_t y, int64_t z) { return ball(x, y, z) ? 1 : 0; });
  int64_t ballVoxels = 0;
  for (int32_t label : volume.labels()) ballVoxels += label == 1;
  const ExtractResult result = extract(volume);
  expectStatsConsistent(result);
  EXPECT_EQ(result.stats.tetrahedra[3], 0);
  const MeshTopology topology = analyzeTopology(result.mesh);
  EXPECT_EQ(facetsByPair(topology), (std::map<LabelPair, int>{{{-1, 0}, 1}, {{0, 1}, 1}}));
  for (int32_t f = 0; f < static_cast<int32_t>(topology.facets.size()); ++f) {
    EXPECT_EQ(eulerCharacteristic(result.mesh, topology, f), 2);  // both are spheres
  }
  EXPECT_TRUE(topology.boundaryEdges.empty());
  EXPECT_TRUE(topology.boundaryVertices.empty());
  EXPECT_TRUE(topology.checks.propertyHolds());
  // Wound outward: the shell's signed volume is positive and within the
  // half-voxel layer around the voxels (|V - N| < 0.5 * surface voxels).
  const auto volumes = regionVolumes(result.mesh);
  EXPECT_GT(volumes.at(1), 0.0);
  EXPECT_NEAR(volumes.at(1), static_cast<double>(ballVoxels), 0.5 * 4 * std::numbers::pi * radius * radius);
  EXPECT_NEAR(volumes.at(0) + volumes.at(1), 14.0 * 14 * 14, 1.0 + 0.5 * 6 * 14 * 14);
  EXPECT_NEAR(volumes.at(-1), -(volumes.at(0) + volumes.at(1)), 1e-6);
  expectLabelsFromGeneratingCells(volume, result.mesh);

  // The same ball alone in the void: one facet.
  MemoryVolume alone = makeVolume({14, 14, 14}, [&](int64_t x, int64_t y, int64_t z) { return ball(x, y, z) ? 1 : -1; });
  const MeshTopology aloneTopology = analyzeTopology(extract(alone).mesh);
  EXPECT_EQ(facetsByPair(aloneTopology), (std::map<LabelPair, int>{{{-1, 1}, 1}}));
}

// Every position is a float32 value (the simplifier works in float32, and
// facets simplified or not must agree on their shared vertices), also for a
// spacing and origin that no binary fraction represents.
TEST(MidpointSurface, VertexPositionsAreFloat32Values) {
  MemoryVolume volume = makeVolume({9, 8, 7}, [](int64_t x, int64_t y, int64_t z) { return (x + 2 * y + 3 * z) % 4; });
  volume.mutableHeader().spacing = {0.4, 0.4, 0.12};
  volume.mutableHeader().origin = {10.1, -3.3, 0.7};
  const ExtractResult result = extract(volume);
  ASSERT_GT(result.mesh.vertices.size(), 100u);
  int64_t notFloat = 0;
  for (const Vec3& p : result.mesh.vertices) notFloat += roundedToFloat32(p) != p;
  EXPECT_EQ(notFloat, 0);
}

TEST(MidpointSurface, SmallBallSeparatesEveryVoxel) {
  MemoryVolume volume = makeVolume({7, 7, 7}, [](int64_t x, int64_t y, int64_t z) {
    const double dx = x - 3.2, dy = y - 2.9, dz = z - 3.1;
    return dx * dx + dy * dy + dz * dz <= 2.3 * 2.3 ? 1 : 0;
  });
  const ExtractResult result = extract(volume);
  expectSeparatesVoxels(volume, result.mesh);
}

TEST(MidpointSurface, TwoAbuttingBoxesMeetAlongOneClosedLoop) {
  MemoryVolume volume = makeVolume({6, 4, 3}, [](int64_t x, int64_t, int64_t) { return x < 3 ? 0 : 1; });
  const ExtractResult result = extract(volume);
  expectStatsConsistent(result);
  const MeshTopology topology = analyzeTopology(result.mesh);
  EXPECT_EQ(facetsByPair(topology), (std::map<LabelPair, int>{{{-1, 0}, 1}, {{-1, 1}, 1}, {{0, 1}, 1}}));
  for (int32_t f = 0; f < 3; ++f) EXPECT_EQ(eulerCharacteristic(result.mesh, topology, f), 1);  // disks
  ASSERT_EQ(topology.boundaryEdges.size(), 1u);
  EXPECT_TRUE(topology.boundaryEdges[0].closed);
  EXPECT_EQ(topology.boundaryEdges[0].labels, (std::vector<int32_t>{-1, 0, 1}));
  EXPECT_EQ(topology.boundaryEdges[0].facets.size(), 3u);
  EXPECT_EQ(topology.boundaryEdges[0].vertices.front(), topology.boundaryEdges[0].vertices.back());
  EXPECT_TRUE(topology.boundaryVertices.empty());
  EXPECT_TRUE(topology.checks.propertyHolds());
  // Inside the boxes, every cube on the split plane (x between 2 and 3) gives
  // 6 triangles: 1-3 splits in the four corner tetrahedra, a 2-2 quad in the
  // central one.
  int64_t splitTriangles = 0;
  for (size_t t = 0; t < result.mesh.triangleCount(); ++t) {
    if (result.mesh.triangleLabels[t] != LabelPair{0, 1}) continue;
    bool interior = true;
    for (int32_t v : result.mesh.triangles[t]) {
      const Vec3& p = result.mesh.vertices[static_cast<size_t>(v)];
      interior = interior && p[1] >= 0 && p[1] <= 3 && p[2] >= 0 && p[2] <= 2;
    }
    splitTriangles += interior;
  }
  EXPECT_EQ(splitTriangles, 6 * 3 * 2);
  const auto volumes = regionVolumes(result.mesh);
  EXPECT_GT(volumes.at(0), 0.0);
  EXPECT_GT(volumes.at(1), 0.0);
  EXPECT_NEAR(volumes.at(0) + volumes.at(1), 6.0 * 4 * 3, 0.5 * 2 * (24 + 18 + 12));
  expectSeparatesVoxels(volume, result.mesh);
  expectLabelsFromGeneratingCells(volume, result.mesh);
}

TEST(MidpointSurface, BallOverTwoBoxesHasThePapersFigureThreeTopology) {
  // Paper Fig. 3: six facets, four boundary edges, two boundary vertices
  // (the void counted as a region).
  MemoryVolume volume = makeVolume({10, 10, 10}, [](int64_t x, int64_t y, int64_t z) {
    const double dx = x - 4.5, dy = y - 4.5, dz = z - 9.5;
    if (dx * dx + dy * dy + dz * dz <= 3.6 * 3.6) return 2;
    return x < 5 ? 0 : 1;
  });
  const ExtractResult result = extract(volume);
  expectStatsConsistent(result);
  const MeshTopology topology = analyzeTopology(result.mesh);
  EXPECT_EQ(facetsByPair(topology), (std::map<LabelPair, int>{
                                        {{-1, 0}, 1}, {{-1, 1}, 1}, {{-1, 2}, 1}, {{0, 1}, 1}, {{0, 2}, 1}, {{1, 2}, 1}}));
  EXPECT_EQ(edgeLabelSets(topology), (std::multiset<std::vector<int32_t>>{
                                         {-1, 0, 1}, {-1, 0, 2}, {-1, 1, 2}, {0, 1, 2}}));
  EXPECT_EQ(vertexLabelSets(topology), (std::multiset<std::vector<int32_t>>{{-1, 0, 1, 2}, {-1, 0, 1, 2}}));
  for (const auto& vertex : topology.boundaryVertices) EXPECT_EQ(vertex.edges.size(), 4u);
  for (const auto& edge : topology.boundaryEdges) {
    EXPECT_FALSE(edge.closed);
    EXPECT_EQ(edge.facets.size(), 3u);
  }
  EXPECT_EQ(result.stats.tetVertices, 2);
  EXPECT_TRUE(topology.checks.propertyHolds());
  expectSeparatesVoxels(volume, result.mesh);
}

TEST(MidpointSurface, FourRegionsMeetingAtAPoint) {
  // Region 0 below z = 1.5; above it, 1 for x < 1.5, else 2 for y < 1.5 and 3.
  // With the void: 10 facets (every pair), 10 boundary edges (four from the
  // inner point, six on the outer surface) and 5 boundary vertices (the inner
  // point and four on the surface).
  MemoryVolume volume = makeVolume({4, 4, 4}, [](int64_t x, int64_t y, int64_t z) {
    if (z < 2) return 0;
    if (x < 2) return 1;
    return y < 2 ? 2 : 3;
  });
  const ExtractResult result = extract(volume);
  expectStatsConsistent(result);
  const MeshTopology topology = analyzeTopology(result.mesh);
  std::map<LabelPair, int> everyPair;
  for (int32_t a = -1; a <= 3; ++a)
    for (int32_t b = a + 1; b <= 3; ++b) everyPair[{a, b}] = 1;
  EXPECT_EQ(facetsByPair(topology), everyPair);
  EXPECT_EQ(edgeLabelSets(topology),
            (std::multiset<std::vector<int32_t>>{{0, 1, 2}, {0, 1, 3}, {0, 2, 3}, {1, 2, 3}, {-1, 0, 1}, {-1, 0, 2},
                                                 {-1, 0, 3}, {-1, 1, 2}, {-1, 1, 3}, {-1, 2, 3}}));
  EXPECT_EQ(vertexLabelSets(topology), (std::multiset<std::vector<int32_t>>{
                                           {0, 1, 2, 3}, {-1, 0, 1, 2}, {-1, 0, 1, 3}, {-1, 0, 2, 3}, {-1, 1, 2, 3}}));
  EXPECT_TRUE(topology.checks.propertyHolds());
  expectSeparatesVoxels(volume, result.mesh);
  expectLabelsFromGeneratingCells(volume, result.mesh);
}

TEST(MidpointSurface, ThreadLikeRegionStaysOneSurface) {
  // Two 3^3 blobs joined by a one-voxel thread along x: one sphere-like facet.
  MemoryVolume volume = makeVolume({13, 5, 5}, [](int64_t x, int64_t y, int64_t z) {
    const bool blob = (x >= 1 && x <= 3) || (x >= 9 && x <= 11);
    if (blob && y >= 1 && y <= 3 && z >= 1 && z <= 3) return 1;
    return x >= 4 && x <= 8 && y == 2 && z == 2 ? 1 : 0;
  });
  const ExtractResult result = extract(volume);
  const MeshTopology topology = analyzeTopology(result.mesh);
  EXPECT_EQ(facetsByPair(topology), (std::map<LabelPair, int>{{{-1, 0}, 1}, {{0, 1}, 1}}));
  for (int32_t f = 0; f < 2; ++f) EXPECT_EQ(eulerCharacteristic(result.mesh, topology, f), 2);
  EXPECT_TRUE(topology.checks.propertyHolds());
  expectSeparatesVoxels(volume, result.mesh);
}

TEST(MidpointSurface, DiagonalThreadConnectsOnlyAlongDomainEdges) {
  // Voxels (i, i, z), i = 1..4: neighbours touch across a face diagonal, a
  // domain edge only between voxels of even x+y+z. Even: one tube; odd: four
  // separate octahedra of 8 triangles and volume 1/6 each.
  for (int64_t z : {2, 1}) {
    MemoryVolume volume = makeVolume({6, 6, 4}, [z](int64_t x, int64_t y, int64_t vz) {
      return vz == z && x == y && x >= 1 && x <= 4 ? 1 : 0;
    });
    const ExtractResult result = extract(volume);
    const MeshTopology topology = analyzeTopology(result.mesh);
    const bool even = z % 2 == 0;
    EXPECT_EQ(facetsByPair(topology)[(LabelPair{0, 1})], even ? 1 : 4) << "z " << z;
    if (!even) {
      for (const auto& facet : topology.facets) {
        if (facet.label0 == 0) {
          EXPECT_EQ(facet.triangleCount, 8);
        }
      }
      EXPECT_NEAR(regionVolumes(result.mesh).at(1), 4.0 / 6.0, 1e-12);
    }
    EXPECT_TRUE(topology.checks.propertyHolds());
    expectSeparatesVoxels(volume, result.mesh);
  }
}

TEST(MidpointSurface, RegionsTouchingInTwoPlacesGiveTwoFacets) {
  // Region 2 on top; region 1 as two separate blocks under it, region 0 between.
  MemoryVolume volume = makeVolume({8, 3, 4}, [](int64_t x, int64_t, int64_t z) {
    if (z >= 2) return 2;
    return x <= 1 || x >= 6 ? 1 : 0;
  });
  const MeshTopology topology = analyzeTopology(extract(volume).mesh);
  const auto pairs = facetsByPair(topology);
  EXPECT_EQ(pairs.at({1, 2}), 2);
  EXPECT_EQ(pairs.at({0, 1}), 2);
  EXPECT_EQ(pairs.at({-1, 1}), 2);
  EXPECT_EQ(pairs.at({0, 2}), 1);
  EXPECT_TRUE(topology.checks.propertyHolds());
}

MemoryVolume randomVolume(Dims dims, int labels, uint64_t seed) {
  return makeVolume(dims, [=](int64_t x, int64_t y, int64_t z) {
    uint64_t h = seed ^ (static_cast<uint64_t>(x) * 0x9E3779B97F4A7C15ull) ^ (static_cast<uint64_t>(y) << 21) ^
                 (static_cast<uint64_t>(z) << 42);
    h ^= h >> 33;
    h *= 0xff51afd7ed558ccdull;
    h ^= h >> 33;
    return static_cast<int32_t>(h % static_cast<uint64_t>(labels + 1)) - 1;  // void inside too
  });
}

TEST(MidpointSurface, RandomLabelsKeepThePapersTopologyAndSeparateVoxels) {
  // Every tetrahedron case occurs; the surface must still be closed, wound
  // consistently, with three facets per boundary edge and four edges per vertex.
  MemoryVolume volume = randomVolume({6, 5, 5}, 4, 17);
  const ExtractResult result = extract(volume);
  expectStatsConsistent(result);
  EXPECT_GT(result.stats.tetrahedra[4], 0);
  const MeshTopology topology = analyzeTopology(result.mesh);
  EXPECT_TRUE(topology.checks.propertyHolds())
      << topology.checks.openEdges << " open, " << topology.checks.curveEdgesNotThreeFacets << " bad curve edges, "
      << topology.checks.boundaryVerticesNotFourEdges << " bad vertices";
  EXPECT_EQ(static_cast<int64_t>(topology.boundaryVertices.size()), result.stats.tetVertices);
  expectLabelsFromGeneratingCells(volume, result.mesh);
  expectSeparatesVoxels(volume, result.mesh);
}

TEST(MidpointSurface, SlabsMergedByIdEqualTheWholeMesh) {
  MemoryVolume volume = randomVolume({5, 4, 9}, 3, 5);
  const ExtractResult whole = extract(volume);
  SurfaceMesh merged;
  const std::vector<int64_t> cuts{0, 1, 4, 5, 10};  // nz + 1 = 10 layers
  for (size_t k = 0; k + 1 < cuts.size(); ++k) {
    const ExtractResult piece = extract(volume, {.layerBegin = cuts[k], .layerEnd = cuts[k + 1]});
    appendMeshMergingIds(merged, piece.mesh);
  }
  EXPECT_EQ(merged.vertexIds, whole.mesh.vertexIds);
  EXPECT_EQ(merged.vertices, whole.mesh.vertices);
  EXPECT_EQ(merged.triangles, whole.mesh.triangles);
  EXPECT_EQ(merged.triangleLabels, whole.mesh.triangleLabels);
  // An empty range and the full range.
  EXPECT_EQ(extract(volume, {.layerBegin = 3, .layerEnd = 3}).mesh.triangleCount(), 0u);
  EXPECT_EQ(extract(volume, {.layerBegin = 0, .layerEnd = 10}).mesh.triangles, whole.mesh.triangles);
}

TEST(MidpointSurface, OutputIsIdenticalForAnyThreadCount) {
  MemoryVolume volume = randomVolume({9, 7, 12}, 5, 99);
  auto run = [&](int threads, int inFlight) {
    tbb::task_arena arena(threads);
    ExtractResult result;
    arena.execute([&] { result = extract(volume, {.inFlightLayers = inFlight}); });
    return result;
  };
  const ExtractResult one = run(1, 1);
  for (auto [threads, inFlight] : {std::pair{2, 0}, std::pair{3, 2}, std::pair{4, 16}}) {
    const ExtractResult other = run(threads, inFlight);
    EXPECT_EQ(other.mesh.vertexIds, one.mesh.vertexIds);
    EXPECT_EQ(other.mesh.vertices, one.mesh.vertices);
    EXPECT_EQ(other.mesh.triangles, one.mesh.triangles);
    EXPECT_EQ(other.mesh.triangleLabels, one.mesh.triangleLabels);
    const MeshTopology a = analyzeTopology(one.mesh), b = analyzeTopology(other.mesh);
    EXPECT_EQ(a.triangleFacet, b.triangleFacet);
    EXPECT_EQ(a.boundaryEdges.size(), b.boundaryEdges.size());
  }
}

TEST(MidpointSurface, RejectsUnknownLabelsAndBadLayerRanges) {
  MemoryVolume volume = makeVolume({3, 2, 4}, [](int64_t x, int64_t, int64_t z) { return z == 2 && x == 1 ? -2 : 0; });
  try {
    extract(volume);
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("label -2 at voxel (1, 0, 2)"), std::string::npos) << message;
    EXPECT_NE(message.find("interpolate"), std::string::npos) << message;
  }
  MemoryVolume fine = makeVolume({3, 2, 4}, [](int64_t, int64_t, int64_t) { return 0; });
  EXPECT_THROW(extract(fine, {.layerBegin = 2, .layerEnd = 1}), ConfigError);
  EXPECT_THROW(extract(fine, {.layerBegin = 0, .layerEnd = 6}), ConfigError);
  EXPECT_THROW(extract(fine, {.layerBegin = -1}), ConfigError);
}

}  // namespace
}  // namespace grainmesh

namespace grainmesh {
namespace {

using testing::synthVolume;

TEST(MidpointSurface, SynthSphereBoxesHasThePapersTopology) {
  MemoryVolume volume = synthVolume(SynthShape::kSphereBoxes, {24, 24, 24});
  const ExtractResult result = extract(volume);
  const MeshTopology topology = analyzeTopology(result.mesh);
  EXPECT_EQ(topology.facets.size(), 6u);
  EXPECT_EQ(topology.boundaryEdges.size(), 4u);
  EXPECT_EQ(topology.boundaryVertices.size(), 2u);
  EXPECT_TRUE(topology.checks.propertyHolds());
  const auto volumes = regionVolumes(result.mesh);
  for (int32_t region : {0, 1, 2}) EXPECT_GT(volumes.at(region), 0.0);
}

TEST(MidpointSurface, SynthSphereIsOneBallFacet) {
  MemoryVolume volume = synthVolume(SynthShape::kSphere, {20, 20, 20});
  const MeshTopology topology = analyzeTopology(extract(volume).mesh);
  EXPECT_EQ(facetsByPair(topology), (std::map<LabelPair, int>{{{-1, 0}, 1}, {{0, 1}, 1}}));
  EXPECT_TRUE(topology.checks.propertyHolds());
}

TEST(MidpointSurface, RealGrainVolumeKeepsThePapersTopology) {
  const auto path = testing::sharedDataFile("ferrite_ebsd.h5");
  if (path.empty()) GTEST_SKIP() << "shared data folder absent";
  auto reader = openVolumeReader(path);
  const ExtractResult result = extractMidpointSurface(*reader);
  const MeshTopology topology = analyzeTopology(result.mesh);
  EXPECT_TRUE(topology.checks.propertyHolds());
  EXPECT_EQ(static_cast<int64_t>(topology.boundaryVertices.size()), result.stats.tetVertices);
  // Every grain's shell encloses a positive volume.
  for (const auto& [region, volume] : regionVolumes(result.mesh)) {
    if (region >= 0) {
      EXPECT_GT(volume, 0.0) << "grain " << region;
    }
  }
}

}  // namespace
}  // namespace grainmesh
