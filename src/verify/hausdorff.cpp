#include "grainmesh/verify/hausdorff.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {

inline Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline double length(const Vec3& a) { return std::sqrt(dot(a, a)); }

// Closest point on a triangle by Voronoi regions of its features (Ericson,
// Real-Time Collision Detection, 5.1.5).
Vec3 closestPointOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3 bp = sub(p, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2]};
  }
  const Vec3 cp = sub(p, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2]};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {b[0] + w * (c[0] - b[0]), b[1] + w * (c[1] - b[1]), b[2] + w * (c[2] - b[2])};
  }
  const double denominator = va + vb + vc;
  if (!(denominator > 0)) {
    // Degenerate triangle: nearest of its three edges.
    Vec3 best = a;
    double bestDistance = std::numeric_limits<double>::infinity();
    const Vec3* corners[3] = {&a, &b, &c};
    for (int i = 0; i < 3; ++i) {
      const Vec3& s = *corners[i];
      const Vec3 e = sub(*corners[(i + 1) % 3], s);
      const double ee = dot(e, e);
      const double t = ee > 0 ? std::clamp(dot(sub(p, s), e) / ee, 0.0, 1.0) : 0.0;
      const Vec3 x{s[0] + t * e[0], s[1] + t * e[1], s[2] + t * e[2]};
      const double distance = length(sub(p, x));
      if (distance < bestDistance) {
        bestDistance = distance;
        best = x;
      }
    }
    return best;
  }
  const double v = vb / denominator, w = vc / denominator;
  return {a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w};
}

struct Box {
  Vec3 low{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
           std::numeric_limits<double>::infinity()};
  Vec3 high{-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
            -std::numeric_limits<double>::infinity()};
  void add(const Vec3& p) {
    for (int k = 0; k < 3; ++k) {
      low[k] = std::min(low[k], p[k]);
      high[k] = std::max(high[k], p[k]);
    }
  }
  void add(const Box& box) {
    add(box.low);
    add(box.high);
  }
  double squaredDistance(const Vec3& p) const {
    double sum = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = std::max({low[k] - p[k], 0.0, p[k] - high[k]});
      sum += d * d;
    }
    return sum;
  }
};

// Median-split bounding-volume hierarchy over triangles for nearest-point
// queries.
class TriangleBvh {
 public:
  explicit TriangleBvh(const SurfaceMesh& mesh) : mesh_(mesh) {
    order_.resize(mesh.triangles.size());
    std::iota(order_.begin(), order_.end(), 0);
    centroids_.resize(mesh.triangles.size());
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      const auto& v = mesh.triangles[t];
      for (int k = 0; k < 3; ++k) {
        centroids_[t][k] = (mesh.vertices[v[0]][k] + mesh.vertices[v[1]][k] + mesh.vertices[v[2]][k]) / 3.0;
      }
    }
    nodes_.reserve(2 * mesh.triangles.size() / kLeafSize + 2);
    nodes_.emplace_back();
    buildInto(0, 0, static_cast<int32_t>(order_.size()));
  }

  double nearestDistance(const Vec3& p) const {
    double best = std::numeric_limits<double>::infinity();
    int32_t stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& node = nodes_[stack[--top]];
      if (node.box.squaredDistance(p) >= best * best) continue;
      if (node.count > 0) {
        for (int32_t i = node.first; i < node.first + node.count; ++i) {
          const auto& v = mesh_.triangles[order_[i]];
          best = std::min(best, pointTriangleDistance(p, mesh_.vertices[v[0]], mesh_.vertices[v[1]],
                                                      mesh_.vertices[v[2]]));
        }
        continue;
      }
      // Visit the nearer child first (pushed last).
      const int32_t left = node.first, right = node.first + 1;
      const double dl = nodes_[left].box.squaredDistance(p), dr = nodes_[right].box.squaredDistance(p);
      if (dl < dr) {
        stack[top++] = right;
        stack[top++] = left;
      } else {
        stack[top++] = left;
        stack[top++] = right;
      }
    }
    return best;
  }

 private:
  static constexpr int32_t kLeafSize = 4;
  struct Node {
    Box box;
    int32_t first = 0;  // leaf: first index into order_; inner: index of the left child (right = left + 1)
    int32_t count = 0;  // leaf: triangle count; inner: 0
  };

  void buildInto(int32_t index, int32_t begin, int32_t end) {
    Box box, centres;
    for (int32_t i = begin; i < end; ++i) {
      for (int32_t v : mesh_.triangles[order_[i]]) box.add(mesh_.vertices[v]);
      centres.add(centroids_[order_[i]]);
    }
    nodes_[index].box = box;
    if (end - begin <= kLeafSize) {
      nodes_[index].first = begin;
      nodes_[index].count = end - begin;
      return;
    }
    int axis = 0;
    for (int k = 1; k < 3; ++k) {
      if (centres.high[k] - centres.low[k] > centres.high[axis] - centres.low[axis]) axis = k;
    }
    const int32_t middle = begin + (end - begin) / 2;
    std::nth_element(order_.begin() + begin, order_.begin() + middle, order_.begin() + end,
                     [&](int32_t s, int32_t t) {
                       return centroids_[s][axis] != centroids_[t][axis] ? centroids_[s][axis] < centroids_[t][axis]
                                                                         : s < t;
                     });
    const auto left = static_cast<int32_t>(nodes_.size());
    nodes_.emplace_back();
    nodes_.emplace_back();
    nodes_[index].first = left;
    nodes_[index].count = 0;
    buildInto(left, begin, middle);
    buildInto(left + 1, middle, end);
  }

  const SurfaceMesh& mesh_;
  std::vector<int32_t> order_;
  std::vector<Vec3> centroids_;
  std::vector<Node> nodes_;
};

