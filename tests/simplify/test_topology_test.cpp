#include "grainmesh/simplify/topology_test.hpp"

#include <gtest/gtest.h>

#include <random>

#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "grainmesh/simplify/placement.hpp"

namespace grainmesh {
namespace {

SurfaceMesh closedSurface(std::vector<Vec3> vertices, std::vector<std::array<int32_t, 3>> triangles) {
  SurfaceMesh mesh;
  mesh.vertices = std::move(vertices);
  mesh.triangles = std::move(triangles);
  mesh.triangleLabels.assign(mesh.triangles.size(), {0, 1});
  return mesh;
}

// Outward-wound octahedron: 0 top, 5 bottom, 1..4 the equator.
SurfaceMesh octahedron() {
  return closedSurface({{0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}, {0, 0, -1}},
                       {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}, {5, 2, 1}, {5, 3, 2}, {5, 4, 3}, {5, 1, 4}});
}

SurfaceMesh tetrahedron() {
  return closedSurface({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}});
}

TEST(TopologyTest, ClassifiesClosedManifolds) {
  const EditableMesh mesh(octahedron());
  TopologyScratch scratch;
  for (int32_t v = 0; v < 6; ++v) EXPECT_EQ(classifyVertex(mesh, v, scratch), VertexKind::kManifold);
  std::vector<int32_t> triangles;
  EXPECT_EQ(classifyEdge(mesh, 0, 1, triangles), EdgeKind::kManifold);
  EXPECT_EQ(triangles.size(), 2u);
  std::vector<Neighbour> neighbours;
  collectNeighbours(mesh, 0, neighbours);
  ASSERT_EQ(neighbours.size(), 4u);
  EXPECT_EQ(neighbours[0].vertex, 1);
  EXPECT_EQ(neighbours[0].triangles, 2);
}

TEST(TopologyTest, LinkCondition) {
  TopologyScratch scratch;
  // Octahedron: every edge may contract (Lk a ∩ Lk b = the two opposite vertices).
  const EditableMesh octa(octahedron());
  EXPECT_TRUE(collapsePreservesTopology(octa, 0, 1, scratch));
  EXPECT_TRUE(collapsePreservesTopology(octa, 1, 0, scratch));
  // Not an edge.
  EXPECT_FALSE(collapsePreservesTopology(octa, 0, 5, scratch));
  // Tetrahedron: the edge opposite any contracted edge lies in both links,
  // contraction would flatten the closed surface.
  const EditableMesh tet(tetrahedron());
  EXPECT_FALSE(collapsePreservesTopology(tet, 0, 1, scratch));
  // An open edge (one triangle) makes its vertices fixed.
  SurfaceMesh single = closedSurface({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}});
  const EditableMesh open(single);
  EXPECT_EQ(classifyVertex(open, 0, scratch), VertexKind::kFixed);
}

TEST(TopologyTest, ValenceThreeVertexOfAClosedSurface) {
  // A vertex of valence 3 on a closed surface: contracting one of its edges
  // is fine when the surface has more than four vertices (bipyramid).
  SurfaceMesh bipyramid = closedSurface({{0, 0, 1}, {1, 0, 0}, {-0.5, 0.8, 0}, {-0.5, -0.8, 0}, {0, 0, -1}},
                                        {{0, 1, 2}, {0, 2, 3}, {0, 3, 1}, {4, 2, 1}, {4, 3, 2}, {4, 1, 3}});
  const EditableMesh mesh(bipyramid);
  TopologyScratch scratch;
  // Apex 0 to equator vertex 1: Lk 0 ∩ Lk 1 = {2, 3} = Lk 01, and no edge is
  // opposite both (23 is opposite 0 only): allowed, a tetrahedron remains.
  EXPECT_TRUE(collapsePreservesTopology(mesh, 0, 1, scratch));
  // Equator edge 1-2: common neighbours {0, 3, 4} but Lk 12 = {0, 4}: refused
  // (it would pinch the equator triangle).
  EXPECT_FALSE(collapsePreservesTopology(mesh, 1, 2, scratch));
}

