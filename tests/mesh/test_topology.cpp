#include "grainmesh/mesh/topology.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace grainmesh
