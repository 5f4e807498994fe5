// Exact predicates: floating-point filter, then exact expansion arithmetic
// (Shewchuk 1997). An expansion is a sum of doubles, nonoverlapping and sorted
// by increasing magnitude, with zero components removed; its sign is the sign
// of its last (largest) component.
#include "grainmesh/mesh/predicates.hpp"

#include <cmath>
#include <limits>

namespace grainmesh {
namespace {

constexpr double kEpsilon = std::numeric_limits<double>::epsilon() / 2;  // 2^-53, half an ulp of 1
// Error bounds of the plain evaluations, relative to the permanent (Shewchuk's
// ccwerrboundA and o3derrboundA).
constexpr double kOrient2dBound = (3.0 + 16.0 * kEpsilon) * kEpsilon;
constexpr double kOrient3dBound = (7.0 + 56.0 * kEpsilon) * kEpsilon;

// a + b = x + y exactly, |y| <= ulp(x)/2.
inline void twoSum(double a, double b, double& x, double& y) {
  x = a + b;
  const double bVirtual = x - a;
  const double aVirtual = x - bVirtual;
  y = (a - aVirtual) + (b - bVirtual);
}
// a - b = x + y exactly.
inline void twoDiff(double a, double b, double& x, double& y) {
  x = a - b;
  const double bVirtual = a - x;
  const double aVirtual = x + bVirtual;
  y = (a - aVirtual) + (bVirtual - b);
}
// a * b = x + y exactly (fma gives the rounding error of the product).
inline void twoProduct(double a, double b, double& x, double& y) {
  x = a * b;
  y = std::fma(a, b, -x);
}

// A fixed-capacity expansion on the stack.
template <int Capacity>
struct Expansion {
  double terms[Capacity];
  int size = 0;
  double estimate() const {
    double sum = 0;
    for (int i = 0; i < size; ++i) sum += terms[i];
    return sum;
  }
  int sign() const { return size == 0 ? 0 : (terms[size - 1] > 0 ? 1 : -1); }
};

// The exact difference a - b as an expansion of at most two terms.
inline Expansion<2> difference(double a, double b) {
  Expansion<2> e;
  double x, y;
  twoDiff(a, b, x, y);
  if (y != 0) e.terms[e.size++] = y;
  if (x != 0) e.terms[e.size++] = x;
  return e;
}

// h = e + f (linear merge by magnitude, then a running two-sum; Shewchuk's
// fast expansion sum with zero elimination, using two-sum throughout).
template <int N, int M>
Expansion<N + M> add(const Expansion<N>& e, const Expansion<M>& f) {
  Expansion<N + M> h;
  double merged[N + M];
  int i = 0, j = 0, k = 0;
  while (i < e.size && j < f.size) {
    merged[k++] = std::fabs(e.terms[i]) <= std::fabs(f.terms[j]) ? e.terms[i++] : f.terms[j++];
  }
  while (i < e.size) merged[k++] = e.terms[i++];
  while (j < f.size) merged[k++] = f.terms[j++];
  if (k == 0) return h;
  double running = merged[0];
  for (int n = 1; n < k; ++n) {
    double sum, error;
    twoSum(running, merged[n], sum, error);
    if (error != 0) h.terms[h.size++] = error;
    running = sum;
  }
  if (running != 0) h.terms[h.size++] = running;
  return h;
}

template <int N>
Expansion<N> negate(Expansion<N> e) {
  for (int i = 0; i < e.size; ++i) e.terms[i] = -e.terms[i];
  return e;
}

// h = e * b (Shewchuk's scale-expansion with zero elimination).
template <int N>
Expansion<2 * N> scale(const Expansion<N>& e, double b) {
  Expansion<2 * N> h;
  if (e.size == 0 || b == 0) return h;
  double running, error;
  twoProduct(e.terms[0], b, running, error);
  if (error != 0) h.terms[h.size++] = error;
  for (int i = 1; i < e.size; ++i) {
    double productHigh, productLow, sum;
    twoProduct(e.terms[i], b, productHigh, productLow);
    twoSum(running, productLow, sum, error);
    if (error != 0) h.terms[h.size++] = error;
    twoSum(productHigh, sum, running, error);
    if (error != 0) h.terms[h.size++] = error;
  }
  if (running != 0) h.terms[h.size++] = running;
  return h;
}

// Product of an expansion and a two-term expansion.
template <int N>
Expansion<4 * N> multiply(const Expansion<N>& e, const Expansion<2>& f) {
  Expansion<4 * N> h;
  if (f.size == 0) return h;
  const Expansion<2 * N> first = scale(e, f.terms[0]);
  if (f.size == 1) {
    for (int i = 0; i < first.size; ++i) h.terms[i] = first.terms[i];
    h.size = first.size;
    return h;
  }
  return add(first, scale(e, f.terms[1]));
}

// Exact sign of p*q - r*s for two-term expansions.
inline Expansion<16> minor2(const Expansion<2>& p, const Expansion<2>& q, const Expansion<2>& r,
                            const Expansion<2>& s) {
  return add(multiply(p, q), negate(multiply(r, s)));
}

// p*q as an expansion of at most two terms.
inline Expansion<2> product(double p, double q) {
  Expansion<2> e;
  double x, y;
  twoProduct(p, q, x, y);
  if (y != 0) e.terms[e.size++] = y;
  if (x != 0) e.terms[e.size++] = x;
  return e;
}

int orient2dExact(const Vec2& a, const Vec2& b, const Vec2& c) {
  const Expansion<2> bax = difference(b[0], a[0]), bay = difference(b[1], a[1]);
  const Expansion<2> cax = difference(c[0], a[0]), cay = difference(c[1], a[1]);
  if (bax.size <= 1 && bay.size <= 1 && cax.size <= 1 && cay.size <= 1) {
    // Differences without rounding (the common case on grids): two exact products.
    auto value = [](const Expansion<2>& e) { return e.size ? e.terms[0] : 0.0; };
    return add(product(value(bax), value(cay)), negate(product(value(bay), value(cax)))).sign();
  }
  return minor2(bax, cay, bay, cax).sign();
}

// Exact det[u, v, w] for vectors whose coordinates are plain doubles (the
// common case of coordinate differences without rounding error, e.g. on a
// voxel grid): short expansions only (Shewchuk's stage B, which is exact here).
int determinantOfDoubles(const double u[3], const double v[3], const double w[3]) {
  const Expansion<4> cx = add(product(v[1], w[2]), negate(product(v[2], w[1])));
  const Expansion<4> cy = add(product(v[2], w[0]), negate(product(v[0], w[2])));
  const Expansion<4> cz = add(product(v[0], w[1]), negate(product(v[1], w[0])));
  return add(add(scale(cx, u[0]), scale(cy, u[1])), scale(cz, u[2])).sign();
}

int orient3dExact(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  Expansion<2> u[3], v[3], w[3];
  bool roundedDifference = false;
  for (int k = 0; k < 3; ++k) {
    u[k] = difference(b[k], a[k]);
    v[k] = difference(c[k], a[k]);
    w[k] = difference(d[k], a[k]);
    roundedDifference = roundedDifference || u[k].size > 1 || v[k].size > 1 || w[k].size > 1;
  }
  if (!roundedDifference) {
    double uu[3], vv[3], ww[3];
    for (int k = 0; k < 3; ++k) {
      uu[k] = u[k].size ? u[k].terms[0] : 0.0;
      vv[k] = v[k].size ? v[k].terms[0] : 0.0;
      ww[k] = w[k].size ? w[k].terms[0] : 0.0;
    }
    return determinantOfDoubles(uu, vv, ww);
  }
  // u . (v x w)
  const Expansion<16> cx = minor2(v[1], w[2], v[2], w[1]);
  const Expansion<16> cy = minor2(v[2], w[0], v[0], w[2]);
  const Expansion<16> cz = minor2(v[0], w[1], v[1], w[0]);
  const auto sum = add(add(multiply(cx, u[0]), multiply(cy, u[1])), multiply(cz, u[2]));
  return sum.sign();
}

inline int signOf(double value) { return (value > 0) - (value < 0); }

// orient3d evaluated in doubles with its permanent (for the error bound).
inline double orient3dPlain(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, double& permanent) {
  const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  const double wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
  const double vywz = vy * wz, vzwy = vz * wy;
  const double vzwx = vz * wx, vxwz = vx * wz;
  const double vxwy = vx * wy, vywx = vy * wx;
  const double det = ux * (vywz - vzwy) + uy * (vzwx - vxwz) + uz * (vxwy - vywx);
  permanent = std::fabs(ux) * (std::fabs(vywz) + std::fabs(vzwy)) +
              std::fabs(uy) * (std::fabs(vzwx) + std::fabs(vxwz)) +
              std::fabs(uz) * (std::fabs(vxwy) + std::fabs(vywx));
  return det;
}

inline Vec2 project(const Vec3& p, int droppedAxis) {
  switch (droppedAxis) {
    case 0: return {p[1], p[2]};
    case 1: return {p[2], p[0]};
    default: return {p[0], p[1]};
  }
}

// A coordinate plane onto which triangle (a, b, c) projects without
// collapsing, or -1 if the triangle is degenerate.
int nondegenerateProjection(const Vec3& a, const Vec3& b, const Vec3& c) {
  for (int axis = 2; axis >= 0; --axis) {
    if (orient2dProjected(a, b, c, axis) != 0) return axis;
  }
  return -1;
}

// Closed 2-D segments [p, q] and [a, b] meet.
bool segmentsIntersect2d(const Vec2& p, const Vec2& q, const Vec2& a, const Vec2& b) {
  const int o1 = orient2d(p, q, a), o2 = orient2d(p, q, b);
  const int o3 = orient2d(a, b, p), o4 = orient2d(a, b, q);
  if ((o1 != 0 && o1 == o2) || (o3 != 0 && o3 == o4)) return false;
  if (o1 == 0 && o2 == 0 && o3 == 0 && o4 == 0) {
    // Collinear: the bounding intervals must overlap on both axes.
    for (int k = 0; k < 2; ++k) {
      if (std::max(p[k], q[k]) < std::min(a[k], b[k]) || std::max(a[k], b[k]) < std::min(p[k], q[k])) {
        return false;
      }
    }
  }
  return true;
}

// Point in a closed non-degenerate 2-D triangle of either orientation.
bool pointInTriangle2d(const Vec2& p, const Vec2& a, const Vec2& b, const Vec2& c) {
  const int o1 = orient2d(a, b, p), o2 = orient2d(b, c, p), o3 = orient2d(c, a, p);
  const bool anyPositive = o1 > 0 || o2 > 0 || o3 > 0;
  const bool anyNegative = o1 < 0 || o2 < 0 || o3 < 0;
  return !(anyPositive && anyNegative);
}

// Closed 3-D segment [p, q] contains x (all collinear tests exact).
bool pointOnSegment(const Vec3& x, const Vec3& p, const Vec3& q) {
  for (int axis = 0; axis < 3; ++axis) {
    if (orient2dProjected(p, q, x, axis) != 0) return false;
  }
  for (int k = 0; k < 3; ++k) {
    if (x[k] < std::min(p[k], q[k]) || x[k] > std::max(p[k], q[k])) return false;
  }
  return true;
}

// p lies in the closed triangle (a, b, c), which may be degenerate.
bool pointInClosedTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const int axis = nondegenerateProjection(a, b, c);
  if (axis < 0) return pointOnSegment(p, a, b) || pointOnSegment(p, b, c) || pointOnSegment(p, a, c);
  if (orient3d(a, b, c, p) != 0) return false;
  return pointInTriangle2d(project(p, axis), project(a, axis), project(b, axis), project(c, axis));
}

// Within the plane of the non-degenerate triangle (v, a, b), projected along
// `axis`: the direction from v to x (x != v, coplanar) lies in the closed
// wedge spanned by a - v and b - v.
bool directionInWedge(const Vec3& v, const Vec3& a, const Vec3& b, const Vec3& x, int axis) {
  const Vec2 pv = project(v, axis), pa = project(a, axis), pb = project(b, axis), px = project(x, axis);
  const int sigma = orient2d(pv, pa, pb);
  return orient2d(pv, pa, px) * sigma >= 0 && orient2d(pv, px, pb) * sigma >= 0;
}

}  // namespace

