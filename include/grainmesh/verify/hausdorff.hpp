#pragma once
// Sampled symmetric Hausdorff distance between two triangle meshes: points
// sampled on each mesh (vertices, a regular barycentric lattice on every
// triangle, centroids), each measured to the nearest point of the other mesh
// through a bounding-volume hierarchy. Reports the maximum and the mean in
// each direction. A sampled value is a lower bound of the true Hausdorff
// distance that converges as the sample spacing shrinks.
#include <cstdint>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

struct HausdorffOptions {
  // World distance between lattice samples on a triangle; 0 = the mean edge
  // length of the finer mesh (so coarse triangles are sampled densely).
  double sampleSpacing = 0;
  int64_t maxSamplesPerMesh = 4'000'000;  // the spacing is widened to stay below
};

struct DirectedDistance {
  double max = 0;
  double mean = 0;
  int64_t samples = 0;
};

struct HausdorffResult {
  DirectedDistance meshToReference;
  DirectedDistance referenceToMesh;
  double hausdorff = 0;  // max of both directions
  double sampleSpacing = 0;
};

// Both meshes need at least one triangle (ConfigError otherwise).
// Deterministic for any thread count.
HausdorffResult hausdorffDistance(const SurfaceMesh& mesh, const SurfaceMesh& reference,
                                  const HausdorffOptions& options = {});

// Distance from p to the closed triangle (a, b, c).
double pointTriangleDistance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

}  // namespace grainmesh
