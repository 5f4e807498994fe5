#include "grainmesh/extract/tet_domain.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>
#include <tuple>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

using IntVec = std::array<int64_t, 3>;

IntVec cornerPoint(int corner) {
  const auto o = cubeCornerOffset(corner);
  return {kLatticeScale * o[0], kLatticeScale * o[1], kLatticeScale * o[2]};
}

IntVec sub(const IntVec& a, const IntVec& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
IntVec cross(const IntVec& a, const IntVec& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
int64_t dot(const IntVec& a, const IntVec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

std::array<std::array<std::array<int, 4>, 5>, 2> buildCubeTetrahedra() {
  // Central tetrahedron on the even (parity 0) or odd local corners, then one
  // corner tetrahedron at each remaining corner with its three neighbours.
  const std::array<std::array<std::array<int, 4>, 5>, 2> unoriented{{
      {{{0, 3, 5, 6}, {1, 0, 3, 5}, {2, 0, 3, 6}, {4, 0, 5, 6}, {7, 3, 5, 6}}},
      {{{1, 2, 4, 7}, {0, 1, 2, 4}, {3, 1, 2, 7}, {5, 1, 4, 7}, {6, 2, 4, 7}}},
  }};
  auto tets = unoriented;
  for (auto& parityTets : tets) {
    for (auto& tet : parityTets) {
      const IntVec p0 = cornerPoint(tet[0]);
      const int64_t det = dot(sub(cornerPoint(tet[1]), p0), cross(sub(cornerPoint(tet[2]), p0), sub(cornerPoint(tet[3]), p0)));
      if (det < 0) std::swap(tet[2], tet[3]);
    }
  }
  return tets;
}

// ---------------------------------------------------------------- case tables

struct CaseTable {
  // [parity][tet][pattern], pattern = r0 + 4 r1 + 16 r2 + 64 r3.
  std::vector<TetCaseTriangle> triangles;
  std::array<std::array<std::array<std::pair<uint32_t, uint32_t>, 256>, 5>, 2> ranges{};
};

class CaseBuilder {
 public:
  CaseBuilder(const std::array<int, 4>& corners, const std::array<int, 4>& ranks,
              std::vector<TetCaseTriangle>& out)
      : ranks_(ranks), out_(out) {
    for (int i = 0; i < 4; ++i) points_[i] = cornerPoint(corners[i]);
  }

  // Midpoint (two corners), face centroid (three) or tetrahedron centroid (four).
  IntVec centre(std::initializer_list<int> corners) const {
    IntVec sum{0, 0, 0};
    for (int c : corners)
      for (int a = 0; a < 3; ++a) sum[a] += points_[c][a];
    const auto n = static_cast<int64_t>(corners.size());
    for (int a = 0; a < 3; ++a) {
      if (sum[a] % n != 0) throw std::logic_error("surface vertex off the 1/12 lattice");
      sum[a] /= n;
    }
    return sum;
  }

  // Adds the polygon separating the corners of rank `low` from those of rank
  // `high` (low < high), fan-triangulated from its first vertex, each triangle
  // wound so its normal points from the `low` corners towards the `high` ones.
  void polygon(const std::vector<IntVec>& vertices, int low, int high) {
    // Direction from the centroid of the low corners to that of the high ones
    // (scaled by both counts to stay integral).
    IntVec sumLow{0, 0, 0}, sumHigh{0, 0, 0};
    int64_t countLow = 0, countHigh = 0;
    for (int c = 0; c < 4; ++c) {
      if (ranks_[c] == low) {
        ++countLow;
        for (int a = 0; a < 3; ++a) sumLow[a] += points_[c][a];
      } else if (ranks_[c] == high) {
        ++countHigh;
        for (int a = 0; a < 3; ++a) sumHigh[a] += points_[c][a];
      }
    }
    IntVec direction{};
    for (int a = 0; a < 3; ++a) direction[a] = countLow * sumHigh[a] - countHigh * sumLow[a];
    for (size_t k = 1; k + 1 < vertices.size(); ++k) {
      std::array<IntVec, 3> triangle{vertices[0], vertices[k], vertices[k + 1]};
      const int64_t side = dot(cross(sub(triangle[1], triangle[0]), sub(triangle[2], triangle[0])), direction);
      if (side == 0) throw std::logic_error("degenerate marching-tetrahedra triangle");
      if (side < 0) std::swap(triangle[1], triangle[2]);
      TetCaseTriangle result{};
      for (int v = 0; v < 3; ++v)
        for (int a = 0; a < 3; ++a) result.corners[v][a] = static_cast<int8_t>(triangle[v][a]);
      result.ranks = {static_cast<uint8_t>(low), static_cast<uint8_t>(high)};
      out_.push_back(result);
    }
  }

 private:
  std::array<int, 4> ranks_;
  std::array<IntVec, 4> points_{};
  std::vector<TetCaseTriangle>& out_;
};

// Adds the triangles of one tetrahedron case (see tetCaseTriangles).
void buildCase(const std::array<int, 4>& corners, const std::array<int, 4>& ranks, std::vector<TetCaseTriangle>& out) {
  std::array<int, 4> count{};
  for (int r : ranks) ++count[r];
  const int distinct = static_cast<int>(std::count_if(count.begin(), count.end(), [](int n) { return n > 0; }));
  CaseBuilder build(corners, ranks, out);
  auto ordered = [](int a, int b) { return std::pair{std::min(a, b), std::max(a, b)}; };
  if (distinct == 2) {
    std::vector<int> low, high;
    for (int c = 0; c < 4; ++c) (ranks[c] == 0 ? low : high).push_back(c);
    if (low.size() == 1 || high.size() == 1) {
      // 1-3 split: the triangle through the three midpoints around the lone corner.
      const int lone = low.size() == 1 ? low[0] : high[0];
      std::vector<IntVec> triangle;
      for (int c = 0; c < 4; ++c)
        if (c != lone) triangle.push_back(build.centre({lone, c}));
      build.polygon(triangle, 0, 1);
    } else {
      // 2-2 split: the planar quad through the midpoints of the four mixed edges.
      const int a = low[0], b = low[1], c = high[0], d = high[1];
      build.polygon({build.centre({a, c}), build.centre({a, d}), build.centre({b, d}), build.centre({b, c})}, 0, 1);
    }
  } else if (distinct == 3) {
    int pairRank = 0;
    for (int r = 0; r < 3; ++r)
      if (count[r] == 2) pairRank = r;
    std::vector<int> pair, single;
    for (int c = 0; c < 4; ++c) (ranks[c] == pairRank ? pair : single).push_back(c);
    const int a1 = pair[0], a2 = pair[1], b = single[0], c = single[1];
    // The boundary-edge segment runs between the centroids of the two
    // three-label faces; all three pieces end on it.
    const IntVec f1 = build.centre({a1, b, c}), f2 = build.centre({a2, b, c});
    {
      auto [low, high] = ordered(ranks[b], ranks[c]);
      build.polygon({build.centre({b, c}), f1, f2}, low, high);
    }
    for (int single : {b, c}) {
      auto [low, high] = ordered(pairRank, ranks[single]);
      build.polygon({build.centre({a1, single}), build.centre({a2, single}), f2, f1}, low, high);
    }
  } else if (distinct == 4) {
    const IntVec centroid = build.centre({0, 1, 2, 3});
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        int k = -1, l = -1;
        for (int o = 0; o < 4; ++o) {
          if (o == i || o == j) continue;
          (k < 0 ? k : l) = o;
        }
        auto [low, high] = ordered(ranks[i], ranks[j]);
        build.polygon({build.centre({i, j}), build.centre({i, j, k}), centroid, build.centre({i, j, l})}, low, high);
      }
    }
  }
}

bool validRankPattern(const std::array<int, 4>& ranks) {
  const int top = *std::max_element(ranks.begin(), ranks.end());
  for (int r = 0; r <= top; ++r)
    if (std::find(ranks.begin(), ranks.end(), r) == ranks.end()) return false;
  return true;
}

const CaseTable& caseTable() {
  static const CaseTable table = [] {
    CaseTable built;
    for (int parity = 0; parity < 2; ++parity) {
      for (int tet = 0; tet < 5; ++tet) {
        for (int pattern = 0; pattern < 256; ++pattern) {
          const std::array<int, 4> ranks{pattern & 3, (pattern >> 2) & 3, (pattern >> 4) & 3, (pattern >> 6) & 3};
          const auto begin = static_cast<uint32_t>(built.triangles.size());
          if (validRankPattern(ranks)) buildCase(cubeTetrahedra(parity)[tet], ranks, built.triangles);
          built.ranges[parity][tet][pattern] = {begin, static_cast<uint32_t>(built.triangles.size())};
        }
      }
    }
    return built;
  }();
  return table;
}

}  // namespace