int orient2d(const Vec2& a, const Vec2& b, const Vec2& c) {
  const double left = (b[0] - a[0]) * (c[1] - a[1]);
  const double right = (b[1] - a[1]) * (c[0] - a[0]);
  const double det = left - right;
  const double bound = kOrient2dBound * (std::fabs(left) + std::fabs(right));
  if (det > bound || -det > bound) return signOf(det);
  return orient2dExact(a, b, c);
}

int orient2dProjected(const Vec3& a, const Vec3& b, const Vec3& c, int droppedAxis) {
  return orient2d(project(a, droppedAxis), project(b, droppedAxis), project(c, droppedAxis));
}

// Rounding errors of a - b and a * b, exact (Knuth's two-sum, fma).
inline double differenceError(double a, double b, double difference) {
  const double bVirtual = a - difference;
  const double aVirtual = difference + bVirtual;
  return (a - aVirtual) + (bVirtual - b);
}
inline double productError(double a, double b, double product) { return std::fma(a, b, -product); }

// The plain evaluation's determinant when every one of its operations was
// exact (zero rounding error, certified by two-sum and fma residuals), which
// is the common case of exact zeros on the voxel lattice; NaN otherwise.
double certifiedOrient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  const double wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
  double error = std::fabs(differenceError(b[0], a[0], ux)) + std::fabs(differenceError(b[1], a[1], uy)) +
                 std::fabs(differenceError(b[2], a[2], uz)) + std::fabs(differenceError(c[0], a[0], vx)) +
                 std::fabs(differenceError(c[1], a[1], vy)) + std::fabs(differenceError(c[2], a[2], vz)) +
                 std::fabs(differenceError(d[0], a[0], wx)) + std::fabs(differenceError(d[1], a[1], wy)) +
                 std::fabs(differenceError(d[2], a[2], wz));
  if (error != 0) return std::numeric_limits<double>::quiet_NaN();
  // Tiny nonzero differences could make a product's residual underflow to
  // zero; leave those to the expansions.
  for (double x : {ux, uy, uz, vx, vy, vz, wx, wy, wz}) {
    if (x != 0 && std::fabs(x) < 0x1p-300) return std::numeric_limits<double>::quiet_NaN();
  }
  const double vywz = vy * wz, vzwy = vz * wy, vzwx = vz * wx, vxwz = vx * wz, vxwy = vx * wy, vywx = vy * wx;
  const double m0 = vywz - vzwy, m1 = vzwx - vxwz, m2 = vxwy - vywx;
  const double p0 = ux * m0, p1 = uy * m1, p2 = uz * m2;
  const double s01 = p0 + p1, det = s01 + p2;
  error = std::fabs(productError(vy, wz, vywz)) + std::fabs(productError(vz, wy, vzwy)) +
          std::fabs(productError(vz, wx, vzwx)) + std::fabs(productError(vx, wz, vxwz)) +
          std::fabs(productError(vx, wy, vxwy)) + std::fabs(productError(vy, wx, vywx)) +
          std::fabs(differenceError(vywz, vzwy, m0)) + std::fabs(differenceError(vzwx, vxwz, m1)) +
          std::fabs(differenceError(vxwy, vywx, m2)) + std::fabs(productError(ux, m0, p0)) +
          std::fabs(productError(uy, m1, p1)) + std::fabs(productError(uz, m2, p2)) +
          std::fabs(differenceError(p0, -p1, s01)) + std::fabs(differenceError(s01, -p2, det));
  // Finite with zero residuals: no overflow, and an underflowed product would
  // have left a nonzero fma residual (or be an exact zero).
  if (error != 0 || !std::isfinite(det)) return std::numeric_limits<double>::quiet_NaN();
  return det;
}

int orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  double permanent;
  const double det = orient3dPlain(a, b, c, d, permanent);
  const double bound = kOrient3dBound * permanent;
  if (det > bound || -det > bound) return signOf(det);
  const double certified = certifiedOrient3d(a, b, c, d);
  if (!std::isnan(certified)) return signOf(certified);
  return orient3dExact(a, b, c, d);
}

DeterminantEstimate orient3dEstimate(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  double permanent;
  const double det = orient3dPlain(a, b, c, d, permanent);
  return {det, kOrient3dBound * permanent};
}

double orient2dNaive(const Vec2& a, const Vec2& b, const Vec2& c) {
  return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
}

double orient3dNaive(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  double permanent;
  return orient3dPlain(a, b, c, d, permanent);
}

bool isDegenerateTriangle(const Vec3& a, const Vec3& b, const Vec3& c) {
  return nondegenerateProjection(a, b, c) < 0;
}

SegmentTriangleContact classifySegmentTriangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b,
                                               const Vec3& c) {
  const int sp = orient3d(a, b, c, p), sq = orient3d(a, b, c, q);
  if (sp != 0 && sp == sq) return SegmentTriangleContact::kDisjoint;
  if (sp == 0 && sq == 0) {
    // Coplanar (or a point on the plane): a 2-D test in a faithful projection.
    const int axis = nondegenerateProjection(a, b, c);
    const Vec2 pp = project(p, axis), pq = project(q, axis);
    const Vec2 pa = project(a, axis), pb = project(b, axis), pc = project(c, axis);
    const bool meets = pointInTriangle2d(pp, pa, pb, pc) || pointInTriangle2d(pq, pa, pb, pc) ||
                       segmentsIntersect2d(pp, pq, pa, pb) || segmentsIntersect2d(pp, pq, pb, pc) ||
                       segmentsIntersect2d(pp, pq, pc, pa);
    return meets ? SegmentTriangleContact::kTouching : SegmentTriangleContact::kDisjoint;
  }
  // The line pq crosses the plane at one point, which lies on the closed
  // segment; it is in the closed triangle iff the three edge orientations
  // do not disagree in sign.
  const int e1 = orient3d(p, q, a, b), e2 = orient3d(p, q, b, c), e3 = orient3d(p, q, c, a);
  const bool anyPositive = e1 > 0 || e2 > 0 || e3 > 0;
  const bool anyNegative = e1 < 0 || e2 < 0 || e3 < 0;
  if (anyPositive && anyNegative) return SegmentTriangleContact::kDisjoint;
  if (sp != 0 && sq != 0 && e1 != 0 && e2 != 0 && e3 != 0) return SegmentTriangleContact::kCrossing;
  return SegmentTriangleContact::kTouching;
}

