#include "grainmesh/mesh/region_volume.hpp"

namespace grainmesh {

std::map<int32_t, double> regionVolumes(const SurfaceMesh& mesh) {
  std::map<int32_t, double> volumes;
  // Relative to a vertex of the mesh, to limit cancellation far from the origin.
  const Vec3 reference = mesh.vertices.empty() ? Vec3{0, 0, 0} : mesh.vertices[0];
  auto relative = [&](int32_t v) {
    const Vec3& p = mesh.vertices[static_cast<size_t>(v)];
    return Vec3{p[0] - reference[0], p[1] - reference[1], p[2] - reference[2]};
  };
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Vec3 a = relative(mesh.triangles[t][0]), b = relative(mesh.triangles[t][1]), c = relative(mesh.triangles[t][2]);
    // Signed volume of the tetrahedron (reference, a, b, c): a . (b x c) / 6.
    const double volume = (a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) +
                           a[2] * (b[0] * c[1] - b[1] * c[0])) /
                          6.0;
    volumes[mesh.triangleLabels[t][0]] += volume;
    volumes[mesh.triangleLabels[t][1]] -= volume;
  }
  return volumes;
}

}  // namespace grainmesh
