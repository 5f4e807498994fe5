// Quadric placement and the paper's placement rule (section 5.1).
#include "grainmesh/simplify/placement.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace grainmesh {
namespace {

using Matrix3 = std::array<std::array<double, 3>, 3>;

// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations:
// on return `m` is diagonal (the eigenvalues) and the columns of `vectors`
// are the eigenvectors.
void jacobiEigen(Matrix3& m, Matrix3& vectors) {
  vectors = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  for (int sweep = 0; sweep < 32; ++sweep) {
    const double off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
    const double diagonal = m[0][0] * m[0][0] + m[1][1] * m[1][1] + m[2][2] * m[2][2];
    if (off <= 1e-30 * diagonal || off == 0) return;
    for (int p = 0; p < 2; ++p) {
      for (int q = p + 1; q < 3; ++q) {
        if (m[p][q] == 0) continue;
        const double theta = (m[q][q] - m[p][p]) / (2 * m[p][q]);
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1));
        const double c = 1 / std::sqrt(t * t + 1), s = t * c;
        for (int k = 0; k < 3; ++k) {
          const double mkp = m[k][p], mkq = m[k][q];
          m[k][p] = c * mkp - s * mkq;
          m[k][q] = s * mkp + c * mkq;
        }
        for (int k = 0; k < 3; ++k) {
          const double mpk = m[p][k], mqk = m[q][k];
          m[p][k] = c * mpk - s * mqk;
          m[q][k] = s * mpk + c * mqk;
        }
        for (int k = 0; k < 3; ++k) {
          const double vkp = vectors[k][p], vkq = vectors[k][q];
          vectors[k][p] = c * vkp - s * vkq;
          vectors[k][q] = s * vkp + c * vkq;
        }
      }
    }
  }
}

}  // namespace

void PlaneQuadric::addPlane(const Vec3& n, double d) {
  a[0] += n[0] * n[0];
  a[1] += n[0] * n[1];
  a[2] += n[0] * n[2];
  a[3] += n[1] * n[1];
  a[4] += n[1] * n[2];
  a[5] += n[2] * n[2];
  for (int k = 0; k < 3; ++k) b[k] += n[k] * d;
  c += d * d;
  ++planes;
}

bool PlaneQuadric::addTriangle(const Vec3& p0, const Vec3& p1, const Vec3& p2) {
  const Vec3 u{p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]};
  const Vec3 v{p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
  Vec3 n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (!(length > 0) || !std::isfinite(length)) return false;
  for (double& x : n) x /= length;
  addPlane(n, n[0] * p0[0] + n[1] * p0[1] + n[2] * p0[2]);
  return true;
}

double PlaneQuadric::evaluate(const Vec3& x) const {
  const double axx = a[0] * x[0] * x[0] + a[3] * x[1] * x[1] + a[5] * x[2] * x[2] +
                     2 * (a[1] * x[0] * x[1] + a[2] * x[0] * x[2] + a[4] * x[1] * x[2]);
  return axx - 2 * (b[0] * x[0] + b[1] * x[1] + b[2] * x[2]) + c;
}

Vec3 minimizeQuadric(const PlaneQuadric& quadric, const Vec3& reference, double relativeThreshold) {
  if (quadric.planes == 0) return reference;
  const auto& a = quadric.a;
  Matrix3 m = {{{a[0], a[1], a[2]}, {a[1], a[3], a[4]}, {a[2], a[4], a[5]}}};
  // Residual gradient at the reference: A y = b - A r for y = x - r.
  Vec3 rhs{};
  for (int i = 0; i < 3; ++i) {
    rhs[i] = quadric.b[i] - (m[i][0] * reference[0] + m[i][1] * reference[1] + m[i][2] * reference[2]);
  }
  Matrix3 vectors;
  jacobiEigen(m, vectors);
  const double largest = std::max({std::fabs(m[0][0]), std::fabs(m[1][1]), std::fabs(m[2][2])});
  if (!(largest > 0)) return reference;
  Vec3 result = reference;
  for (int k = 0; k < 3; ++k) {
    const double lambda = m[k][k];
    if (!(lambda > relativeThreshold * largest)) continue;
    const double projection = (vectors[0][k] * rhs[0] + vectors[1][k] * rhs[1] + vectors[2][k] * rhs[2]) / lambda;
    for (int i = 0; i < 3; ++i) result[i] += projection * vectors[i][k];
  }
  for (double x : result) {
    if (!std::isfinite(x)) return reference;
  }
  return result;
}

Placement collapsePlacement(EdgeKind edge, VertexKind first, VertexKind second) {
  if (edge == EdgeKind::kManifold) {
    const bool firstFree = first == VertexKind::kManifold, secondFree = second == VertexKind::kManifold;
    if (firstFree && secondFree) return Placement::kOptimal;
    if (firstFree) return Placement::kKeepSecond;
    if (secondFree) return Placement::kKeepFirst;
    return Placement::kNever;
  }
  if (edge == EdgeKind::kCurve) {
    // A manifold vertex cannot end a curve edge; refuse anything inconsistent.
    if (first == VertexKind::kManifold || second == VertexKind::kManifold) return Placement::kNever;
    const bool firstFree = first == VertexKind::kCurve, secondFree = second == VertexKind::kCurve;
    if (firstFree && secondFree) return Placement::kOptimal;
    if (firstFree) return Placement::kKeepSecond;
    if (secondFree) return Placement::kKeepFirst;
    return Placement::kNever;
  }
  return Placement::kNever;
}

}  // namespace grainmesh
