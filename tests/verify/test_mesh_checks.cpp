// Mesh checks on small hand-made configurations.
#include "grainmesh/verify/mesh_checks.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <map>
#include <random>

#include "grainmesh/errors.hpp"
#include "grainmesh/mesh/predicates.hpp"
#include "verify/fast_predicates.hpp"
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

// Every pair of non-degenerate triangles, tested with the expansion
// predicates: the intersecting pairs (ascending) and the duplicates.
struct BruteForce {
  std::vector<TrianglePair> intersecting;
  int64_t duplicates = 0;
};
BruteForce bruteForceIntersections(const SurfaceMesh& mesh) {
  BruteForce result;
  const auto& P = mesh.vertices;
  auto degenerate = [&](const std::array<int32_t, 3>& t) {
    return t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || isDegenerateTriangle(P[t[0]], P[t[1]], P[t[2]]);
  };
  for (int32_t s = 0; s < static_cast<int32_t>(mesh.triangles.size()); ++s) {
    const auto& S = mesh.triangles[s];
    if (degenerate(S)) continue;
    for (int32_t t = s + 1; t < static_cast<int32_t>(mesh.triangles.size()); ++t) {
      const auto& T = mesh.triangles[t];
      if (degenerate(T)) continue;
      int shared = 0;
      for (int32_t a : S) shared += (a == T[0] || a == T[1] || a == T[2]) ? 1 : 0;
      bool meets = false;
      if (shared == 3) {
        meets = true;
        ++result.duplicates;
      } else if (shared == 0) {
        meets = trianglesIntersect(P[S[0]], P[S[1]], P[S[2]], P[T[0]], P[T[1]], P[T[2]]);
      } else {
        // Rotate S so that its shared corners come first.
        int i = 0;
        auto inT = [&](int32_t a) { return a == T[0] || a == T[1] || a == T[2]; };
        if (shared == 2) {
          while (inT(S[i])) ++i;  // the corner not shared
          const int32_t u = S[(i + 1) % 3], v = S[(i + 2) % 3];
          int j = 0;
          while (T[j] == u || T[j] == v) ++j;
          meets = trianglesOverlapBeyondSharedEdge(P[u], P[v], P[S[i]], P[T[j]]);
        } else {
          while (!inT(S[i])) ++i;
          int j = 0;
          while (T[j] != S[i]) ++j;
          meets = trianglesOverlapBeyondSharedVertex(P[S[i]], P[S[(i + 1) % 3]], P[S[(i + 2) % 3]], P[T[(j + 1) % 3]],
                                                     P[T[(j + 2) % 3]]);
        }
      }
      if (meets) result.intersecting.push_back({s, t});
    }
  }
  return result;
}

// Small meshes on a coarse lattice from a small vertex pool (many shared
// vertices and edges, coplanar fans, corners on other triangles' planes,
// duplicates). With `nudged`, some vertices move by an ulp (near-touching
// pairs; also no fixed-point mode for the exact signs).
SurfaceMesh randomLatticeMesh(uint64_t seed, int vertexCount, int triangleCount, bool nudged = true) {
  std::mt19937_64 random(seed);
  std::uniform_int_distribution<int> step(0, 6), pick(0, vertexCount - 1), nudge(0, 7);
  SurfaceMesh mesh;
  for (int v = 0; v < vertexCount; ++v) {
    Vec3 p{step(random) * 0.5, step(random) * 0.5, step(random) * 0.25};
    // (Not to a subnormal: the expansion predicates assume no underflow.)
    if (nudge(random) == 0 && nudged) p[2] = p[2] == 0 ? 0x1p-50 : std::nextafter(p[2], 10.0);
    mesh.vertices.push_back(p);
  }
  for (int t = 0; t < triangleCount; ++t) {
    mesh.triangles.push_back({pick(random), pick(random), pick(random)});
    mesh.triangleLabels.push_back({0, 1});
  }
  return mesh;
}