bool trianglesIntersect(const Vec3& a0, const Vec3& a1, const Vec3& a2, const Vec3& b0, const Vec3& b1,
                        const Vec3& b2) {
  // Early out: one triangle strictly on one side of the other's plane.
  const int s0 = orient3d(a0, a1, a2, b0), s1 = orient3d(a0, a1, a2, b1), s2 = orient3d(a0, a1, a2, b2);
  if (s0 != 0 && s0 == s1 && s1 == s2) return false;
  const int t0 = orient3d(b0, b1, b2, a0), t1 = orient3d(b0, b1, b2, a1), t2 = orient3d(b0, b1, b2, a2);
  if (t0 != 0 && t0 == t1 && t1 == t2) return false;
  // Two closed convex polygons meet iff an edge of one meets the other.
  return segmentIntersectsTriangle(a0, a1, b0, b1, b2) || segmentIntersectsTriangle(a1, a2, b0, b1, b2) ||
         segmentIntersectsTriangle(a2, a0, b0, b1, b2) || segmentIntersectsTriangle(b0, b1, a0, a1, a2) ||
         segmentIntersectsTriangle(b1, b2, a0, a1, a2) || segmentIntersectsTriangle(b2, b0, a0, a1, a2);
}

bool trianglesOverlapBeyondSharedVertex(const Vec3& v, const Vec3& a, const Vec3& b, const Vec3& c,
                                        const Vec3& d) {
  // Both triangles are convex and contain v, so they share a point other than
  // v iff their corner cones at v share a direction.
  const int sc = orient3d(v, a, b, c), sd = orient3d(v, a, b, d);
  const int axis = nondegenerateProjection(v, a, b);
  if (sc == 0 && sd == 0) {
    // Coplanar: two wedges overlap iff a bounding ray of one lies in the other.
    return directionInWedge(v, a, b, c, axis) || directionInWedge(v, a, b, d, axis) ||
           directionInWedge(v, c, d, a, axis) || directionInWedge(v, c, d, b, axis);
  }
  if (sc == sd) return false;  // (v, c, d) touches the plane of (v, a, b) only at v
  // Otherwise the second cone meets the first plane in a single ray.
  if (sc == 0) return directionInWedge(v, a, b, c, axis);
  if (sd == 0) return directionInWedge(v, a, b, d, axis);
  // The ray through the point where segment cd crosses the plane: inside the
  // wedge iff on b's side of line va and a's side of line vb.
  const int e1 = orient3d(c, d, v, a), e2 = orient3d(c, d, b, v);
  return e1 * sd >= 0 && e2 * sd >= 0;
}

