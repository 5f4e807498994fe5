#pragma once
// A multi-region boundary surface: one non-manifold triangle mesh with shared
// vertices, every triangle carrying the two regions it separates
// (docs/formats.md): label0 < label1, and the right-hand normal of
// (v0, v1, v2) points out of label0 into label1. Void outside = -1.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace grainmesh {

using Vec3 = std::array<double, 3>;

// A coordinate rounded to the nearest float32 (what float32 files store).
// Through a volatile float: GCC 12.2's SLP vectorizer (-O2 and up) drops a
// plain double(float(x)) round trip in vectorised lanes, returning x itself
// (found with SurfaceVertexLattice::world, whose x and y stayed unrounded).
inline double roundedToFloat32(double x) {
  volatile float rounded = static_cast<float>(x);
  return rounded;
}
inline Vec3 roundedToFloat32(const Vec3& p) {
  return {roundedToFloat32(p[0]), roundedToFloat32(p[1]), roundedToFloat32(p[2])};
}

struct SurfaceMesh {
  std::vector<Vec3> vertices;  // world coordinates
  // Deterministic id of the domain element (edge, face, tetrahedron) that
  // generated each vertex, so separately meshed pieces agree; empty when the
  // mesh did not come from extraction (e.g. read from a file).
  std::vector<uint64_t> vertexIds;
  std::vector<std::array<int32_t, 3>> triangles;
  std::vector<std::array<int32_t, 2>> triangleLabels;

  std::size_t vertexCount() const { return vertices.size(); }
  std::size_t triangleCount() const { return triangles.size(); }
};

}  // namespace grainmesh
