#include "grainmesh/verify/hausdorff.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

SurfaceMesh square(double size, double z) {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, z}, {size, 0, z}, {size, size, z}, {0, size, z}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  mesh.triangleLabels = {{0, 1}, {0, 1}};
  return mesh;
}

TEST(Hausdorff, ParallelSquares) {
  const HausdorffResult result = hausdorffDistance(square(1, 0), square(1, 0.5));
  EXPECT_NEAR(result.hausdorff, 0.5, 1e-12);
  EXPECT_NEAR(result.meshToReference.mean, 0.5, 1e-12);
  EXPECT_NEAR(result.referenceToMesh.mean, 0.5, 1e-12);
  EXPECT_GT(result.meshToReference.samples, 8);
}

TEST(Hausdorff, LargerSquareIsFartherOneWay) {
  // The 2 x 2 square's far corner (2, 2) is sqrt(2) from the unit square.
  const HausdorffResult result = hausdorffDistance(square(1, 0), square(2, 0), {.sampleSpacing = 0.25});
  EXPECT_NEAR(result.meshToReference.max, 0.0, 1e-12);
  EXPECT_NEAR(result.referenceToMesh.max, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(result.hausdorff, std::sqrt(2.0), 1e-12);
  EXPECT_GT(result.referenceToMesh.mean, 0.0);
}

TEST(Hausdorff, PointTriangleDistance) {
  const Vec3 a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};
  EXPECT_DOUBLE_EQ(pointTriangleDistance({0.2, 0.2, 3}, a, b, c), 3);
  EXPECT_DOUBLE_EQ(pointTriangleDistance({-1, 0, 0}, a, b, c), 1);
  EXPECT_NEAR(pointTriangleDistance({1, 1, 0}, a, b, c), std::sqrt(0.5), 1e-15);
  EXPECT_DOUBLE_EQ(pointTriangleDistance({0.5, -2, 0}, a, b, c), 2);
}

TEST(Hausdorff, EmptyMeshIsRejected) {
  EXPECT_THROW(hausdorffDistance(SurfaceMesh{}, square(1, 0)), ConfigError);
}

}  // namespace
}  // namespace grainmesh
