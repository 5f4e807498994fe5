#pragma once
// The collision tests of smooth-and-simplify (paper section 5.2) against the
// implicit tetrahedral domain of the label grid the mesh came from.
//
// Domain vertices are voxel centres, world point origin + spacing * index, for
// indices -1..n on each axis (one layer of void padding, as in extraction);
// every cube of eight neighbouring centres is split into the five tetrahedra
// of tet_domain.hpp (cubeTetrahedra, alternating with cube parity), so these
// are exactly the extraction's tetrahedra. A domain element (vertex, edge,
// face, tetrahedron) is *interior-type* when all its vertices carry one label;
// the union of all of them is the forbidden set: the midpoint surface never
// touches it (every single domain vertex is interior-type, so no surface may
// touch a voxel centre). A surface triangle of facet a|b meeting an interior
// element of a label other than a or b would first have to cross another
// facet, so testing against all labels refuses nothing the paper allows.
//
// Cells are enumerated by rasterising the query's bounding box over the cube
// grid (the paper's flood fill was its bottleneck). Every predicate is exact or
// conservative: a floating-point filter with a rigorous error bound answers
// "certainly disjoint"; anything it cannot decide goes to the exact
// predicates of mesh/predicates.hpp. So a test may refuse a valid move but
// never accepts an invalid one. Queries reaching outside the loaded part of
// the domain are refused.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"
#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh {

class DomainLabels {
 public:
  DomainLabels() = default;
  // An all-void domain for a volume of `header`'s size; fill it with setSlice.
  // Voxel slices [knownZBegin, knownZEnd) are the ones that will be filled
  // (knownZEnd < 0: all); cubes touching any other slice of the volume are
  // unknown and every query meeting them is refused (out-of-core pieces).
  explicit DomainLabels(const VolumeHeader& header, int64_t knownZBegin = 0, int64_t knownZEnd = -1);
  // Reads every slice. Throws InputError naming the slice for an unknown
  // (-2) or otherwise invalid label: the domain must be fully segmented.
  static DomainLabels fromVolume(VolumeReader& volume);
  // The voxel box [begin, end) of `volume` (x, y, z; within the volume) as a
  // domain of its own, for out-of-core blocks: cubes reaching beyond the box
  // are unknown (queries meeting them are refused), except where the box
  // touches the volume's faces, where the real void padding is known. Same
  // label checks as fromVolume.
  static DomainLabels fromVolumeBox(VolumeReader& volume, const std::array<int64_t, 3>& begin,
                                    const std::array<int64_t, 3>& end);

  // The voxel box [begin, end) of this domain (its own voxel indices) as a
  // domain of its own, like fromVolumeBox: cubes reaching beyond the box are
  // unknown, except where the box touches this domain's faces, which keep
  // their state (known void padding or unknown). Throws ConfigError for a box
  // outside the domain.
  DomainLabels crop(const std::array<int64_t, 3>& begin, const std::array<int64_t, 3>& end) const;

  // Copies voxel slice z (nx*ny labels, x fastest).
  void setSlice(int64_t z, std::span<const int32_t> labels);

  // Where voxel (0, 0, 0) sits in the volume the mesh was extracted from. The
  // five-tetrahedra split alternates with the cube's parity in that volume's
  // indices (tet_domain.hpp), so a piece of it (a crop, a block) must know its
  // offset to have the extraction's tetrahedra. fromVolumeBox and crop set it.
  const std::array<int64_t, 3>& volumeOffset() const { return volumeOffset_; }
  // The source volume's origin: coordinate(a, i) = sourceOrigin()[a] +
  // spacing[a] * (i + volumeOffset()[a]).
  const Vec3& sourceOrigin() const { return sourceOrigin_; }
  // Parity of the cube with min corner (x, y, z) (this domain's indices) in
  // the source volume: selects its tetrahedra (cubeTetrahedra).
  int cubeParity(int64_t x, int64_t y, int64_t z) const {
    return static_cast<int>((x + y + z + volumeOffset_[0] + volumeOffset_[1] + volumeOffset_[2]) & 1);
  }

