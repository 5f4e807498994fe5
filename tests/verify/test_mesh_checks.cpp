// Mesh checks on small hand-made configurations.
#include "grainmesh/verify/mesh_checks.hpp"

#include <gtest/gtest.h>

#include "grainmesh/errors.hpp"
#include "verify/verify_fixtures.hpp"

namespace grainmesh {
namespace {

TriangleGrid gridFor(const SurfaceMesh& mesh, double cell = 0.5) {
  TriangleGridOptions options;
  options.cellSize = {cell, cell, cell};
  return TriangleGrid::build(mesh, options);
}

IntersectionStats intersections(const SurfaceMesh& mesh) { return checkSelfIntersections(mesh, gridFor(mesh), {}); }

SurfaceMesh twoTriangles(std::array<Vec3, 6> points, std::array<int32_t, 6> corners) {
  SurfaceMesh mesh;
  mesh.vertices.assign(points.begin(), points.end());
  mesh.triangles = {{corners[0], corners[1], corners[2]}, {corners[3], corners[4], corners[5]}};
  mesh.triangleLabels = {{0, 1}, {0, 1}};
  return mesh;
}

TEST(MeshChecks, CrossingPairIsOneIntersection) {
  const SurfaceMesh mesh = twoTriangles({Vec3{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, 0.5, -1}, {0.5, 0.5, 1}, {1.5, -1, 0.3}},
                                        {0, 1, 2, 3, 4, 5});
  const IntersectionStats stats = intersections(mesh);
  EXPECT_EQ(stats.intersectingPairs, 1);
  ASSERT_EQ(stats.listed.size(), 1u);
  EXPECT_EQ(stats.listed[0].first, 0);
  EXPECT_EQ(stats.listed[0].second, 1);
}

TEST(MeshChecks, SharedVerticesAndEdgesAreAllowedButFoldsAndTouchesAreNot) {
  // A fan around a vertex and a flat pair across an edge: no intersections.
  EXPECT_EQ(intersections(twoTriangles({Vec3{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0.2}, {0, -1, 0.5}, {9, 9, 9}},
                                       {0, 1, 2, 0, 3, 4}))
                .intersectingPairs,
            0);
  EXPECT_EQ(intersections(twoTriangles({Vec3{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, -1, 0}, {9, 9, 9}, {9, 9, 8}},
                                       {0, 1, 2, 1, 0, 3}))
                .intersectingPairs,
            0);
  // Folded onto each other across the shared edge.
  EXPECT_EQ(intersections(twoTriangles({Vec3{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0.5, 0}, {9, 9, 9}, {9, 9, 8}},
                                       {0, 1, 2, 1, 0, 3}))
                .intersectingPairs,
            1);
  // Sharing a vertex but cutting through each other.
  EXPECT_EQ(intersections(twoTriangles({Vec3{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.4, 0.4, -1}, {0.4, 0.4, 1}, {9, 9, 9}},
                                       {0, 1, 2, 0, 3, 4}))
                .intersectingPairs,
            1);
  // A T-junction: a vertex of one lies on the other without being shared.
  EXPECT_EQ(intersections(twoTriangles({Vec3{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.25, 0.25, 0}, {0.25, 0.25, 1}, {1, 1, 1}},
                                       {0, 1, 2, 3, 4, 5}))
                .intersectingPairs,
            1);
  // The same triangle twice.
  const IntersectionStats duplicate = intersections(
      twoTriangles({Vec3{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {9, 9, 9}, {9, 9, 8}, {9, 8, 9}}, {0, 1, 2, 2, 1, 0}));
  EXPECT_EQ(duplicate.intersectingPairs, 1);
  EXPECT_EQ(duplicate.duplicateTriangles, 1);
}

TEST(MeshChecks, NearlyTouchingPairIsDecidedExactly) {
  // The second triangle's lowest corner is one ulp above the first's plane.
  const double above = std::nextafter(0.0, 1.0);
  EXPECT_EQ(intersections(twoTriangles({Vec3{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, 0.5, above}, {1, 0.5, 1}, {0.5, 1, 1}},
                                       {0, 1, 2, 3, 4, 5}))
                .intersectingPairs,
            0);
  EXPECT_EQ(intersections(twoTriangles({Vec3{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5, 0.5, 0}, {1, 0.5, 1}, {0.5, 1, 1}},
                                       {0, 1, 2, 3, 4, 5}))
                .intersectingPairs,
            1);
}

SurfaceMesh edgeFan(const std::vector<std::array<int32_t, 2>>& labels, const std::vector<bool>& forward) {
  // Triangles around the edge (0,0,0)-(0,0,1), one per label pair.
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {0, 0, 1}};
  for (size_t i = 0; i < labels.size(); ++i) {
    const double angle = 2.0 * 3.141592653589793 * static_cast<double>(i) / static_cast<double>(labels.size());
    mesh.vertices.push_back({std::cos(angle), std::sin(angle), 0.5});
    const auto far = static_cast<int32_t>(mesh.vertices.size() - 1);
    mesh.triangles.push_back(forward[i] ? std::array<int32_t, 3>{0, 1, far} : std::array<int32_t, 3>{1, 0, far});
    mesh.triangleLabels.push_back(labels[i]);
  }
  return mesh;
}

TEST(MeshChecks, EdgeClassification) {
  // Three regions around an edge: wedges 0 (between fins 2 and 0), 1, 2 in
  // counterclockwise order about +z. Fin 0 separates 0|1, fin 1 1|2, fin 2 0|2.
  // A fin (0, 1, far) has its normal along the counterclockwise direction;
  // it must point from label0 into label1.
  {
    // Fin 0: from wedge 0 (clockwise side) into 1: forward. Fin 1: 1 into 2:
    // forward. Fin 2: wedge 2 on its clockwise side, 0 beyond: from 0 into 2
    // is clockwise: backward.
    const EdgeCheckStats stats = checkEdges(edgeFan({{0, 1}, {1, 2}, {0, 2}}, {true, true, false}), {});
    EXPECT_EQ(stats.boundaryEdges, 1);
    EXPECT_EQ(stats.windingErrors, 0);
    EXPECT_EQ(stats.nonManifoldEdges, 0);
    EXPECT_EQ(stats.openEdges, 6);  // the fins' outer edges
  }
  {
    const EdgeCheckStats stats = checkEdges(edgeFan({{0, 1}, {1, 2}, {0, 2}}, {true, true, true}), {});
    EXPECT_EQ(stats.boundaryEdges, 1);
    EXPECT_EQ(stats.windingErrors, 1);
  }
  {
    // Two triangles of different label pairs: the facets do not close up.
    const EdgeCheckStats stats = checkEdges(edgeFan({{0, 1}, {1, 2}}, {true, false}), {});
    EXPECT_EQ(stats.nonManifoldEdges, 1);
    EXPECT_EQ(stats.boundaryEdges, 0);
    ASSERT_EQ(stats.listedNonManifold.size(), 1u);
    EXPECT_EQ(stats.listedNonManifold[0].v0, 0);
    EXPECT_EQ(stats.listedNonManifold[0].v1, 1);
  }
  {
    // Four fins of one label pair: a pinch of two facets.
    const EdgeCheckStats stats = checkEdges(edgeFan({{0, 1}, {0, 1}, {0, 1}, {0, 1}}, {true, false, true, false}), {});
    EXPECT_EQ(stats.nonManifoldEdges, 1);
  }
  {
    // Four regions around one edge, cyclically: a boundary edge of four facets.
    const EdgeCheckStats stats =
        checkEdges(edgeFan({{0, 1}, {1, 2}, {2, 3}, {0, 3}}, {true, true, true, false}), {});
    EXPECT_EQ(stats.boundaryEdges, 1);
    EXPECT_EQ(stats.boundaryEdgesWithMoreThanThreeFacets, 1);
    EXPECT_EQ(stats.windingErrors, 0);
  }
  {
    // A manifold edge run the same way by both triangles.
    const EdgeCheckStats stats = checkEdges(edgeFan({{0, 1}, {0, 1}}, {true, true}), {});
    EXPECT_EQ(stats.manifoldEdges, 1);
    EXPECT_EQ(stats.windingErrors, 1);
  }
}

TEST(MeshChecks, ClosedBlockSurfaceIsClean) {
  using testing::voxelSplits;
  // Two abutting blocks (labels 1, 2) in void. The shared face is 3 x 2
  // quads; its border, where 1|2, 1|void and 2|void meet, is a closed curve
  // of 2 * (3 + 2) = 10 segments whose vertices all have boundary degree 2.
  const SurfaceMesh mesh = testing::blockSurface({voxelSplits(2), voxelSplits(3), voxelSplits(2)},
                                                 [](int i, int, int) { return i == 0 ? 1 : 2; });
  const MeshCheckStats stats = checkMesh(mesh, gridFor(mesh), {});
  EXPECT_EQ(stats.degenerateTriangles, 0);
  EXPECT_EQ(stats.badLabelTriangles, 0);
  EXPECT_EQ(stats.edges.openEdges, 0);
  EXPECT_EQ(stats.edges.nonManifoldEdges, 0);
  EXPECT_EQ(stats.edges.windingErrors, 0);
  EXPECT_EQ(stats.edges.boundaryEdges, 10);
  EXPECT_EQ(stats.edges.boundaryVertices, 0);
  EXPECT_EQ(stats.intersections.intersectingPairs, 0);
  // Right isosceles triangles only.
  EXPECT_EQ(stats.quality.minAngleHistogram[9], static_cast<int64_t>(mesh.triangles.size()));
  EXPECT_NEAR(stats.quality.smallestAngle, 45.0, 1e-9);
}

TEST(MeshChecks, DegenerateAndBadLabelTriangles) {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {0, 1, 0}};
  mesh.triangles = {{0, 1, 2}, {0, 0, 3}, {0, 1, 3}};
  mesh.triangleLabels = {{0, 1}, {0, 1}, {1, 1}};
  const MeshCheckStats stats = checkMesh(mesh, gridFor(mesh), {});
  EXPECT_EQ(stats.degenerateTriangles, 2);
  EXPECT_EQ(stats.listedDegenerate, (std::vector<int32_t>{0, 1}));
  EXPECT_EQ(stats.badLabelTriangles, 1);
  EXPECT_EQ(stats.listedBadLabels, (std::vector<int32_t>{2}));
}

TEST(MeshChecks, RejectsOutOfRangeIndices) {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.triangles = {{0, 1, 3}};
  mesh.triangleLabels = {{0, 1}};
  EXPECT_THROW(validateMeshIndices(mesh), InputError);
}

}  // namespace
}  // namespace grainmesh
