#include "grainmesh/verify/triangle_grid.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <atomic>
#include <cmath>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

// Cells are widened by this fraction of their size when deciding which
// triangles they list, so rays and boxes computed in floating point near a
// cell face still see every triangle that an exact computation would.
constexpr double kPadFraction = 1e-5;

}  // namespace

void TriangleGrid::paddedCellRange(const Vec3& low, const Vec3& high, std::array<int64_t, 3>& lowCell,
                                   std::array<int64_t, 3>& highCell) const {
  for (int k = 0; k < 3; ++k) {
    const double pad = kPadFraction * cellSize_[k];
    lowCell[k] = cellCoordinate(low[k] - pad, k);
    highCell[k] = cellCoordinate(high[k] + pad, k);
  }
}

void TriangleGrid::cellsOfTriangle(const SurfaceMesh& mesh, int32_t t, std::vector<int64_t>& out) const {
  const auto& corner = mesh.triangles[t];
  const Vec3& a = mesh.vertices[corner[0]];
  const Vec3& b = mesh.vertices[corner[1]];
  const Vec3& c = mesh.vertices[corner[2]];
  std::array<int64_t, 3> low{}, high{};
  std::array<double, 3> pad{};
  Vec3 boxLow, boxHigh;
  for (int k = 0; k < 3; ++k) {
    pad[k] = kPadFraction * cellSize_[k];
    boxLow[k] = std::min({a[k], b[k], c[k]});
    boxHigh[k] = std::max({a[k], b[k], c[k]});
  }
  paddedCellRange(boxLow, boxHigh, low, high);
  const bool single = low == high;
  // Plane test for triangles spanning several cells: skip cells whose padded
  // box lies clearly on one side of the triangle's plane.
  const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  const Vec3 n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  const double nNorm = std::fabs(n[0]) + std::fabs(n[1]) + std::fabs(n[2]);
  const bool usePlane = !single && nNorm > 0;
  for (int64_t z = low[2]; z <= high[2]; ++z) {
    for (int64_t y = low[1]; y <= high[1]; ++y) {
      for (int64_t x = low[0]; x <= high[0]; ++x) {
        if (usePlane) {
          const std::array<int64_t, 3> index{x, y, z};
          double distance = 0, reach = 0, scale = 0;
          for (int k = 0; k < 3; ++k) {
            const double half = 0.5 * cellSize_[k] + pad[k];
            const double centre = origin_[k] + (static_cast<double>(index[k]) + 0.5) * cellSize_[k];
            distance += n[k] * (centre - a[k]);
            reach += std::fabs(n[k]) * half;
            scale += std::fabs(n[k]) * (std::fabs(centre - a[k]) + half);
          }
          // 1e-9 * scale bounds the rounding of n and of the dot product.
          if (std::fabs(distance) > reach + 1e-9 * scale) continue;
        }
        out.push_back(cellIndex(x, y, z));
      }
    }
  }
}

