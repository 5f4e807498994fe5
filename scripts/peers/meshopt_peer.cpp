// grainmesh_peer_meshopt: the "separate steps" baseline of the paper's Fig. 7
// argument (section 6): plain Laplacian smoothing of a midpoint surface, then
// quadric-error decimation (meshoptimizer 0.18, meshopt_simplify), both per
// facet with the facet borders held fixed so the reassembled surface stays
// watertight. No voxel constraint: this is what a user without grainmesh's
// simplification envelope would do.
//
// Usage: grainmesh_peer_meshopt IN.ply -o OUT.ply (--ratio R | --target-triangles N)
//          [--iterations 10] [--lambda 0.5] [--stats-json FILE]
//
// Border locking: meshoptimizer classifies a vertex on exactly one open edge
// loop as "border" and a vertex on several open edges (or seams) as "locked";
// meshopt_SimplifyLockBorder (present in 0.18) turns every border vertex into
// a locked one. A facet cut out of the surface has its facet border as its
// open edges, so every border vertex is locked. Because meshopt_simplify only
// collapses vertices (never moves a kept one) a locked vertex keeps its exact
// position. The program checks this after every run: each facet keeps every
// border vertex and every directed border edge, and the reassembled surface
// has exactly the curve and open edges of the input (else it exits with 3).
#include <meshoptimizer.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/ply_mesh.hpp"
#include "grainmesh/mesh/topology.hpp"

namespace {

using grainmesh::SurfaceMesh;
using grainmesh::Vec3;
using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

struct PeerOptions {
  int iterations = 10;
  double lambda = 0.5;
  double ratio = 0;             // target = ratio * input triangles when > 0
  int64_t targetTriangles = 0;  // total target when > 0
  double targetError = 1e9;     // relative to facet extent: huge, so the count decides
  // Rounds that hand the excess of facets stuck above their share (locked
  // borders) to facets that reached theirs; 0 = strictly proportional.
  int rebalanceRounds = 0;
};

struct PeerStats {
  int64_t inputTriangles = 0, outputTriangles = 0, target = 0, facets = 0, closedFacets = 0;
  int64_t lockedVertices = 0, lockedVerticesLost = 0, borderEdgesLost = 0;
  int64_t curveEdgesBefore = 0, curveEdgesAfter = 0, openEdgesBefore = 0, openEdgesAfter = 0;
  int64_t curveEdgesLost = 0;  // input curve edges missing from the output (a crack)
  int64_t degenerateTriangles = 0;  // zero area (collinear corners) in the output
  bool bordersIntact() const {
    return lockedVerticesLost == 0 && borderEdgesLost == 0 && curveEdgesLost == 0 && openEdgesAfter == openEdgesBefore;
  }
  int64_t meshoptCalls = 0;
  double splitSeconds = 0, smoothSeconds = 0, simplifySeconds = 0, assembleSeconds = 0, checkSeconds = 0;
  double computeSeconds() const { return splitSeconds + smoothSeconds + simplifySeconds + assembleSeconds; }
};

struct FacetPiece {
  std::array<int32_t, 2> labels{};
  std::vector<int32_t> globalVertex;  // local -> global vertex index
  std::vector<unsigned> indices;      // local triangle indices (3 per triangle), input
  std::vector<unsigned> simplified;   // meshopt output
  int64_t target = 0;                 // triangles
};

uint64_t edgeKey(int32_t a, int32_t b) { return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b); }

// Directed edges of `indices` (local) that have no reverse twin: the piece's open border.
std::set<uint64_t> openDirectedEdges(const std::vector<unsigned>& indices) {
  std::multiset<uint64_t> directed;
  for (size_t t = 0; t + 2 < indices.size(); t += 3)
    for (int k = 0; k < 3; ++k)
      directed.insert(edgeKey(static_cast<int32_t>(indices[t + k]), static_cast<int32_t>(indices[t + (k + 1) % 3])));
  std::set<uint64_t> open;
  for (uint64_t e : directed) {
    const uint64_t reverse = (e << 32) | (e >> 32);
    if (directed.count(reverse) == 0) open.insert(e);
  }
  return open;
}

