#include "grainmesh/mesh/topology.hpp"

#include <gtest/gtest.h>

#include <tuple>

#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/volume/synth.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

// The closed surface of tetrahedron (0, 1, 2, 3) wound outward, offset by `base`.
void addTetrahedronShell(SurfaceMesh& mesh, Vec3 at, std::array<int32_t, 2> labels) {
  const auto base = static_cast<int32_t>(mesh.vertices.size());
  mesh.vertices.push_back(at);
  mesh.vertices.push_back({at[0] + 1, at[1], at[2]});
  mesh.vertices.push_back({at[0], at[1] + 1, at[2]});
  mesh.vertices.push_back({at[0], at[1], at[2] + 1});
  for (const auto& t : std::vector<std::array<int32_t, 3>>{{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}}) {
    mesh.triangles.push_back({base + t[0], base + t[1], base + t[2]});
    mesh.triangleLabels.push_back(labels);
  }
}

TEST(MeshTopology, ClosedShellIsOneFacetWithManifoldEdges) {
  SurfaceMesh mesh;
  addTetrahedronShell(mesh, {0, 0, 0}, {0, 1});
  const MeshTopology topology = analyzeTopology(mesh);
  ASSERT_EQ(topology.facets.size(), 1u);
  EXPECT_EQ(topology.facets[0].triangleCount, 4);
  EXPECT_EQ(topology.facets[0].boundsMin, (Vec3{0, 0, 0}));
  EXPECT_EQ(topology.facets[0].boundsMax, (Vec3{1, 1, 1}));
  EXPECT_EQ(topology.checks.manifoldEdges, 6);
  EXPECT_EQ(topology.checks.curveEdges + topology.checks.openEdges + topology.checks.foldEdges, 0);
  EXPECT_TRUE(topology.checks.propertyHolds());
  EXPECT_TRUE(topology.boundaryEdges.empty());
}

TEST(MeshTopology, DisjointShellsOfOnePairAreSeparateFacetsNumberedByFirstTriangle) {
  SurfaceMesh mesh;
  addTetrahedronShell(mesh, {5, 0, 0}, {0, 1});
  addTetrahedronShell(mesh, {0, 0, 0}, {0, 1});
  addTetrahedronShell(mesh, {0, 5, 0}, {2, 3});
  const MeshTopology topology = analyzeTopology(mesh);
  ASSERT_EQ(topology.facets.size(), 3u);
  EXPECT_EQ(topology.facets[0].boundsMin, (Vec3{5, 0, 0}));
  EXPECT_EQ(topology.facets[1].boundsMin, (Vec3{0, 0, 0}));
  EXPECT_EQ(topology.facets[2].label0, 2);
  EXPECT_EQ(topology.triangleFacet, (std::vector<int32_t>{0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2}));
}

TEST(MeshTopology, FlippedTriangleIsMisoriented) {
  SurfaceMesh mesh;
  addTetrahedronShell(mesh, {0, 0, 0}, {0, 1});
  std::swap(mesh.triangles[3][1], mesh.triangles[3][2]);
  const MeshTopology topology = analyzeTopology(mesh);
  EXPECT_EQ(topology.checks.misorientedEdges, 3);
  EXPECT_FALSE(topology.checks.propertyHolds());
}

TEST(MeshTopology, OpenAndFoldEdgesAreReported) {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  mesh.triangles = {{0, 1, 2}, {2, 1, 3}};
  mesh.triangleLabels = {{0, 1}, {0, 2}};
  const MeshTopology topology = analyzeTopology(mesh);
  EXPECT_EQ(topology.checks.openEdges, 4);
  EXPECT_EQ(topology.checks.foldEdges, 1);
  EXPECT_EQ(topology.facets.size(), 2u);
  EXPECT_FALSE(topology.checks.propertyHolds());
}

TEST(MeshTopology, ThreeSheetsOnAnEdgeFormABoundaryEdge) {
  // Three triangles around the edge (0, 1): one curve edge between two
  // boundary vertices of degree one (not the paper's four).
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, -1, 0}};
  mesh.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  mesh.triangleLabels = {{0, 1}, {1, 2}, {0, 2}};
  const MeshTopology topology = analyzeTopology(mesh);
  EXPECT_EQ(topology.checks.curveEdges, 1);
  EXPECT_EQ(topology.checks.curveEdgesNotThreeFacets, 0);
  ASSERT_EQ(topology.boundaryEdges.size(), 1u);
  EXPECT_EQ(topology.boundaryEdges[0].vertices, (std::vector<int32_t>{0, 1}));
  EXPECT_EQ(topology.boundaryEdges[0].facets, (std::vector<int32_t>{0, 1, 2}));
  EXPECT_EQ(topology.boundaryEdges[0].labels, (std::vector<int32_t>{0, 1, 2}));
  EXPECT_EQ(topology.boundaryVertices.size(), 2u);
  EXPECT_EQ(topology.checks.boundaryVerticesNotFourEdges, 2);
  EXPECT_FALSE(topology.checks.propertyHolds());

  // Listing the polyline vertices can be switched off; ends stay.
  const MeshTopology brief = analyzeTopology(mesh, {.listBoundaryEdgeVertices = false});
  EXPECT_EQ(brief.boundaryEdges[0].vertices, (std::vector<int32_t>{0, 1}));
}