  const VolumeHeader& header() const { return header_; }
  const Dims& dims() const { return header_.dims; }
  // Voxel label with padding: each index may be -1..n (void outside).
  int32_t label(int64_t x, int64_t y, int64_t z) const { return labels_[offset(x, y, z)]; }
  // World coordinate of domain vertex index i along `axis`: computed in the
  // source volume's indices, as extraction and the verifier compute voxel
  // centres, so that every piece of a volume has bit-identical vertices.
  // (origin + spacing * begin, then + spacing * i, rounds differently for
  // spacings such as 0.4: the exact tests would then judge a triangle against
  // voxel centres an ulp away from the real ones.)
  double coordinate(int axis, int64_t i) const {
    return sourceOrigin_[axis] + header_.spacing[axis] * static_cast<double>(i + volumeOffset_[axis]);
  }
  Vec3 vertexPosition(int64_t x, int64_t y, int64_t z) const {
    return {coordinate(0, x), coordinate(1, y), coordinate(2, z)};
  }
  // Cubes whose min corner lies in [cubeBegin, cubeEnd) per axis can be
  // tested (all eight corners known).
  const std::array<int64_t, 3>& cubeBegin() const { return cubeBegin_; }
  const std::array<int64_t, 3>& cubeEnd() const { return cubeEnd_; }

  // Internal layout (padded, x fastest), exposed for the tests' inner loops.
  size_t offset(int64_t x, int64_t y, int64_t z) const {
    return static_cast<size_t>(((z + 1) * strideZ_) + (y + 1) * strideY_ + (x + 1));
  }
  const int32_t* data() const { return labels_.data(); }
  int64_t strideY() const { return strideY_; }
  int64_t strideZ() const { return strideZ_; }

 private:
  VolumeHeader header_;
  std::vector<int32_t> labels_;
  int64_t strideY_ = 0, strideZ_ = 0;
  std::array<int64_t, 3> cubeBegin_{}, cubeEnd_{};
  std::array<int64_t, 3> volumeOffset_{};
  Vec3 sourceOrigin_{};  // the source volume's origin (voxel 0 at volumeOffset 0)
};

// Work counters of the collision tests (summed over calls).
struct CollisionCounters {
  int64_t cubes = 0;        // cubes visited
  int64_t tetrahedra = 0;   // tetrahedra not culled by the triangle's plane
  int64_t exactTests = 0;   // element tests the float filters could not decide
  int64_t refusedOutside = 0;  // queries reaching outside the loaded domain
};

// Reusable buffers, one per thread.
struct CollisionScratch {
  // Per domain vertex of the query's box: a code of certain sides (see
  // collision.cpp) and the plane determinants with error bounds.
  std::vector<uint8_t> codes;
  std::vector<std::array<double, 8>> terms;
  // Per axis of the box's vertex grid: coordinates and the plane
  // determinants' separable terms (collision.cpp).
  std::vector<double> axisTerms;
  CollisionCounters counters;
};

// True when the closed triangle (a, b, c) meets an interior-type domain
// element (vertex, edge, face or tetrahedron), or leaves the loaded domain.
// The triangle must not be degenerate.
bool triangleMeetsInteriorElement(const DomainLabels& domain, const Vec3& a, const Vec3& b, const Vec3& c,
                                  CollisionScratch& scratch);

// True when the closed segment [p, q] (a piece of a non-manifold boundary
// edge) meets a closed domain tetrahedron with fewer than three labels, i.e.
// does not stay inside edge-type and vertex-type tetrahedra (paper 5.2), or
// leaves the loaded domain.
bool segmentLeavesEdgeTetrahedra(const DomainLabels& domain, const Vec3& p, const Vec3& q,
                                 CollisionScratch& scratch);

// True when the closed tetrahedron (p0, p1, p2, p3), possibly flat, contains a
// domain vertex: the swept triangle-point test of a vertex moving from p0 to
// p1 with the triangle (p0, p2, p3) (paper 5.2), or leaves the loaded domain.
bool tetrahedronContainsDomainVertex(const DomainLabels& domain, const Vec3& p0, const Vec3& p1, const Vec3& p2,
                                     const Vec3& p3, CollisionScratch& scratch);

// True when p lies inside the box spanned by the loaded domain vertices.
bool insideDomainBox(const DomainLabels& domain, const Vec3& p);

}  // namespace grainmesh