bool trianglesOverlapBeyondSharedEdge(const Vec3& u, const Vec3& v, const Vec3& a, const Vec3& b) {
  if (orient3d(u, v, a, b) != 0) return false;  // planes meet only along uv
  const int axis = nondegenerateProjection(u, v, a);
  return orient2dProjected(u, v, a, axis) == orient2dProjected(u, v, b, axis);
}

TetrahedronLocation locatePointInTetrahedron(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c,
                                             const Vec3& d) {
  const int s = orient3d(a, b, c, d);
  if (s == 0) {
    // Flat: the set is the union of the four corner triangles.
    const bool inFlatSet = pointInClosedTriangle(p, a, b, c) || pointInClosedTriangle(p, a, b, d) ||
                           pointInClosedTriangle(p, a, c, d) || pointInClosedTriangle(p, b, c, d);
    return inFlatSet ? TetrahedronLocation::kOnBoundary : TetrahedronLocation::kOutside;
  }
  // Barycentric signs: replacing a corner by p keeps the orientation inside.
  const int o[4] = {orient3d(p, b, c, d), orient3d(a, p, c, d), orient3d(a, b, p, d), orient3d(a, b, c, p)};
  bool onFace = false;
  for (int sign : o) {
    if (sign == -s) return TetrahedronLocation::kOutside;
    if (sign == 0) onFace = true;
  }
  return onFace ? TetrahedronLocation::kOnBoundary : TetrahedronLocation::kInside;
}

}  // namespace grainmesh