double meanEdgeLength(const SurfaceMesh& mesh) {
  double sum = 0;
  for (const auto& v : mesh.triangles) {
    for (int i = 0; i < 3; ++i) sum += length(sub(mesh.vertices[v[(i + 1) % 3]], mesh.vertices[v[i]]));
  }
  return mesh.triangles.empty() ? 0 : sum / (3.0 * static_cast<double>(mesh.triangles.size()));
}

// Lattice subdivisions of triangle t for a sample spacing.
int subdivisions(const SurfaceMesh& mesh, const std::array<int32_t, 3>& v, double spacing) {
  double longest = 0;
  for (int i = 0; i < 3; ++i) longest = std::max(longest, length(sub(mesh.vertices[v[(i + 1) % 3]], mesh.vertices[v[i]])));
  return static_cast<int>(std::clamp(std::ceil(longest / spacing), 1.0, 256.0));
}

int64_t samplesFor(int k) { return static_cast<int64_t>(k + 1) * (k + 2) / 2 + 1; }

DirectedDistance directed(const SurfaceMesh& from, const TriangleBvh& to, double spacing) {
  const auto triangleCount = static_cast<int64_t>(from.triangles.size());
  constexpr int64_t kChunk = 1024;
  const int64_t chunks = (triangleCount + kChunk - 1) / kChunk;
  struct ChunkResult {
    double max = 0, sum = 0;
    int64_t samples = 0;
  };
  std::vector<ChunkResult> results(static_cast<size_t>(chunks));
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, chunks, 1), [&](const auto& range) {
    for (int64_t chunk = range.begin(); chunk < range.end(); ++chunk) {
      ChunkResult& result = results[chunk];
      for (int64_t t = chunk * kChunk; t < std::min(triangleCount, (chunk + 1) * kChunk); ++t) {
        const auto& v = from.triangles[t];
        const Vec3 &a = from.vertices[v[0]], &b = from.vertices[v[1]], &c = from.vertices[v[2]];
        const int k = subdivisions(from, v, spacing);
        auto measure = [&](double u, double w) {
          const Vec3 p{a[0] + u * (b[0] - a[0]) + w * (c[0] - a[0]), a[1] + u * (b[1] - a[1]) + w * (c[1] - a[1]),
                       a[2] + u * (b[2] - a[2]) + w * (c[2] - a[2])};
          const double distance = to.nearestDistance(p);
          result.max = std::max(result.max, distance);
          result.sum += distance;
          ++result.samples;
        };
        for (int i = 0; i <= k; ++i) {
          for (int j = 0; i + j <= k; ++j) measure(static_cast<double>(i) / k, static_cast<double>(j) / k);
        }
        measure(1.0 / 3.0, 1.0 / 3.0);
      }
    }
  });
  DirectedDistance distance;
  double sum = 0;
  for (const ChunkResult& result : results) {
    distance.max = std::max(distance.max, result.max);
    sum += result.sum;
    distance.samples += result.samples;
  }
  distance.mean = distance.samples > 0 ? sum / static_cast<double>(distance.samples) : 0;
  return distance;
}

}  // namespace

double pointTriangleDistance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  return length(sub(p, closestPointOnTriangle(p, a, b, c)));
}

HausdorffResult hausdorffDistance(const SurfaceMesh& mesh, const SurfaceMesh& reference,
                                  const HausdorffOptions& options) {
  if (mesh.triangles.empty() || reference.triangles.empty()) {
    throw ConfigError("Hausdorff distance needs two meshes with triangles");
  }
  double spacing = options.sampleSpacing > 0 ? options.sampleSpacing
                                             : std::min(meanEdgeLength(mesh), meanEdgeLength(reference));
  if (!(spacing > 0)) spacing = 1;
  auto total = [&](const SurfaceMesh& m, double s) {
    int64_t count = 0;
    for (const auto& v : m.triangles) count += samplesFor(subdivisions(m, v, s));
    return count;
  };
  while (total(mesh, spacing) > options.maxSamplesPerMesh || total(reference, spacing) > options.maxSamplesPerMesh) {
    spacing *= 1.5;
    if (total(mesh, spacing) <= samplesFor(1) * static_cast<int64_t>(mesh.triangles.size()) &&
        total(reference, spacing) <= samplesFor(1) * static_cast<int64_t>(reference.triangles.size())) {
      break;  // one lattice cell per triangle: cannot get coarser
    }
  }
  const TriangleBvh meshTree(mesh), referenceTree(reference);
  HausdorffResult result;
  result.sampleSpacing = spacing;
  result.meshToReference = directed(mesh, referenceTree, spacing);
  result.referenceToMesh = directed(reference, meshTree, spacing);
  result.hausdorff = std::max(result.meshToReference.max, result.referenceToMesh.max);
  return result;
}

}  // namespace grainmesh
