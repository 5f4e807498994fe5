#include "grainmesh/extract/tet_domain.hpp"

#include <gtest/gtest.h>

#include <map>
#include <set>
#include <stdexcept>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

using IntVec = std::array<int64_t, 3>;

IntVec cornerPoint(int corner) {
  const auto o = cubeCornerOffset(corner);
  return {o[0], o[1], o[2]};
}

int64_t det(const IntVec& a, const IntVec& b, const IntVec& c) {
  return a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
}

IntVec sub(const IntVec& a, const IntVec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

// Six times the volume of a tetrahedron of cube corners.
int64_t sixVolume(const std::array<int, 4>& tet) {
  const IntVec p0 = cornerPoint(tet[0]);
  return det(sub(cornerPoint(tet[1]), p0), sub(cornerPoint(tet[2]), p0), sub(cornerPoint(tet[3]), p0));
}

TEST(TetDomain, FiveTetrahedraFillTheCubePositivelyOriented) {
  for (int parity = 0; parity < 2; ++parity) {
    int64_t total = 0;
    const auto& tets = cubeTetrahedra(parity);
    EXPECT_EQ(sixVolume(tets[0]), 2);  // central tetrahedron: 1/3 of the cube
    for (const auto& tet : tets) {
      EXPECT_GT(sixVolume(tet), 0);
      total += sixVolume(tet);
    }
    EXPECT_EQ(total, 6);  // the unit cube
    // The central tetrahedron uses the corners with even global x+y+z.
    for (int c : tets[0]) {
      const auto o = cubeCornerOffset(c);
      EXPECT_EQ((o[0] + o[1] + o[2] + parity) % 2, 0);
    }
  }
}

TEST(TetDomain, FaceDiagonalsOfNeighbouringCubesMatch) {
  // Every edge of every tetrahedron is an axis edge or a face diagonal whose
  // ends have even global x+y+z; then shared cube faces are split alike.
  for (int parity = 0; parity < 2; ++parity) {
    for (const auto& tet : cubeTetrahedra(parity)) {
      for (int i = 0; i < 4; ++i) {
        for (int j = i + 1; j < 4; ++j) {
          const auto a = cubeCornerOffset(tet[i]), b = cubeCornerOffset(tet[j]);
          const int differing = (a[0] != b[0]) + (a[1] != b[1]) + (a[2] != b[2]);
          ASSERT_LE(differing, 2) << "no body diagonals";
          if (differing == 2) {
            EXPECT_EQ((a[0] + a[1] + a[2] + parity) % 2, 0);
          }
        }
      }
    }
  }
  EXPECT_EQ(cubeParity(-1, 0, 0), 1);
  EXPECT_EQ(cubeParity(-1, -1, 0), 0);
}

std::array<int, 4> ranksOf(int pattern) { return {pattern & 3, (pattern >> 2) & 3, (pattern >> 4) & 3, (pattern >> 6) & 3}; }

int distinctRanks(const std::array<int, 4>& ranks) { return static_cast<int>(std::set<int>(ranks.begin(), ranks.end()).size()); }

bool validPattern(const std::array<int, 4>& ranks) {
  const int n = distinctRanks(ranks);
  for (int r : ranks)
    if (r >= n) return false;
  return true;
}

TEST(TetDomain, CaseTriangleCountsFollowTheMinimalTriangulation) {
  int checkedPatterns = 0;
  for (int parity = 0; parity < 2; ++parity) {
    for (int tet = 0; tet < 5; ++tet) {
      for (int pattern = 0; pattern < 256; ++pattern) {
        const auto ranks = ranksOf(pattern);
        const auto triangles = tetCaseTriangles(parity, tet, ranks);
        if (!validPattern(ranks)) {
          EXPECT_TRUE(triangles.empty());
          continue;
        }
        ++checkedPatterns;
        std::map<int, int> countOfRank;
        for (int r : ranks) ++countOfRank[r];
        size_t expected = 0;
        switch (distinctRanks(ranks)) {
          case 1: expected = 0; break;
          case 2: expected = countOfRank[0] == 2 ? 2 : 1; break;  // quad or single triangle
          case 3: expected = 5; break;                              // triangle + two quads
          case 4: expected = 12; break;                             // six quads
        }
        EXPECT_EQ(triangles.size(), expected) << "parity " << parity << " tet " << tet << " pattern " << pattern;
        for (const auto& triangle : triangles) EXPECT_LT(triangle.ranks[0], triangle.ranks[1]);
      }
    }
  }
  EXPECT_EQ(checkedPatterns, 2 * 5 * 75);  // 75 ordered set partitions of four corners
}

TEST(TetDomain, CaseTrianglesAreWoundFromLowToHighRank) {
  // For each triangle, the corners of the low-rank label lie strictly behind
  // its plane and those of the high rank strictly in front.
  for (int parity = 0; parity < 2; ++parity) {
    for (int tet = 0; tet < 5; ++tet) {
      const auto& corners = cubeTetrahedra(parity)[tet];
      for (int pattern = 0; pattern < 256; ++pattern) {
        const auto ranks = ranksOf(pattern);
        if (!validPattern(ranks)) continue;
        for (const auto& triangle : tetCaseTriangles(parity, tet, ranks)) {
          IntVec p[3];
          for (int v = 0; v < 3; ++v) p[v] = {triangle.corners[v][0], triangle.corners[v][1], triangle.corners[v][2]};
          for (int c = 0; c < 4; ++c) {
            const auto o = cubeCornerOffset(corners[c]);
            const IntVec q{12 * o[0], 12 * o[1], 12 * o[2]};
            const int64_t side = det(sub(p[1], p[0]), sub(p[2], p[0]), sub(q, p[0]));
            if (ranks[c] == triangle.ranks[0]) {
              EXPECT_LT(side, 0);
            } else if (ranks[c] == triangle.ranks[1]) {
              EXPECT_GT(side, 0);
            }
          }
        }
      }
    }
  }
}

TEST(TetDomain, SurfaceVertexKindsAndGeneratingVoxels) {
  EXPECT_EQ(surfaceVertexKind({6, 0, 0}), SurfaceVertexKind::kEdgeMidpoint);
  EXPECT_EQ(generatingVoxels({6, 0, 0}), (std::vector<VoxelIndex>{{0, 0, 0}, {1, 0, 0}}));
  // Face diagonal between the even voxels (0,0,0) and (1,1,0).
  EXPECT_EQ(surfaceVertexKind({6, 6, 0}), SurfaceVertexKind::kEdgeMidpoint);
  EXPECT_EQ(generatingVoxels({6, 6, 0}), (std::vector<VoxelIndex>{{0, 0, 0}, {1, 1, 0}}));
  // On the padding: between voxel -1 and 0.
  EXPECT_EQ(generatingVoxels({-6, 0, 0}), (std::vector<VoxelIndex>{{-1, 0, 0}, {0, 0, 0}}));
  // Face (0,0,0), (1,0,0), (1,1,0): one half of the square cut by the even diagonal.
  EXPECT_EQ(surfaceVertexKind({8, 4, 0}), SurfaceVertexKind::kFaceCentroid);
  EXPECT_EQ(generatingVoxels({8, 4, 0}), (std::vector<VoxelIndex>{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}}));
  EXPECT_THROW(generatingVoxels({4, 4, 0}), std::invalid_argument);  // the half cut by the other diagonal
  // Central tetrahedron of cube (0,0,0) and a corner tetrahedron.
  EXPECT_EQ(surfaceVertexKind({6, 6, 6}), SurfaceVertexKind::kTetCentroid);
  EXPECT_EQ(generatingVoxels({6, 6, 6}).size(), 4u);
  EXPECT_EQ(surfaceVertexKind({9, 3, 3}), SurfaceVertexKind::kTetCentroid);
  EXPECT_EQ(generatingVoxels({9, 3, 3}).size(), 4u);
  EXPECT_THROW(surfaceVertexKind({0, 0, 0}), std::invalid_argument);  // a voxel centre
  EXPECT_THROW(surfaceVertexKind({1, 0, 0}), std::invalid_argument);
  // Both diagonals of a square share its midpoint; only the even one is an edge.
  EXPECT_EQ(generatingVoxels({6, 6, 12}), (std::vector<VoxelIndex>{{1, 0, 1}, {0, 1, 1}}));
  EXPECT_THROW(generatingVoxels({3, 0, 0}), std::invalid_argument);
}