const std::array<std::array<int, 4>, 5>& cubeTetrahedra(int parity) {
  static const auto tets = buildCubeTetrahedra();
  return tets[parity & 1];
}

std::span<const TetCaseTriangle> tetCaseTriangles(int parity, int tet, const std::array<int, 4>& cornerRanks) {
  for (int r : cornerRanks)
    if (r < 0 || r > 3) return {};
  const int pattern = cornerRanks[0] | (cornerRanks[1] << 2) | (cornerRanks[2] << 4) | (cornerRanks[3] << 6);
  const CaseTable& table = caseTable();
  const auto [begin, end] = table.ranges[parity & 1][tet][pattern];
  return {table.triangles.data() + begin, table.triangles.data() + end};
}

SurfaceVertexKind surfaceVertexKind(const LatticePoint& point) {
  auto all = [&](int64_t divisor) {
    return std::all_of(point.begin(), point.end(), [&](int64_t g) { return g % divisor == 0; });
  };
  if (all(6)) {
    const auto halves = std::count_if(point.begin(), point.end(), [](int64_t g) { return g % 12 != 0; });
    if (halves == 1 || halves == 2) return SurfaceVertexKind::kEdgeMidpoint;
    if (halves == 3) return SurfaceVertexKind::kTetCentroid;  // a central tetrahedron
  } else if (all(4)) {
    return SurfaceVertexKind::kFaceCentroid;
  } else if (all(3)) {
    return SurfaceVertexKind::kTetCentroid;  // a corner tetrahedron
  }
  throw std::invalid_argument(fmt::format("lattice point ({}, {}, {}) is no domain edge, face or tetrahedron centre",
                                          point[0], point[1], point[2]));
}

