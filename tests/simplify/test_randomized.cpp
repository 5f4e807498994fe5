// Randomized check of the whole simplifier: small random label volumes
// (blobs, noise voxels, single-voxel regions, regions touching the border),
// simplified in batches of collapses, each batch verified exactly.
#include <gtest/gtest.h>

#include <random>

#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "grainmesh/simplify/simplify.hpp"
#include "grainmesh/verify/verify_mesh.hpp"

namespace grainmesh {
namespace {

MemoryVolume randomBlobs(int64_t nx, int64_t ny, int64_t nz, int seeds, double noise, uint32_t seed) {
  VolumeHeader header;
  header.dims = {nx, ny, nz};
  for (int32_t z = 0; z < nz; ++z) header.knownSlices.push_back(z);
  // Anisotropic spacing and an offset origin exercise the world mapping.
  header.spacing = {1.0, 0.75, 1.5};
  header.origin = {-3.25, 10.0, 0.5};
  MemoryVolume volume(header);
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<std::array<double, 3>> centres(static_cast<size_t>(seeds));
  for (auto& c : centres) c = {unit(random) * nx, unit(random) * ny, unit(random) * nz};
  for (int64_t z = 0; z < nz; ++z)
    for (int64_t y = 0; y < ny; ++y)
      for (int64_t x = 0; x < nx; ++x) {
        int32_t best = 0;
        double bestDistance = 1e300;
        for (size_t s = 0; s < centres.size(); ++s) {
          const double dx = x - centres[s][0], dy = y - centres[s][1], dz = z - centres[s][2];
          const double d = dx * dx + dy * dy + dz * dz;
          if (d < bestDistance) {
            bestDistance = d;
            best = static_cast<int32_t>(s);
          }
        }
        if (unit(random) < noise) best = static_cast<int32_t>(random() % static_cast<unsigned>(seeds + 2));
        volume.label(x, y, z) = best;
      }
  return volume;
}

TEST(SimplifyRandomized, BatchesOfCollapsesNeverBreakTheSeparation) {
  int64_t totalCollapses = 0, totalMoves = 0;
  for (uint32_t seed = 1; seed <= 6; ++seed) {
    MemoryVolume volume = randomBlobs(7 + seed % 3, 6 + seed % 2, 6, 3 + static_cast<int>(seed % 3), 0.06, seed);
    SurfaceMesh mesh = extractMidpointSurface(volume).mesh;
    const DomainLabels domain = DomainLabels::fromVolume(volume);
    const MeshTopology before = analyzeTopology(mesh, {.listBoundaryEdgeVertices = false});
    ASSERT_TRUE(before.checks.propertyHolds());
    for (int batch = 0; batch < 12; ++batch) {
      SimplifyOptions options;
      options.targetTriangles = std::max<int64_t>(1, static_cast<int64_t>(mesh.triangles.size()) * 3 / 4);
      options.fallbackPlacements = batch % 2 == 0;
      // Both smoothing variants: the merged vertex only (default) and its
      // neighbours too (the paper), which moves many more vertices.
      options.smoothNeighbours = batch % 3 == 1;
      const SimplifyResult result = simplifySurface(mesh, domain, options);
      totalCollapses += result.stats.collapsesAccepted;
      totalMoves += result.stats.movesAccepted;
      const VerifyReport report = verifyMesh(volume, mesh, VerifyOptions{});
      ASSERT_TRUE(report.passed()) << "seed " << seed << " batch " << batch << "\n" << formatVerifySummary(report);
      const MeshTopology after = analyzeTopology(mesh, {.listBoundaryEdgeVertices = false});
      ASSERT_TRUE(after.checks.propertyHolds()) << "seed " << seed << " batch " << batch;
      ASSERT_EQ(after.facets.size(), before.facets.size());
      ASSERT_EQ(after.boundaryEdges.size(), before.boundaryEdges.size());
      ASSERT_EQ(after.boundaryVertices.size(), before.boundaryVertices.size());
      if (result.stats.collapsesAccepted == 0) break;
    }
  }
  EXPECT_GT(totalCollapses, 3000);
  EXPECT_GT(totalMoves, 3000);
}

}  // namespace
}  // namespace grainmesh
