#pragma once
// The mesh representation smooth-and-simplify edits in place: positions,
// triangles and their label pairs, plus for every vertex the list of its
// triangle corners (a singly linked list through the corners, so an edit
// allocates nothing and touches only the vertices it changes). Edge collapse
// (paper section 5.1) merges one end into the other; slots of removed
// triangles and vertices stay allocated until compact().
#include <array>
#include <atomic>
#include <cstdint>
#include <vector>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

class EditableMesh {
 public:
  // Throws InputError for a triangle with an out-of-range or repeated vertex
  // index, or labels that are not label0 < label1.
  explicit EditableMesh(const SurfaceMesh& mesh);

  int32_t vertexSlots() const { return static_cast<int32_t>(positions_.size()); }
  int32_t triangleSlots() const { return static_cast<int32_t>(triangles_.size()); }
  // Safe to read while slabs edit the mesh concurrently (an estimate then).
  int64_t liveTriangles() const { return liveTriangles_.load(std::memory_order_relaxed); }

  const Vec3& position(int32_t v) const { return positions_[static_cast<size_t>(v)]; }
  void setPosition(int32_t v, const Vec3& p) { positions_[static_cast<size_t>(v)] = p; }
  const std::array<int32_t, 3>& triangle(int32_t t) const { return triangles_[static_cast<size_t>(t)]; }
  const std::array<int32_t, 2>& labels(int32_t t) const { return labels_[static_cast<size_t>(t)]; }
  bool triangleAlive(int32_t t) const { return triangleAlive_[static_cast<size_t>(t)] != 0; }
  // False once the vertex has been merged into another.
  bool vertexAlive(int32_t v) const { return vertexAlive_[static_cast<size_t>(v)] != 0; }

  // Corner c = 3 * triangle + k; -1 ends a list.
  int32_t firstCorner(int32_t v) const { return firstCorner_[static_cast<size_t>(v)]; }
  int32_t nextCorner(int32_t c) const { return nextCorner_[static_cast<size_t>(c)]; }
  template <class Visit>
  void forEachTriangle(int32_t v, Visit&& visit) const {
    for (int32_t c = firstCorner(v); c >= 0; c = nextCorner(c)) visit(c / 3);
  }
  // Appends the live triangles around v.
  void appendStar(int32_t v, std::vector<int32_t>& out) const {
    forEachTriangle(v, [&](int32_t t) { out.push_back(t); });
  }
  int valence(int32_t v) const {
    int n = 0;
    for (int32_t c = firstCorner(v); c >= 0; c = nextCorner(c)) ++n;
    return n;
  }

  // Merges vertex `removed` into `kept` along their common edge and moves
  // `kept` to `position`: triangles holding both die (appended to
  // `killedTriangles`), every other triangle of `removed` takes `kept` in its
  // place, keeping its winding. No test is made here (see simplify.hpp).
  void collapseEdge(int32_t kept, int32_t removed, const Vec3& position, std::vector<int32_t>& killedTriangles);

  // The live mesh renumbered in slot order, vertices without triangles
  // dropped. vertexMap (if given) maps old vertex slots to new indices or -1.
  // vertexIds are kept for surviving vertices when the input had them.
  SurfaceMesh compact(std::vector<int32_t>* vertexMap = nullptr) const;

 private:
  void unlinkCorner(int32_t vertex, int32_t corner);

  std::vector<Vec3> positions_;
  std::vector<uint64_t> vertexIds_;
  std::vector<std::array<int32_t, 3>> triangles_;
  std::vector<std::array<int32_t, 2>> labels_;
  std::vector<uint8_t> triangleAlive_, vertexAlive_;
  std::vector<int32_t> firstCorner_, nextCorner_;
  std::atomic<int64_t> liveTriangles_{0};
};

}  // namespace grainmesh