TriangleGrid TriangleGrid::build(const SurfaceMesh& mesh, const TriangleGridOptions& options) {
  TriangleGrid grid;
  Vec3 low = options.boundsMin, high = options.boundsMax;
  for (const Vec3& p : mesh.vertices) {
    for (int k = 0; k < 3; ++k) {
      low[k] = std::min(low[k], p[k]);
      high[k] = std::max(high[k], p[k]);
    }
  }
  std::array<double, 3> size = options.cellSize;
  for (int k = 0; k < 3; ++k) {
    if (!(size[k] > 0) || !std::isfinite(low[k]) || !std::isfinite(high[k])) {
      throw ConfigError("triangle grid: cell size must be positive and bounds finite");
    }
  }
  auto countCells = [&](int k) {
    return std::max<int64_t>(1, static_cast<int64_t>(std::ceil((high[k] - low[k]) / size[k])) + 1);
  };
  while (static_cast<double>(countCells(0)) * countCells(1) * countCells(2) > static_cast<double>(options.maxCells)) {
    // Doubling keeps the faces off the lattice planes that facePhase avoids.
    for (double& s : size) s *= options.facePhase ? 2.0 : 1.25;
  }
  for (int k = 0; k < 3; ++k) {
    grid.cellSize_[k] = size[k];
    grid.cells_[k] = countCells(k);
    // Centre the covered box so the mesh is away from the outer cell faces.
    const double slack = static_cast<double>(grid.cells_[k]) * size[k] - (high[k] - low[k]);
    grid.origin_[k] = low[k] - 0.5 * slack;
    if (options.facePhase) {
      const double phase = (*options.facePhase)[k];
      grid.origin_[k] = phase + std::floor((grid.origin_[k] - phase) / size[k]) * size[k];
      ++grid.cells_[k];
    }
  }
  const int64_t cellCount = grid.cells_[0] * grid.cells_[1] * grid.cells_[2];
  const int32_t triangleCount = static_cast<int32_t>(mesh.triangles.size());

  // Count into offsets[cell + 1], prefix sum, fill through offsets[cell] used
  // as cursors (each ends at the next cell's start), shift back; then sort
  // each cell's list for determinism. One array of cells, no extra copies.
  grid.offsets_.assign(static_cast<size_t>(cellCount) + 1, 0);
  tbb::parallel_for(tbb::blocked_range<int32_t>(0, triangleCount, 4096), [&](const auto& range) {
    std::vector<int64_t> cells;
    for (int32_t t = range.begin(); t < range.end(); ++t) {
      cells.clear();
      grid.cellsOfTriangle(mesh, t, cells);
      for (int64_t cell : cells) {
        std::atomic_ref<int64_t>(grid.offsets_[static_cast<size_t>(cell) + 1]).fetch_add(1, std::memory_order_relaxed);
      }
    }
  });
  for (int64_t cell = 0; cell < cellCount; ++cell) grid.offsets_[cell + 1] += grid.offsets_[cell];
  grid.entries_.resize(static_cast<size_t>(grid.offsets_.back()));
  tbb::parallel_for(tbb::blocked_range<int32_t>(0, triangleCount, 4096), [&](const auto& range) {
    std::vector<int64_t> cells;
    for (int32_t t = range.begin(); t < range.end(); ++t) {
      cells.clear();
      grid.cellsOfTriangle(mesh, t, cells);
      for (int64_t cell : cells) {
        const int64_t slot =
            std::atomic_ref<int64_t>(grid.offsets_[static_cast<size_t>(cell)]).fetch_add(1, std::memory_order_relaxed);
        grid.entries_[static_cast<size_t>(slot)] = t;
      }
    }
  });
  for (int64_t cell = cellCount; cell > 0; --cell) grid.offsets_[cell] = grid.offsets_[cell - 1];
  grid.offsets_[0] = 0;
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, cellCount, 1024), [&](const auto& range) {
    for (int64_t cell = range.begin(); cell < range.end(); ++cell) {
      std::sort(grid.entries_.begin() + grid.offsets_[cell], grid.entries_.begin() + grid.offsets_[cell + 1]);
    }
  });
  for (int k = 0; k < 3; ++k) grid.blocks_[k] = (grid.cells_[k] + kBlockCells - 1) / kBlockCells;
  grid.blockEmpty_.assign(static_cast<size_t>(grid.blocks_[0] * grid.blocks_[1] * grid.blocks_[2]), 1);
  for (int64_t z = 0; z < grid.cells_[2]; ++z) {
    for (int64_t y = 0; y < grid.cells_[1]; ++y) {
      for (int64_t x = 0; x < grid.cells_[0]; ++x) {
        const int64_t cell = grid.cellIndex(x, y, z);
        if (grid.offsets_[cell + 1] == grid.offsets_[cell]) continue;
        grid.blockEmpty_[static_cast<size_t>(((z / kBlockCells) * grid.blocks_[1] + y / kBlockCells) * grid.blocks_[0] +
                                             x / kBlockCells)] = 0;
      }
    }
  }
  return grid;
}

}  // namespace grainmesh