TEST(MeshChecks, SelfIntersectionsMatchBruteForceOnRandomMeshes) {
  int64_t totalIntersecting = 0, totalDuplicates = 0;
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    // Odd seeds nudged; even seeds on the lattice (fixed-point signs).
    const SurfaceMesh mesh = randomLatticeMesh(seed, seed % 4 < 2 ? 24 : 60, 90, seed % 2 == 1);
    if (seed % 2 == 0) {
      ASSERT_TRUE(verify_detail::ExactSigns::forMesh(mesh).fixedPoint());
    }
    const BruteForce expected = bruteForceIntersections(mesh);
    totalIntersecting += static_cast<int64_t>(expected.intersecting.size());
    totalDuplicates += expected.duplicates;
    for (double cell : {0.3, 0.5, 1.0, 4.0}) {
      const TriangleGrid grid = gridFor(mesh, cell);
      const IntersectionStats stats = checkSelfIntersections(mesh, grid, {.maxListed = 100000});
      ASSERT_EQ(stats.intersectingPairs, static_cast<int64_t>(expected.intersecting.size())) << seed << " " << cell;
      ASSERT_EQ(stats.duplicateTriangles, expected.duplicates) << seed << " " << cell;
      ASSERT_EQ(stats.listed.size(), expected.intersecting.size());
      for (size_t i = 0; i < stats.listed.size(); ++i) {
        ASSERT_EQ(stats.listed[i].first, expected.intersecting[i].first) << seed << " " << cell << " " << i;
        ASSERT_EQ(stats.listed[i].second, expected.intersecting[i].second) << seed << " " << cell << " " << i;
      }
      // Candidates: each pair once, at most the pairs with touching boxes.
      ASSERT_GE(stats.candidatePairs, stats.intersectingPairs);
    }
  }
  // The generator makes both kinds common.
  EXPECT_GT(totalIntersecting, 1000);
  EXPECT_GT(totalDuplicates, 0);
}

TEST(MeshChecks, CandidatePairsAreCountedOncePerPair) {
  // A closed block surface: every pair with overlapping bounding boxes is
  // listed in a common cell (the boxes are faces of a lattice), so the
  // candidates are exactly those pairs whatever the cell size.
  using testing::voxelSplits;
  const SurfaceMesh mesh = testing::blockSurface({voxelSplits(3), voxelSplits(2), voxelSplits(2)},
                                                 [](int i, int j, int) { return i + j == 2 ? 2 : 1; });
  int64_t overlapping = 0;
  for (size_t s = 0; s < mesh.triangles.size(); ++s) {
    for (size_t t = s + 1; t < mesh.triangles.size(); ++t) {
      bool overlap = true;
      for (int k = 0; k < 3; ++k) {
        auto extent = [&](size_t i) {
          const auto& c = mesh.triangles[i];
          return std::minmax({mesh.vertices[c[0]][k], mesh.vertices[c[1]][k], mesh.vertices[c[2]][k]});
        };
        const auto [sLow, sHigh] = extent(s);
        const auto [tLow, tHigh] = extent(t);
        overlap = overlap && !(sHigh < tLow || tHigh < sLow);
      }
      overlapping += overlap ? 1 : 0;
    }
  }
  for (double cell : {0.25, 0.5, 1.0, 2.0}) {
    const IntersectionStats stats = checkSelfIntersections(mesh, gridFor(mesh, cell), {});
    EXPECT_EQ(stats.intersectingPairs, 0);
    EXPECT_EQ(stats.candidatePairs, overlapping) << cell;
  }
}

