#include "grainmesh/simplify/collapse.hpp"

#include <fmt/format.h>

#include "grainmesh/errors.hpp"

namespace grainmesh {

EditableMesh::EditableMesh(const SurfaceMesh& mesh)
    : positions_(mesh.vertices), vertexIds_(mesh.vertexIds), triangles_(mesh.triangles), labels_(mesh.triangleLabels) {
  const size_t vertexCount = positions_.size();
  if (vertexCount >= static_cast<size_t>(INT32_MAX) || triangles_.size() * 3 >= static_cast<size_t>(INT32_MAX)) {
    throw InputError(fmt::format("simplify: mesh with {} vertices and {} triangles is too large", vertexCount,
                                 triangles_.size()));
  }
  if (labels_.size() != triangles_.size()) {
    throw InputError(fmt::format("simplify: mesh has {} triangles but {} label pairs", triangles_.size(),
                                 labels_.size()));
  }
  if (!vertexIds_.empty() && vertexIds_.size() != vertexCount) vertexIds_.clear();
  triangleAlive_.assign(triangles_.size(), 1);
  vertexAlive_.assign(vertexCount, 1);
  firstCorner_.assign(vertexCount, -1);
  nextCorner_.assign(triangles_.size() * 3, -1);
  // Build the lists back to front so each lists its corners in ascending order.
  for (size_t t = triangles_.size(); t-- > 0;) {
    const auto& tri = triangles_[t];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] < 0 || static_cast<size_t>(tri[k]) >= vertexCount) {
        throw InputError(fmt::format("simplify: triangle {} has vertex index {} out of range 0..{}", t, tri[k],
                                     vertexCount));
      }
    }
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
      throw InputError(fmt::format("simplify: triangle {} repeats a vertex ({}, {}, {})", t, tri[0], tri[1], tri[2]));
    }
    if (labels_[t][0] >= labels_[t][1]) {
      throw InputError(fmt::format("simplify: triangle {} has labels ({}, {}); expected label0 < label1", t,
                                   labels_[t][0], labels_[t][1]));
    }
    for (int k = 2; k >= 0; --k) {
      const auto corner = static_cast<int32_t>(3 * t + static_cast<size_t>(k));
      nextCorner_[static_cast<size_t>(corner)] = firstCorner_[static_cast<size_t>(tri[k])];
      firstCorner_[static_cast<size_t>(tri[k])] = corner;
    }
  }
  liveTriangles_.store(static_cast<int64_t>(triangles_.size()));
}

void EditableMesh::unlinkCorner(int32_t vertex, int32_t corner) {
  int32_t* link = &firstCorner_[static_cast<size_t>(vertex)];
  while (*link >= 0) {
    if (*link == corner) {
      *link = nextCorner_[static_cast<size_t>(corner)];
      nextCorner_[static_cast<size_t>(corner)] = -1;
      return;
    }
    link = &nextCorner_[static_cast<size_t>(*link)];
  }
}

void EditableMesh::collapseEdge(int32_t kept, int32_t removed, const Vec3& position,
                                std::vector<int32_t>& killedTriangles) {
  // Detach the corner list of `removed` first: the loop below relinks it.
  int32_t corner = firstCorner_[static_cast<size_t>(removed)];
  firstCorner_[static_cast<size_t>(removed)] = -1;
  while (corner >= 0) {
    const int32_t next = nextCorner_[static_cast<size_t>(corner)];
    const int32_t t = corner / 3;
    auto& tri = triangles_[static_cast<size_t>(t)];
    if (tri[0] == kept || tri[1] == kept || tri[2] == kept) {
      for (int k = 0; k < 3; ++k) {
        if (tri[k] != removed) unlinkCorner(tri[k], 3 * t + k);
      }
      nextCorner_[static_cast<size_t>(corner)] = -1;
      triangleAlive_[static_cast<size_t>(t)] = 0;
      liveTriangles_.fetch_sub(1, std::memory_order_relaxed);
      killedTriangles.push_back(t);
    } else {
      tri[static_cast<size_t>(corner % 3)] = kept;
      nextCorner_[static_cast<size_t>(corner)] = firstCorner_[static_cast<size_t>(kept)];
      firstCorner_[static_cast<size_t>(kept)] = corner;
    }
    corner = next;
  }
  vertexAlive_[static_cast<size_t>(removed)] = 0;
  positions_[static_cast<size_t>(kept)] = position;
}

SurfaceMesh EditableMesh::compact(std::vector<int32_t>* vertexMap) const {
  SurfaceMesh out;
  std::vector<int32_t> map(positions_.size(), -1);
  for (size_t v = 0; v < positions_.size(); ++v) {
    if (vertexAlive_[v] && firstCorner_[v] >= 0) {
      map[v] = static_cast<int32_t>(out.vertices.size());
      out.vertices.push_back(positions_[v]);
      if (!vertexIds_.empty()) out.vertexIds.push_back(vertexIds_[v]);
    }
  }
  out.triangles.reserve(static_cast<size_t>(liveTriangles()));
  out.triangleLabels.reserve(static_cast<size_t>(liveTriangles()));
  for (size_t t = 0; t < triangles_.size(); ++t) {
    if (!triangleAlive_[t]) continue;
    const auto& tri = triangles_[t];
    out.triangles.push_back({map[static_cast<size_t>(tri[0])], map[static_cast<size_t>(tri[1])],
                             map[static_cast<size_t>(tri[2])]});
    out.triangleLabels.push_back(labels_[t]);
  }
  if (vertexMap != nullptr) *vertexMap = std::move(map);
  return out;
}

}  // namespace grainmesh