TEST(MeshTopology, FourSheetsOnAnEdgeAreNotThreeFacets) {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}};
  mesh.triangles = {{0, 1, 2}, {0, 1, 3}, {0, 1, 4}, {0, 1, 5}};
  mesh.triangleLabels = {{0, 1}, {1, 2}, {2, 3}, {0, 3}};
  const MeshTopology topology = analyzeTopology(mesh);
  EXPECT_EQ(topology.checks.curveEdges, 1);
  EXPECT_EQ(topology.checks.curveEdgesNotThreeFacets, 1);
  EXPECT_EQ(topology.boundaryEdges[0].facets.size(), 4u);
}

TEST(MeshTopology, EmptyMesh) {
  const MeshTopology topology = analyzeTopology(SurfaceMesh{});
  EXPECT_TRUE(topology.facets.empty());
  EXPECT_TRUE(topology.checks.propertyHolds());
}

// Counts only (the verifier's mode) agrees with the lists on every count and
// check.
void expectCountsOnlyMatchesLists(const SurfaceMesh& mesh) {
  const MeshTopology listed = analyzeTopology(mesh);
  const MeshTopology counted = analyzeTopology(mesh, {.listBoundaryElements = false});
  EXPECT_TRUE(counted.boundaryEdges.empty());
  EXPECT_TRUE(counted.boundaryVertices.empty());
  EXPECT_EQ(counted.facets.size(), listed.facets.size());
  EXPECT_EQ(counted.triangleFacet, listed.triangleFacet);
  EXPECT_EQ(counted.boundaryEdgeCount, static_cast<int64_t>(listed.boundaryEdges.size()));
  EXPECT_EQ(listed.boundaryEdgeCount, counted.boundaryEdgeCount);
  EXPECT_EQ(counted.boundaryVertexCount, static_cast<int64_t>(listed.boundaryVertices.size()));
  EXPECT_EQ(listed.boundaryVertexCount, counted.boundaryVertexCount);
  int64_t closed = 0;
  for (const BoundaryEdge& edge : listed.boundaryEdges) closed += edge.closed ? 1 : 0;
  EXPECT_EQ(counted.closedBoundaryEdgeCount, closed);
  EXPECT_EQ(listed.closedBoundaryEdgeCount, closed);
  const TopologyChecks& a = listed.checks;
  const TopologyChecks& b = counted.checks;
  EXPECT_EQ(std::tie(a.manifoldEdges, a.curveEdges, a.openEdges, a.foldEdges, a.misorientedEdges,
                     a.curveEdgesNotThreeFacets, a.boundaryEdgesWithVaryingFacets, a.boundaryVerticesNotFourEdges),
            std::tie(b.manifoldEdges, b.curveEdges, b.openEdges, b.foldEdges, b.misorientedEdges,
                     b.curveEdgesNotThreeFacets, b.boundaryEdgesWithVaryingFacets, b.boundaryVerticesNotFourEdges));
}

TEST(MeshTopology, CountsOnlyAgreeWithTheLists) {
  MemoryVolume voronoi = testing::synthVolume(SynthShape::kVoronoi, {20, 18, 12});
  const SurfaceMesh surface = extractMidpointSurface(voronoi).mesh;
  const MeshTopology topology = analyzeTopology(surface);
  ASSERT_GT(topology.boundaryEdges.size(), 20u);
  ASSERT_GT(topology.boundaryVertices.size(), 10u);
  expectCountsOnlyMatchesLists(surface);
  // Irregular structure: four sheets on one edge, and a closed shell.
  SurfaceMesh sheets;
  sheets.vertices = {{0, 0, 0}, {0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}};
  sheets.triangles = {{0, 1, 2}, {0, 1, 3}, {0, 1, 4}, {0, 1, 5}};
  sheets.triangleLabels = {{0, 1}, {1, 2}, {2, 3}, {0, 3}};
  expectCountsOnlyMatchesLists(sheets);
  SurfaceMesh shell;
  addTetrahedronShell(shell, {0, 0, 0}, {-1, 1});
  expectCountsOnlyMatchesLists(shell);
}

}  // namespace
}  // namespace grainmesh