TEST(MeshChecks, ResultsDoNotDependOnTheThreadCount) {
  // Clusters side by side: several chunks of vertices, cells and large
  // triangles for the threads to share.
  SurfaceMesh mesh;
  for (uint64_t seed = 1; seed <= 120; ++seed) {
    const SurfaceMesh part = randomLatticeMesh(seed, 40, 60, false);
    const auto base = static_cast<int32_t>(mesh.vertices.size());
    for (const Vec3& p : part.vertices) mesh.vertices.push_back({p[0] + 4.0 * static_cast<double>(seed), p[1], p[2]});
    for (const auto& t : part.triangles) mesh.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
    mesh.triangleLabels.insert(mesh.triangleLabels.end(), part.triangleLabels.begin(), part.triangleLabels.end());
  }
  auto run = [&](int threads) {
    tbb::global_control control(tbb::global_control::max_allowed_parallelism, threads);
    return checkMesh(mesh, gridFor(mesh, 0.5), {.maxListed = 50});
  };
  const MeshCheckStats one = run(1), two = run(2);
  EXPECT_GT(one.intersections.intersectingPairs, 50);
  EXPECT_EQ(one.intersections.candidatePairs, two.intersections.candidatePairs);
  EXPECT_EQ(one.intersections.intersectingPairs, two.intersections.intersectingPairs);
  ASSERT_EQ(one.intersections.listed.size(), two.intersections.listed.size());
  for (size_t i = 0; i < one.intersections.listed.size(); ++i) {
    EXPECT_EQ(one.intersections.listed[i].first, two.intersections.listed[i].first);
    EXPECT_EQ(one.intersections.listed[i].second, two.intersections.listed[i].second);
  }
  EXPECT_EQ(one.edges.edges, two.edges.edges);
  EXPECT_EQ(one.edges.nonManifoldEdges, two.edges.nonManifoldEdges);
  EXPECT_EQ(one.edges.boundaryVertices, two.edges.boundaryVertices);
  ASSERT_EQ(one.edges.listedNonManifold.size(), two.edges.listedNonManifold.size());
  for (size_t i = 0; i < one.edges.listedNonManifold.size(); ++i) {
    EXPECT_EQ(one.edges.listedNonManifold[i].v0, two.edges.listedNonManifold[i].v0);
    EXPECT_EQ(one.edges.listedNonManifold[i].v1, two.edges.listedNonManifold[i].v1);
  }
}

TEST(MeshChecks, EdgesFromVertexStarsMatchASortOfAllEdgeUses) {
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    const SurfaceMesh mesh = randomLatticeMesh(seed, 30, 120);
    // Edge -> incident triangles, skipping triangles with a repeated vertex.
    std::map<std::pair<int32_t, int32_t>, int> uses;
    for (const auto& t : mesh.triangles) {
      if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
      for (int i = 0; i < 3; ++i) ++uses[std::minmax(t[i], t[(i + 1) % 3])];
    }
    int64_t open = 0;
    std::vector<EdgeRecord> listedOpen;
    for (const auto& [edge, count] : uses) {
      if (count != 1) continue;
      ++open;
      if (listedOpen.size() < 7) listedOpen.push_back({edge.first, edge.second, 1});
    }
    const VertexStars stars = VertexStars::build(mesh);
    const EdgeCheckStats stats = checkEdges(mesh, stars, {.maxListed = 7});
    EXPECT_EQ(stats.edges, static_cast<int64_t>(uses.size()));
    EXPECT_EQ(stats.openEdges, open);
    EXPECT_EQ(stats.edges, stats.openEdges + stats.manifoldEdges + stats.boundaryEdges + stats.nonManifoldEdges);
    ASSERT_EQ(stats.listedOpen.size(), listedOpen.size());
    for (size_t i = 0; i < listedOpen.size(); ++i) {
      EXPECT_EQ(stats.listedOpen[i].v0, listedOpen[i].v0);
      EXPECT_EQ(stats.listedOpen[i].v1, listedOpen[i].v1);
    }
    // Each star lists the triangles around its vertex, ascending.
    for (int32_t v = 0; v < stars.vertexCount(); ++v) {
      std::vector<int32_t> expected;
      for (int32_t t = 0; t < static_cast<int32_t>(mesh.triangles.size()); ++t) {
        const auto& c = mesh.triangles[t];
        if (c[0] == c[1] || c[1] == c[2] || c[0] == c[2]) continue;
        if (c[0] == v || c[1] == v || c[2] == v) expected.push_back(t);
      }
      const auto star = stars.around(v);
      EXPECT_EQ(std::vector<int32_t>(star.begin(), star.end()), expected);
    }
  }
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