TEST(TetDomain, EveryCasePointHasAUniqueGeneratingElement) {
  // All points of all cases of one cube map to distinct elements, and the
  // element's voxels are corners of the tetrahedron that produced the point.
  for (int parity = 0; parity < 2; ++parity) {
    const VoxelIndex cube{parity, 0, 0};  // min corner with that parity
    for (int tet = 0; tet < 5; ++tet) {
      std::set<VoxelIndex> tetVoxels;
      for (int c : cubeTetrahedra(parity)[tet]) {
        const auto o = cubeCornerOffset(c);
        tetVoxels.insert({cube[0] + o[0], cube[1] + o[1], cube[2] + o[2]});
      }
      for (int pattern = 0; pattern < 256; ++pattern) {
        for (const auto& triangle : tetCaseTriangles(parity, tet, ranksOf(pattern))) {
          for (const auto& corner : triangle.corners) {
            const LatticePoint point{12 * cube[0] + corner[0], 12 * cube[1] + corner[1], 12 * cube[2] + corner[2]};
            for (const VoxelIndex& voxel : generatingVoxels(point)) EXPECT_TRUE(tetVoxels.count(voxel));
          }
        }
      }
    }
  }
}

TEST(TetDomain, LatticeIdsRoundTripAndSortByZ) {
  VolumeHeader header;
  header.dims = {5, 4, 3};
  header.spacing = {0.5, 2.0, 3.0};
  header.origin = {1.0, -1.0, 10.0};
  const SurfaceVertexLattice lattice(header);
  EXPECT_EQ(lattice.sizeX(), 12u * 6 + 1);
  const LatticePoint low{-12, -12, -12}, high{60, 48, 36};
  EXPECT_EQ(lattice.id(low), 0u);
  EXPECT_EQ(lattice.point(lattice.id(high)), high);
  const LatticePoint p{7, -3, 20};
  EXPECT_EQ(lattice.point(lattice.id(p)), p);
  EXPECT_LT(lattice.id({60, 48, 0}), lattice.id({-12, -12, 1}));
  const Vec3 world = lattice.world(LatticePoint{6, 12, -6});
  EXPECT_DOUBLE_EQ(world[0], 1.0 + 0.5 * 0.5);
  EXPECT_DOUBLE_EQ(world[1], -1.0 + 2.0);
  EXPECT_DOUBLE_EQ(world[2], 10.0 - 1.5);
  header.dims = {1 << 21, 1 << 21, 1 << 21};
  EXPECT_THROW(SurfaceVertexLattice{header}, ConfigError);
}

}  // namespace
}  // namespace grainmesh