MemoryVolume randomVolume(int64_t n, int labels, uint32_t seed) {
  VolumeHeader header;
  header.dims = {n, n, n};
  for (int32_t z = 0; z < n; ++z) header.knownSlices.push_back(z);
  MemoryVolume volume(header);
  std::mt19937 random(seed);
  for (auto& l : volume.labels()) l = static_cast<int32_t>(random() % static_cast<unsigned>(labels));
  return volume;
}

// Kinds on midpoint surfaces agree with the boundary topology.
TEST(TopologyTest, KindsMatchTheBoundaryTopology) {
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    MemoryVolume volume = randomVolume(4, 4, seed);
    const SurfaceMesh surface = extractMidpointSurface(volume).mesh;
    const MeshTopology topology = analyzeTopology(surface);
    const EditableMesh mesh(surface);
    TopologyScratch scratch;
    std::vector<int> curveEdgeCount(surface.vertices.size(), 0);
    for (const BoundaryEdge& edge : topology.boundaryEdges) {
      for (size_t i = 0; i + 1 < edge.vertices.size(); ++i) {
        ++curveEdgeCount[static_cast<size_t>(edge.vertices[i])];
        ++curveEdgeCount[static_cast<size_t>(edge.vertices[i + 1])];
      }
    }
    int curve = 0, fixed = 0;
    for (int32_t v = 0; v < mesh.vertexSlots(); ++v) {
      const int n = curveEdgeCount[static_cast<size_t>(v)];
      const VertexKind expected = n == 0 ? VertexKind::kManifold : n == 2 ? VertexKind::kCurve : VertexKind::kFixed;
      ASSERT_EQ(classifyVertex(mesh, v, scratch), expected) << "vertex " << v;
      curve += expected == VertexKind::kCurve;
      fixed += expected == VertexKind::kFixed;
    }
    EXPECT_GT(curve, 0);
    EXPECT_GT(fixed, 0);
  }
}

// Contract greedily (geometry ignored) every edge the placement rule and the
// topology test allow, until none is left: after every contraction the
// surface keeps its structure (closed, consistently wound, three facets per
// boundary edge, four edges per boundary vertex, the same numbers of each).
TEST(TopologyTest, AllowedContractionsKeepTheBoundaryStructure) {
  int allowed = 0, refused = 0;
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    MemoryVolume volume = randomVolume(3, 3, seed);
    const SurfaceMesh surface = extractMidpointSurface(volume).mesh;
    const MeshTopology before = analyzeTopology(surface);
    ASSERT_TRUE(before.checks.propertyHolds());
    EditableMesh mesh(surface);
    TopologyScratch scratch;
    std::vector<Neighbour> neighbours;
    std::vector<int32_t> edgeTriangles, killed;
    for (bool progress = true; progress;) {
      progress = false;
      for (int32_t a = 0; a < mesh.vertexSlots(); ++a) {
        if (!mesh.vertexAlive(a)) continue;
        collectNeighbours(mesh, a, neighbours);
        for (const Neighbour& n : neighbours) {
          const int32_t b = n.vertex;
          const EdgeKind edge = classifyEdge(mesh, a, b, edgeTriangles);
          const Placement placement =
              collapsePlacement(edge, classifyVertex(mesh, a, scratch), classifyVertex(mesh, b, scratch));
          if (placement == Placement::kNever) continue;
          if (!collapsePreservesTopology(mesh, a, b, scratch)) {
            ++refused;
            continue;
          }
          ++allowed;
          const bool keepSecond = placement == Placement::kKeepSecond;
          const int32_t kept = keepSecond ? b : a, removed = keepSecond ? a : b;
          killed.clear();
          mesh.collapseEdge(kept, removed, mesh.position(kept), killed);
          ASSERT_EQ(killed.size(), edge == EdgeKind::kCurve ? 3u : 2u);
          const MeshTopology after = analyzeTopology(mesh.compact());
          ASSERT_TRUE(after.checks.propertyHolds()) << "edge " << a << "-" << b;
          ASSERT_EQ(after.facets.size(), before.facets.size());
          ASSERT_EQ(after.boundaryEdges.size(), before.boundaryEdges.size());
          ASSERT_EQ(after.boundaryVertices.size(), before.boundaryVertices.size());
          progress = true;
          break;  // a's neighbourhood changed
        }
      }
    }
  }
  EXPECT_GT(allowed, 300);
  EXPECT_GT(refused, 100);
}

}  // namespace
}  // namespace grainmesh