std::vector<VoxelIndex> generatingVoxels(const LatticePoint& point) {
  // Search the (up to eight) cubes whose closure contains the point.
  auto floorDiv = [](int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); };
  std::array<std::vector<int64_t>, 3> candidates;
  for (int a = 0; a < 3; ++a) {
    const int64_t c = floorDiv(point[a], kLatticeScale);
    candidates[a].push_back(c);
    if (point[a] == c * kLatticeScale) candidates[a].push_back(c - 1);
  }
  for (int64_t cz : candidates[2]) {
    for (int64_t cy : candidates[1]) {
      for (int64_t cx : candidates[0]) {
        const VoxelIndex cube{cx, cy, cz};
        for (const auto& tet : cubeTetrahedra(cubeParity(cx, cy, cz))) {
          // Every subset of two or more tetrahedron corners is a domain element.
          for (int subset = 3; subset < 16; ++subset) {
            const int size = __builtin_popcount(static_cast<unsigned>(subset));
            if (size < 2) continue;
            LatticePoint sum{0, 0, 0};
            std::vector<VoxelIndex> voxels;
            for (int i = 0; i < 4; ++i) {
              if (!(subset & (1 << i))) continue;
              const auto o = cubeCornerOffset(tet[i]);
              VoxelIndex v{cube[0] + o[0], cube[1] + o[1], cube[2] + o[2]};
              voxels.push_back(v);
              for (int a = 0; a < 3; ++a) sum[a] += kLatticeScale * v[a];
            }
            bool match = true;
            for (int a = 0; a < 3; ++a) match = match && sum[a] == point[a] * size;
            if (!match) continue;
            std::sort(voxels.begin(), voxels.end(), [](const VoxelIndex& p, const VoxelIndex& q) {
              return std::tie(p[2], p[1], p[0]) < std::tie(q[2], q[1], q[0]);
            });
            return voxels;
          }
        }
      }
    }
  }
  throw std::invalid_argument(fmt::format("lattice point ({}, {}, {}) is no domain edge, face or tetrahedron centre",
                                          point[0], point[1], point[2]));
}

SurfaceVertexLattice::SurfaceVertexLattice(const VolumeHeader& header, const PositionGrid& positions)
    : spacing_(header.spacing), origin_(header.origin), positions_(positions) {
  const Dims& d = header.dims;
  // Lattice coordinates run from -12 (the void padding below voxel 0) to 12 n.
  sizeX_ = static_cast<uint64_t>(kLatticeScale * (d.nx + 1) + 1);
  sizeY_ = static_cast<uint64_t>(kLatticeScale * (d.ny + 1) + 1);
  sizeZ_ = static_cast<uint64_t>(kLatticeScale * (d.nz + 1) + 1);
  const unsigned __int128 total = static_cast<unsigned __int128>(sizeX_) * sizeY_ * sizeZ_;
  if (d.nx <= 0 || d.ny <= 0 || d.nz <= 0 || total >> 63) {
    throw ConfigError(fmt::format("volume {} x {} x {} is too large (or empty) for 64-bit surface vertex ids", d.nx,
                                  d.ny, d.nz));
  }
}

LatticePoint SurfaceVertexLattice::point(uint64_t id) const {
  const auto x = static_cast<int64_t>(id % sizeX_);
  id /= sizeX_;
  const auto y = static_cast<int64_t>(id % sizeY_);
  const auto z = static_cast<int64_t>(id / sizeY_);
  return {x - kLatticeScale, y - kLatticeScale, z - kLatticeScale};
}

Vec3 SurfaceVertexLattice::world(const LatticePoint& point) const {
  Vec3 result{};
  for (int a = 0; a < 3; ++a) {
    result[a] = origin_[a] + spacing_[a] * (static_cast<double>(point[a]) / static_cast<double>(kLatticeScale));
  }
  // The positions the simplifier keeps too (SimplifyOptions::positions): a
  // facet that is simplified and one that is not then agree on every vertex
  // they share.
  return positions_.snapped(result);
}

}  // namespace grainmesh
