#include "grainmesh/simplify/placement.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace grainmesh {
namespace {

void expectNear(const Vec3& actual, const Vec3& expected, double tolerance = 1e-9) {
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(actual[k], expected[k], tolerance) << "component " << k;
}

TEST(Quadric, CornerOfThreePlanesIsFoundExactly) {
  PlaneQuadric q;
  q.addPlane({1, 0, 0}, 2);
  q.addPlane({0, 1, 0}, -1);
  q.addPlane({0, 0, 1}, 5);
  expectNear(minimizeQuadric(q, {10, 10, 10}), {2, -1, 5});
  EXPECT_NEAR(q.evaluate({2, -1, 5}), 0, 1e-12);
  EXPECT_NEAR(q.evaluate({3, -1, 5}), 1, 1e-12);
}

TEST(Quadric, SingularDirectionsKeepTheReference) {
  // One plane: the reference's projection onto it (a flat neighbourhood
  // keeps its vertex where the edge was).
  PlaneQuadric plane;
  plane.addPlane({0, 0, 1}, 1);
  expectNear(minimizeQuadric(plane, {0.3, 0.7, 4}), {0.3, 0.7, 1});
  // Two planes: the nearest point on their crease line (sharp box edges).
  PlaneQuadric crease;
  crease.addPlane({1, 0, 0}, 0);
  crease.addPlane({0, 1, 0}, 0);
  crease.addPlane({1, 0, 0}, 0);
  expectNear(minimizeQuadric(crease, {0.2, -0.4, 3}), {0, 0, 3});
  // No planes at all.
  expectNear(minimizeQuadric(PlaneQuadric{}, {1, 2, 3}), {1, 2, 3});
}

TEST(Quadric, TrianglesGiveUnitPlanes) {
  PlaneQuadric q;
  EXPECT_TRUE(q.addTriangle({0, 0, 2}, {4, 0, 2}, {0, 3, 2}));
  EXPECT_FALSE(q.addTriangle({0, 0, 0}, {1, 1, 1}, {2, 2, 2}));  // degenerate: skipped
  EXPECT_EQ(q.planes, 1);
  EXPECT_NEAR(q.evaluate({7, 7, 5}), 9, 1e-12);  // squared distance, independent of the area
}

TEST(Quadric, NearlyFlatCreaseFallsBackToTheReference) {
  // Two planes a hair apart in angle: the crease line is far and ill-defined;
  // the thresholded solve stays at the reference along it.
  PlaneQuadric q;
  const double e = 1e-6;
  q.addPlane({0, 0, 1}, 0);
  q.addPlane({e, 0, std::sqrt(1 - e * e)}, 0);
  const Vec3 x = minimizeQuadric(q, {0.5, 0.5, 0.2});
  expectNear(x, {0.5, 0.5, 0}, 1e-6);
}

TEST(Placement, FollowsThePaperRule) {
  using K = VertexKind;
  EXPECT_EQ(collapsePlacement(EdgeKind::kManifold, K::kManifold, K::kManifold), Placement::kOptimal);
  EXPECT_EQ(collapsePlacement(EdgeKind::kManifold, K::kManifold, K::kCurve), Placement::kKeepSecond);
  EXPECT_EQ(collapsePlacement(EdgeKind::kManifold, K::kFixed, K::kManifold), Placement::kKeepFirst);
  EXPECT_EQ(collapsePlacement(EdgeKind::kManifold, K::kCurve, K::kCurve), Placement::kNever);
  EXPECT_EQ(collapsePlacement(EdgeKind::kManifold, K::kCurve, K::kFixed), Placement::kNever);
  EXPECT_EQ(collapsePlacement(EdgeKind::kCurve, K::kCurve, K::kCurve), Placement::kOptimal);
  EXPECT_EQ(collapsePlacement(EdgeKind::kCurve, K::kFixed, K::kCurve), Placement::kKeepFirst);
  EXPECT_EQ(collapsePlacement(EdgeKind::kCurve, K::kCurve, K::kFixed), Placement::kKeepSecond);
  EXPECT_EQ(collapsePlacement(EdgeKind::kCurve, K::kFixed, K::kFixed), Placement::kNever);
  EXPECT_EQ(collapsePlacement(EdgeKind::kCurve, K::kManifold, K::kCurve), Placement::kNever);
  EXPECT_EQ(collapsePlacement(EdgeKind::kOther, K::kManifold, K::kManifold), Placement::kNever);
}

}  // namespace
}  // namespace grainmesh