// Undirected mesh edges with their triangle counts.
std::map<uint64_t, int> edgeValence(const SurfaceMesh& mesh) {
  std::map<uint64_t, int> valence;
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const int32_t a = t[k], b = t[(k + 1) % 3];
      ++valence[edgeKey(std::min(a, b), std::max(a, b))];
    }
  return valence;
}

void countEdgeKinds(const SurfaceMesh& mesh, int64_t& curve, int64_t& open, std::set<uint64_t>* curveSet) {
  curve = open = 0;
  for (const auto& [key, count] : edgeValence(mesh)) {
    if (count >= 3) {
      ++curve;
      if (curveSet) curveSet->insert(key);
    }
    if (count == 1) ++open;
  }
}

SurfaceMesh runPeer(const SurfaceMesh& input, const PeerOptions& options, PeerStats& stats) {
  stats.inputTriangles = static_cast<int64_t>(input.triangleCount());
  stats.target = options.targetTriangles > 0 ? options.targetTriangles
                                             : static_cast<int64_t>(std::llround(options.ratio * stats.inputTriangles));

  // 1. Facets (label pair + component through manifold edges) and the fixed
  //    vertices: every vertex of a facet-border (non-manifold or open) edge.
  auto start = Clock::now();
  grainmesh::TopologyOptions topologyOptions;
  topologyOptions.listBoundaryEdgeVertices = false;
  const grainmesh::MeshTopology topology = grainmesh::analyzeTopology(input, topologyOptions);
  const size_t vertexCount = input.vertexCount();
  std::vector<int32_t> vertexFacet(vertexCount, -1);
  std::vector<char> fixed(vertexCount, 0);
  for (size_t t = 0; t < input.triangleCount(); ++t)
    for (int32_t v : input.triangles[t]) {
      const int32_t f = topology.triangleFacet[t];
      if (vertexFacet[v] == -1) vertexFacet[v] = f;
      else if (vertexFacet[v] != f) fixed[v] = 1;  // shared by two facets
    }
  {
    // (edge, triangle) pairs sorted by edge: one run per mesh edge.
    std::vector<std::pair<uint64_t, int32_t>> edgeTriangles;
    edgeTriangles.reserve(input.triangleCount() * 3);
    for (size_t t = 0; t < input.triangleCount(); ++t)
      for (int k = 0; k < 3; ++k) {
        const int32_t a = input.triangles[t][k], b = input.triangles[t][(k + 1) % 3];
        edgeTriangles.emplace_back(edgeKey(std::min(a, b), std::max(a, b)), static_cast<int32_t>(t));
      }
    std::sort(edgeTriangles.begin(), edgeTriangles.end());
    for (size_t i = 0; i < edgeTriangles.size();) {
      size_t j = i;
      while (j < edgeTriangles.size() && edgeTriangles[j].first == edgeTriangles[i].first) ++j;
      const bool manifoldInFacet = j - i == 2 && topology.triangleFacet[edgeTriangles[i].second] ==
                                                     topology.triangleFacet[edgeTriangles[i + 1].second];
      if (!manifoldInFacet) fixed[edgeTriangles[i].first >> 32] = fixed[edgeTriangles[i].first & 0xffffffffu] = 1;
      i = j;
    }
  }
  std::vector<FacetPiece> pieces(topology.facets.size());
  {
    std::vector<int32_t> local(vertexCount, -1);
    std::vector<std::vector<int32_t>> facetTriangles(pieces.size());
    for (size_t t = 0; t < input.triangleCount(); ++t) facetTriangles[topology.triangleFacet[t]].push_back(static_cast<int32_t>(t));
    for (size_t f = 0; f < pieces.size(); ++f) {
      FacetPiece& piece = pieces[f];
      piece.labels = {topology.facets[f].label0, topology.facets[f].label1};
      for (int32_t t : facetTriangles[f])
        for (int32_t v : input.triangles[t]) {
          if (local[v] == -1) {
            local[v] = static_cast<int32_t>(piece.globalVertex.size());
            piece.globalVertex.push_back(v);
          }
          piece.indices.push_back(static_cast<unsigned>(local[v]));
        }
      for (int32_t v : piece.globalVertex) local[v] = -1;
    }
  }
  stats.facets = static_cast<int64_t>(pieces.size());
  for (char c : fixed) stats.lockedVertices += c;
  stats.splitSeconds = secondsSince(start);

  // 2. Plain Laplacian (umbrella) smoothing, Jacobi steps, fixed border.
  start = Clock::now();
  std::vector<Vec3> position = input.vertices;
  {
    std::vector<std::vector<int32_t>> neighbours(vertexCount);
    for (const auto& t : input.triangles)
      for (int k = 0; k < 3; ++k) {
        neighbours[t[k]].push_back(t[(k + 1) % 3]);
        neighbours[t[k]].push_back(t[(k + 2) % 3]);
      }
    for (auto& n : neighbours) {
      std::sort(n.begin(), n.end());
      n.erase(std::unique(n.begin(), n.end()), n.end());
    }
    std::vector<Vec3> next = position;
    for (int it = 0; it < options.iterations; ++it) {
      for (size_t v = 0; v < vertexCount; ++v) {
        if (fixed[v] || neighbours[v].empty()) continue;
        Vec3 mean{0, 0, 0};
        for (int32_t u : neighbours[v])
          for (int k = 0; k < 3; ++k) mean[k] += position[u][k];
        for (int k = 0; k < 3; ++k)
          next[v][k] = position[v][k] + options.lambda * (mean[k] / neighbours[v].size() - position[v][k]);
      }
      position.swap(next);
      next = position;
    }
  }
  stats.smoothSeconds = secondsSince(start);

  // 3. meshopt_simplify per facet, borders locked; triangle budget in
  //    proportion to facet size, then redistributed while facets stall.
  start = Clock::now();
  std::vector<float> floatPositions;
  auto simplifyPiece = [&](FacetPiece& piece) {
    floatPositions.resize(piece.globalVertex.size() * 3);
    for (size_t i = 0; i < piece.globalVertex.size(); ++i)
      for (int k = 0; k < 3; ++k) floatPositions[i * 3 + k] = static_cast<float>(position[piece.globalVertex[i]][k]);
    piece.simplified.resize(piece.indices.size());
    const size_t targetIndices = static_cast<size_t>(std::max<int64_t>(piece.target, 1)) * 3;
    const size_t written = meshopt_simplify(piece.simplified.data(), piece.indices.data(), piece.indices.size(),
                                            floatPositions.data(), piece.globalVertex.size(), sizeof(float) * 3,
                                            targetIndices, static_cast<float>(options.targetError),
                                            meshopt_SimplifyLockBorder, nullptr);
    piece.simplified.resize(written);
    ++stats.meshoptCalls;
  };
  const double share = stats.inputTriangles > 0 ? static_cast<double>(stats.target) / stats.inputTriangles : 1.0;
  for (auto& piece : pieces) {
    piece.target = static_cast<int64_t>(std::llround(share * static_cast<double>(piece.indices.size() / 3)));
    simplifyPiece(piece);
  }
  for (int round = 0; round < options.rebalanceRounds; ++round) {
    int64_t total = 0, reachedTotal = 0;
    for (const auto& piece : pieces) {
      const int64_t got = static_cast<int64_t>(piece.simplified.size() / 3);
      total += got;
      if (got <= piece.target) reachedTotal += got;
    }
    const int64_t excess = total - stats.target;
    if (excess <= 0 || reachedTotal == 0) break;
    // Facets that reached their share take on the excess in proportion.
    const double factor = std::max(0.0, 1.0 - static_cast<double>(excess) / reachedTotal);
    bool changed = false;
    for (auto& piece : pieces) {
      const int64_t got = static_cast<int64_t>(piece.simplified.size() / 3);
      if (got > piece.target) continue;
      const int64_t newTarget = static_cast<int64_t>(std::floor(factor * got));
      if (newTarget >= got) continue;
      piece.target = newTarget;
      simplifyPiece(piece);
      changed = true;
    }
    if (!changed) break;
  }
  stats.simplifySeconds = secondsSince(start);

  // 4. Reassemble with the global vertex ids (borders are shared), drop
  //    unused vertices.
  start = Clock::now();
  SurfaceMesh output;
  SurfaceMesh outputInGlobalIds;  // same triangles, input vertex numbering (for the checks)
  std::vector<int32_t> newIndex(vertexCount, -1);
  for (const auto& piece : pieces) {
    if (piece.simplified.empty()) continue;
    for (size_t t = 0; t + 2 < piece.simplified.size(); t += 3) {
      std::array<int32_t, 3> tri{}, globalTri{};
      for (int k = 0; k < 3; ++k) {
        const int32_t g = piece.globalVertex[piece.simplified[t + k]];
        globalTri[k] = g;
        if (newIndex[g] == -1) {
          newIndex[g] = static_cast<int32_t>(output.vertices.size());
          output.vertices.push_back(position[g]);
        }
        tri[k] = newIndex[g];
      }
      output.triangles.push_back(tri);
      output.triangleLabels.push_back(piece.labels);
      outputInGlobalIds.triangles.push_back(globalTri);
    }
  }
  stats.outputTriangles = static_cast<int64_t>(output.triangleCount());
  stats.assembleSeconds = secondsSince(start);

  // 5. Checks (not timed as peer work): locked vertices kept at their exact
  //    input position, every facet's directed border edges kept, and the
  //    reassembled surface has the same curve / open edges as the input.
  start = Clock::now();
  for (auto& piece : pieces) {
    std::set<uint64_t> before = openDirectedEdges(piece.indices);
    if (before.empty()) ++stats.closedFacets;
    std::set<uint64_t> after = openDirectedEdges(piece.simplified);
    for (uint64_t e : before)
      if (!after.count(e)) ++stats.borderEdgesLost;
    std::vector<char> kept(piece.globalVertex.size(), 0);
    for (unsigned i : piece.simplified) kept[i] = 1;
    for (size_t i = 0; i < piece.globalVertex.size(); ++i) {
      const int32_t g = piece.globalVertex[i];
      if (fixed[g] && !kept[i]) ++stats.lockedVerticesLost;
      if (fixed[g] && kept[i] && output.vertices[newIndex[g]] != input.vertices[g]) ++stats.lockedVerticesLost;
    }
  }
  std::set<uint64_t> curveBefore, curveAfter;
  countEdgeKinds(input, stats.curveEdgesBefore, stats.openEdgesBefore, &curveBefore);
  countEdgeKinds(outputInGlobalIds, stats.curveEdgesAfter, stats.openEdgesAfter, &curveAfter);
  for (uint64_t e : curveBefore)
    if (!curveAfter.count(e)) ++stats.curveEdgesLost;
  for (const auto& t : output.triangles) {
    const Vec3 &a = output.vertices[t[0]], &b = output.vertices[t[1]], &c = output.vertices[t[2]];
    const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const Vec3 n{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    if (n[0] == 0 && n[1] == 0 && n[2] == 0) ++stats.degenerateTriangles;
  }
  stats.checkSeconds = secondsSince(start);
  return output;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Peer baseline: plain Laplacian smoothing + meshoptimizer quadric decimation per facet (borders locked)"};
  std::string inputPath, outputPath, statsPath;
  PeerOptions options;
  app.add_option("input", inputPath, "Midpoint surface (.ply, grainmesh conventions)")->required();
  app.add_option("-o,--output", outputPath, "Output mesh (.ply, double coordinates)")->required();
  auto* ratio = app.add_option("--ratio", options.ratio, "Target = ratio * input triangles");
  auto* target = app.add_option("--target-triangles", options.targetTriangles, "Total target triangle count");
  ratio->excludes(target);
  app.add_option("--iterations", options.iterations, "Laplacian smoothing iterations")->capture_default_str();
  app.add_option("--lambda", options.lambda, "Laplacian step (0..1]")->capture_default_str();
  app.add_option("--target-error", options.targetError, "meshopt target error, relative to facet extent")
      ->capture_default_str();
  app.add_option("--rebalance-rounds", options.rebalanceRounds,
                 "Re-run facets that reached their share to make up for facets stuck above theirs")
      ->capture_default_str();
  app.add_option("--stats-json", statsPath, "Write counts and timings as JSON here");
  CLI11_PARSE(app, argc, argv);
  if (options.ratio <= 0 && options.targetTriangles <= 0) {
    std::fprintf(stderr, "grainmesh_peer_meshopt: give --ratio or --target-triangles\n");
    return 2;
  }
  try {
    const SurfaceMesh input = grainmesh::readPlyMesh(inputPath);
    PeerStats stats;
    const SurfaceMesh output = runPeer(input, options, stats);
    grainmesh::PlyWriteOptions writeOptions;
    writeOptions.precision = grainmesh::PlyVertexPrecision::kDouble;
    grainmesh::writePlyMesh(outputPath, output, writeOptions);
    const bool ok = stats.bordersIntact();
    std::fprintf(stderr,
                 "meshopt peer: %lld -> %lld triangles (target %lld), %lld facets (%lld closed), %d Laplacian "
                 "iterations lambda %.2f; locked vertices %lld (lost or moved %lld), facet border edges lost %lld, "
                 "curve edges %lld -> %lld (%lld lost), open edges %lld -> %lld: %s; %lld zero-area triangles\n"
                 "time excluding I/O %.3f s (split %.3f, smooth %.3f, simplify %.3f in %lld meshopt calls, assemble "
                 "%.3f); checks %.3f s\n",
                 (long long)stats.inputTriangles, (long long)stats.outputTriangles, (long long)stats.target,
                 (long long)stats.facets, (long long)stats.closedFacets, options.iterations, options.lambda,
                 (long long)stats.lockedVertices, (long long)stats.lockedVerticesLost,
                 (long long)stats.borderEdgesLost, (long long)stats.curveEdgesBefore,
                 (long long)stats.curveEdgesAfter, (long long)stats.curveEdgesLost, (long long)stats.openEdgesBefore,
                 (long long)stats.openEdgesAfter, ok ? "borders intact" : "BORDER CHECK FAILED",
                 (long long)stats.degenerateTriangles, stats.computeSeconds(), stats.splitSeconds,
                 stats.smoothSeconds, stats.simplifySeconds, (long long)stats.meshoptCalls, stats.assembleSeconds,
                 stats.checkSeconds);
    if (!statsPath.empty()) {
      std::ofstream out(statsPath);
      out << "{\"input_triangles\": " << stats.inputTriangles << ", \"output_triangles\": " << stats.outputTriangles
          << ", \"target\": " << stats.target << ", \"facets\": " << stats.facets
          << ", \"locked_vertices\": " << stats.lockedVertices
          << ", \"locked_vertices_lost\": " << stats.lockedVerticesLost
          << ", \"border_edges_lost\": " << stats.borderEdgesLost
          << ", \"curve_edges\": [" << stats.curveEdgesBefore << ", " << stats.curveEdgesAfter << "]"
          << ", \"curve_edges_lost\": " << stats.curveEdgesLost
          << ", \"zero_area_triangles\": " << stats.degenerateTriangles
          << ", \"open_edges\": [" << stats.openEdgesBefore << ", " << stats.openEdgesAfter << "]"
          << ", \"borders_intact\": " << (ok ? "true" : "false") << ", \"seconds\": " << stats.computeSeconds()
          << ", \"smooth_seconds\": " << stats.smoothSeconds << ", \"simplify_seconds\": " << stats.simplifySeconds
          << "}\n";
    }
    return ok ? 0 : 3;
  } catch (const std::exception& error) {
    std::fprintf(stderr, "grainmesh_peer_meshopt: %s\n", error.what());
    return 1;
  }
}
