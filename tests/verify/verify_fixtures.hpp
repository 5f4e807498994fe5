#pragma once
// Hand-made meshes and volumes for the verifier tests.
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <vector>

#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh::testing {

// The surface between axis-aligned blocks: blocks are the boxes between
// consecutive split coordinates along each axis, `blockLabel(i, j, k)` gives
// each block's label (-1 outside). Every face between blocks of different
// labels becomes two triangles with the label pair and winding of the
// conventions; vertices are the shared lattice points.
inline SurfaceMesh blockSurface(const std::array<std::vector<double>, 3>& splits,
                                const std::function<int32_t(int, int, int)>& blockLabel) {
  SurfaceMesh mesh;
  std::map<std::array<int, 3>, int32_t> index;
  auto vertex = [&](std::array<int, 3> lattice) {
    auto [it, inserted] = index.try_emplace(lattice, static_cast<int32_t>(mesh.vertices.size()));
    if (inserted) mesh.vertices.push_back({splits[0][lattice[0]], splits[1][lattice[1]], splits[2][lattice[2]]});
    return it->second;
  };
  const std::array<int, 3> blocks{static_cast<int>(splits[0].size()) - 1, static_cast<int>(splits[1].size()) - 1,
                                  static_cast<int>(splits[2].size()) - 1};
  auto labelAt = [&](std::array<int, 3> b) {
    for (int k = 0; k < 3; ++k) {
      if (b[k] < 0 || b[k] >= blocks[k]) return int32_t{-1};
    }
    return blockLabel(b[0], b[1], b[2]);
  };
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, w = (axis + 2) % 3;
    // Face planes at split index f along `axis`, between blocks f-1 and f.
    for (int f = 0; f <= blocks[axis]; ++f) {
      for (int i = 0; i < blocks[u]; ++i) {
        for (int j = 0; j < blocks[w]; ++j) {
          std::array<int, 3> below{}, above{};
          below[axis] = f - 1;
          above[axis] = f;
          below[u] = above[u] = i;
          below[w] = above[w] = j;
          const int32_t a = labelAt(below), b = labelAt(above);
          if (a == b) continue;
          auto corner = [&](int di, int dj) {
            std::array<int, 3> lattice{};
            lattice[axis] = f;
            lattice[u] = i + di;
            lattice[w] = j + dj;
            return vertex(lattice);
          };
          const int32_t p00 = corner(0, 0), p10 = corner(1, 0), p11 = corner(1, 1), p01 = corner(0, 1);
          // (p00, p10, p11) has its normal along +axis: from `a` into `b`.
          const bool alongAxis = a < b;
          const std::array<int32_t, 2> labels{std::min(a, b), std::max(a, b)};
          if (alongAxis) {
            mesh.triangles.push_back({p00, p10, p11});
            mesh.triangles.push_back({p00, p11, p01});
          } else {
            mesh.triangles.push_back({p00, p11, p10});
            mesh.triangles.push_back({p00, p01, p11});
          }
          mesh.triangleLabels.push_back(labels);
          mesh.triangleLabels.push_back(labels);
        }
      }
    }
  }
  return mesh;
}

// Half-voxel split coordinates -0.5 .. n-0.5 for voxel indices 0..n-1, plus
// the extra coordinates given (sorted in).
inline std::vector<double> voxelSplits(int n, std::vector<double> extra = {}) {
  std::vector<double> splits;
  for (int i = 0; i <= n; ++i) splits.push_back(i - 0.5);
  splits.insert(splits.end(), extra.begin(), extra.end());
  std::sort(splits.begin(), splits.end());
  return splits;
}

// A volume filled by `label(x, y, z)`.
inline MemoryVolume makeVolume(Dims dims, const std::function<int32_t(int64_t, int64_t, int64_t)>& label) {
  VolumeHeader header;
  header.dims = dims;
  for (int32_t z = 0; z < dims.nz; ++z) header.knownSlices.push_back(z);
  MemoryVolume volume(header);
  for (int64_t z = 0; z < dims.nz; ++z) {
    for (int64_t y = 0; y < dims.ny; ++y) {
      for (int64_t x = 0; x < dims.nx; ++x) volume.label(x, y, z) = label(x, y, z);
    }
  }
  return volume;
}

// Appends an icosphere (icosahedron subdivided `levels` times, vertices on the
// sphere) with labels (outside, inside) wound for `inside` > `outside`: the
// normals point into the ball.
inline void appendIcosphere(SurfaceMesh& mesh, const Vec3& centre, double radius, int levels, int32_t outside,
                            int32_t inside) {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3> points{{-1, phi, 0}, {1, phi, 0}, {-1, -phi, 0}, {1, -phi, 0}, {0, -1, phi}, {0, 1, phi},
                           {0, -1, -phi}, {0, 1, -phi}, {phi, 0, -1}, {phi, 0, 1}, {-phi, 0, -1}, {-phi, 0, 1}};
  std::vector<std::array<int32_t, 3>> faces{{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                            {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                            {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                            {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<int32_t, int32_t>, int32_t> middle;
    auto mid = [&](int32_t a, int32_t b) {
      const auto key = std::minmax(a, b);
      auto [it, inserted] = middle.try_emplace({key.first, key.second}, static_cast<int32_t>(points.size()));
      if (inserted) {
        points.push_back({(points[a][0] + points[b][0]) / 2, (points[a][1] + points[b][1]) / 2,
                          (points[a][2] + points[b][2]) / 2});
      }
      return it->second;
    };
    std::vector<std::array<int32_t, 3>> finer;
    for (const auto& f : faces) {
      const int32_t ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      finer.push_back({f[0], ab, ca});
      finer.push_back({f[1], bc, ab});
      finer.push_back({f[2], ca, bc});
      finer.push_back({ab, bc, ca});
    }
    faces = std::move(finer);
  }
  const auto base = static_cast<int32_t>(mesh.vertices.size());
  for (const Vec3& p : points) {
    const double norm = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    mesh.vertices.push_back(
        {centre[0] + radius * p[0] / norm, centre[1] + radius * p[1] / norm, centre[2] + radius * p[2] / norm});
  }
  // The faces above are wound with outward normals; the normal must point
  // from label0 into label1.
  const bool outward = outside > inside;
  for (const auto& f : faces) {
    if (outward) {
      mesh.triangles.push_back({base + f[0], base + f[1], base + f[2]});
    } else {
      mesh.triangles.push_back({base + f[0], base + f[2], base + f[1]});
    }
    mesh.triangleLabels.push_back({std::min(outside, inside), std::max(outside, inside)});
  }
}

}  // namespace grainmesh::testing
