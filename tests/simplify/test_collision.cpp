// Collision tests against the implicit domain: hand-made cases for each kind
// of contact, the invariant on real midpoint surfaces, and agreement with a
// brute-force enumeration of every domain element (which has no filters).
#include "grainmesh/simplify/collision.hpp"

#include <gtest/gtest.h>

#include <random>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/extract/tet_domain.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/mesh/predicates.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "grainmesh/simplify/confine.hpp"

namespace grainmesh {
namespace {

MemoryVolume makeVolume(int64_t nx, int64_t ny, int64_t nz, const std::vector<int32_t>& labels) {
  VolumeHeader header;
  header.dims = {nx, ny, nz};
  for (int32_t z = 0; z < nz; ++z) header.knownSlices.push_back(z);
  MemoryVolume volume(header);
  volume.labels() = labels;
  return volume;
}

DomainLabels domainOf(MemoryVolume& volume) { return DomainLabels::fromVolume(volume); }

// A small triangle around `centre` in the plane with normal `axis`.
std::array<Vec3, 3> smallTriangle(const Vec3& centre, int axis, double radius) {
  std::array<Vec3, 3> t{centre, centre, centre};
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  t[0][u] += radius;
  t[1][u] -= radius / 2;
  t[1][v] += radius;
  t[2][u] -= radius / 2;
  t[2][v] -= radius;
  return t;
}

bool meets(const DomainLabels& domain, const std::array<Vec3, 3>& t) {
  CollisionScratch scratch;
  return triangleMeetsInteriorElement(domain, t[0], t[1], t[2], scratch);
}

TEST(DomainLabels, PadsWithVoidAndRejectsUnknownLabels) {
  MemoryVolume volume = makeVolume(2, 1, 1, {3, 4});
  const DomainLabels domain = domainOf(volume);
  EXPECT_EQ(domain.label(0, 0, 0), 3);
  EXPECT_EQ(domain.label(1, 0, 0), 4);
  EXPECT_EQ(domain.label(-1, 0, 0), kVoidLabel);
  EXPECT_EQ(domain.label(2, 0, 0), kVoidLabel);
  EXPECT_EQ(domain.label(0, 1, -1), kVoidLabel);
  EXPECT_EQ(domain.cubeBegin(), (std::array<int64_t, 3>{-1, -1, -1}));
  EXPECT_EQ(domain.cubeEnd(), (std::array<int64_t, 3>{2, 1, 1}));

  MemoryVolume unknown = makeVolume(2, 1, 1, {3, kUnknownLabel});
  EXPECT_THROW(DomainLabels::fromVolume(unknown), InputError);
}

TEST(DomainLabels, WorldCoordinatesFollowSpacingAndOrigin) {
  VolumeHeader header;
  header.dims = {3, 2, 2};
  header.spacing = {0.5, 2.0, 3.0};
  header.origin = {1.0, -1.0, 10.0};
  const DomainLabels domain(header);
  const Vec3 p = domain.vertexPosition(2, 1, -1);
  EXPECT_DOUBLE_EQ(p[0], 2.0);
  EXPECT_DOUBLE_EQ(p[1], 1.0);
  EXPECT_DOUBLE_EQ(p[2], 7.0);
  EXPECT_TRUE(insideDomainBox(domain, {0.5, -3.0, 7.0}));
  EXPECT_FALSE(insideDomainBox(domain, {0.49, 0.0, 10.0}));
}

TEST(DomainLabels, PartialDomainsRefuseUnknownSlices) {
  VolumeHeader header;
  header.dims = {2, 2, 6};
  DomainLabels domain(header, 2, 4);  // slices 2 and 3 known
  EXPECT_EQ(domain.cubeBegin()[2], 2);
  EXPECT_EQ(domain.cubeEnd()[2], 3);  // only the cube between slices 2 and 3
  std::vector<int32_t> slice(4, 7);
  domain.setSlice(2, slice);
  domain.setSlice(3, slice);
  CollisionScratch scratch;
  // A triangle between the known slices but reaching slice 4.
  EXPECT_TRUE(triangleMeetsInteriorElement(domain, {0.2, 0.2, 2.5}, {0.4, 0.2, 3.6}, {0.2, 0.4, 2.5}, scratch));
  EXPECT_EQ(scratch.counters.refusedOutside, 1);
}

// Facets are simplified against crops of a slice window (issue 8): a crop
// is the same domain as the box read from the volume, and where it meets the
// window's unknown border it stays unknown.
TEST(DomainLabels, CropEqualsTheBoxReadFromTheVolumeAndKeepsUnknownFaces) {
  std::vector<int32_t> labels(5 * 4 * 6);
  for (size_t i = 0; i < labels.size(); ++i) labels[i] = static_cast<int32_t>(i * 7 % 5);
  MemoryVolume volume = makeVolume(5, 4, 6, labels);
  const DomainLabels whole = domainOf(volume);
  for (const auto& [begin, end] : std::vector<std::pair<std::array<int64_t, 3>, std::array<int64_t, 3>>>{
           {{0, 0, 0}, {5, 4, 6}}, {{1, 0, 2}, {4, 3, 6}}, {{0, 1, 1}, {2, 4, 3}}}) {
    const DomainLabels crop = whole.crop(begin, end);
    const DomainLabels read = DomainLabels::fromVolumeBox(volume, begin, end);
    EXPECT_EQ(crop.cubeBegin(), read.cubeBegin());
    EXPECT_EQ(crop.cubeEnd(), read.cubeEnd());
    EXPECT_EQ(crop.header().origin, read.header().origin);
    const Dims d = crop.dims();
    for (int64_t z = -1; z <= d.nz; ++z)
      for (int64_t y = -1; y <= d.ny; ++y)
        for (int64_t x = -1; x <= d.nx; ++x) ASSERT_EQ(crop.label(x, y, z), read.label(x, y, z)) << x << y << z;
  }
  // A window of slices 2..5 whose lower slice is its unknown border.
  VolumeHeader header = volume.header();
  header.dims.nz = 4;
  DomainLabels window(header, 1, 4);
  const DomainLabels atBorder = window.crop({0, 0, 0}, {5, 4, 2});
  EXPECT_EQ(atBorder.cubeBegin()[2], 1);  // still unknown below slice 1
  const DomainLabels inside = window.crop({0, 0, 1}, {5, 4, 3});
  EXPECT_EQ(inside.cubeBegin()[2], 0);
  EXPECT_EQ(inside.cubeEnd()[2], 1);
  EXPECT_THROW(window.crop({0, 0, 0}, {6, 4, 2}), ConfigError);
}

// Pieces of a volume must have bit-identical domain vertices: with spacing
// 0.4, origin + 0.4 * begin + 0.4 * i is not origin + 0.4 * (begin + i), and
// the exact tests then judged triangles against voxel centres an ulp away
// from the real ones (27 voxels on the wrong side of the per-facet surface of
// the ferrite EBSD sections, spacing 0.4 x 0.4 x 0.12).
TEST(DomainLabels, PiecesHaveTheWholeDomainsVertexCoordinatesBitForBit) {
  MemoryVolume volume = makeVolume(37, 23, 29, std::vector<int32_t>(37 * 23 * 29, 1));
  VolumeHeader header = volume.header();
  header.spacing = {0.4, 0.7, 0.12};
  header.origin = {0.3, -1.7, 0.1};
  MemoryVolume spaced(header);
  spaced.labels() = volume.labels();
  const DomainLabels whole = domainOf(spaced);
  const std::array<int64_t, 3> begin{7, 13, 19}, end{37, 23, 29};
  const DomainLabels read = DomainLabels::fromVolumeBox(spaced, begin, end);
  const DomainLabels cropped = whole.crop(begin, end);
  const DomainLabels cropOfCrop = read.crop({3, 1, 2}, {30, 10, 10});
  const std::array<int64_t, 3> counts{37, 23, 29};
  for (int axis = 0; axis < 3; ++axis) {
    for (int64_t i = -1; i + begin[axis] <= counts[axis]; ++i) {
      const double expected = header.origin[axis] + header.spacing[axis] * static_cast<double>(i + begin[axis]);
      ASSERT_EQ(read.coordinate(axis, i), expected) << "axis " << axis << " index " << i;
      ASSERT_EQ(cropped.coordinate(axis, i), expected) << "axis " << axis << " index " << i;
      ASSERT_EQ(whole.coordinate(axis, i + begin[axis]), expected);
    }
  }
  EXPECT_EQ(cropOfCrop.coordinate(0, 0), whole.coordinate(0, begin[0] + 3));
  EXPECT_EQ(cropOfCrop.coordinate(2, 5), whole.coordinate(2, begin[2] + 2 + 5));
}

// The five-tetrahedra split alternates with the cube parity of the whole
// volume, so a crop or block at an odd offset must keep the whole volume's
// tetrahedra: every query inside it answers as the whole domain does (a
// crop that restarted the parity at its corner refused valid moves and let
// triangles cross the extraction's face diagonals).
TEST(DomainLabels, PiecesAtOddOffsetsAnswerAsTheWholeDomain) {
  const int64_t nx = 9, ny = 8, nz = 7;
  std::mt19937 rng(11);
  std::uniform_int_distribution<int32_t> labelOf(0, 2);
  std::vector<int32_t> labels(static_cast<size_t>(nx * ny * nz));
  for (int32_t& label : labels) label = labelOf(rng);
  MemoryVolume volume = makeVolume(nx, ny, nz, labels);
  const DomainLabels whole = domainOf(volume);
  const std::array<int32_t, 2> facet{0, 1};
  int64_t differingParity = 0;
  for (const auto& [begin, end] : std::vector<std::pair<std::array<int64_t, 3>, std::array<int64_t, 3>>>{
           {{1, 0, 0}, {8, 8, 7}}, {{1, 2, 2}, {8, 7, 6}}, {{0, 3, 0}, {7, 8, 5}}, {{2, 2, 2}, {7, 7, 7}}}) {
    const DomainLabels crop = whole.crop(begin, end);
    const DomainLabels read = DomainLabels::fromVolumeBox(volume, begin, end);
    EXPECT_EQ(crop.volumeOffset(), begin);
    EXPECT_EQ(read.volumeOffset(), begin);
    // A crop of a crop adds the offsets.
    const DomainLabels inner = crop.crop({1, 1, 1}, {end[0] - begin[0], end[1] - begin[1], end[2] - begin[2]});
    EXPECT_EQ(inner.volumeOffset(), (std::array<int64_t, 3>{begin[0] + 1, begin[1] + 1, begin[2] + 1}));
    differingParity += ((begin[0] + begin[1] + begin[2]) & 1) != 0;
    // Points strictly inside the piece's known cubes (whole voxel indices
    // begin .. end - 1), at quarter steps so planes pass through domain
    // vertices, edges and faces too.
    std::array<std::uniform_int_distribution<int64_t>, 3> quarter{
        std::uniform_int_distribution<int64_t>(4 * begin[0] + 1, 4 * (end[0] - 1) - 1),
        std::uniform_int_distribution<int64_t>(4 * begin[1] + 1, 4 * (end[1] - 1) - 1),
        std::uniform_int_distribution<int64_t>(4 * begin[2] + 1, 4 * (end[2] - 1) - 1)};
    auto point = [&] {
      return Vec3{double(quarter[0](rng)) / 4, double(quarter[1](rng)) / 4, double(quarter[2](rng)) / 4};
    };
    int64_t meetingWhole = 0;
    for (int trial = 0; trial < 3000; ++trial) {
      const Vec3 a = point(), b = point(), c = point();
      if (isDegenerateTriangle(a, b, c)) continue;
      CollisionScratch scratch;
      const bool expected = triangleMeetsInteriorElement(whole, a, b, c, scratch);
      meetingWhole += expected;
      ASSERT_EQ(triangleMeetsInteriorElement(crop, a, b, c, scratch), expected) << trial;
      ASSERT_EQ(triangleMeetsInteriorElement(read, a, b, c, scratch), expected) << trial;
      const bool expectedSegment = segmentLeavesEdgeTetrahedra(whole, a, b, scratch);
      ASSERT_EQ(segmentLeavesEdgeTetrahedra(crop, a, b, scratch), expectedSegment) << trial;
      ASSERT_EQ(segmentLeavesEdgeTetrahedra(read, a, b, scratch), expectedSegment) << trial;
      const bool expectedForeign = triangleMeetsForeignTetrahedron(whole, a, b, c, facet);
      ASSERT_EQ(triangleMeetsForeignTetrahedron(crop, a, b, c, facet), expectedForeign) << trial;
    }
    // Small triangles: both answers occur, so the agreement says something.
    int64_t smallMeeting = 0, smallTotal = 0;
    for (int trial = 0; trial < 3000; ++trial) {
      const Vec3 centre = point();
      const auto t = smallTriangle(centre, trial % 3, 0.3);
      bool inside = true;
      for (const Vec3& p : t) {
        for (int axis = 0; axis < 3; ++axis) {
          inside = inside && p[axis] > double(begin[axis]) && p[axis] < double(end[axis] - 1);
        }
      }
      if (!inside) continue;
      ++smallTotal;
      const bool expected = meets(whole, t);
      smallMeeting += expected;
      ASSERT_EQ(meets(crop, t), expected) << trial;
      ASSERT_EQ(meets(read, t), expected) << trial;
    }
    EXPECT_GT(smallMeeting, 0);
    EXPECT_LT(smallMeeting, smallTotal);
    EXPECT_GT(meetingWhole, 0);
  }
  EXPECT_GE(differingParity, 2);
}

TEST(InteriorElements, VoxelCentreIsForbidden) {
  MemoryVolume volume = makeVolume(2, 1, 1, {0, 1});
  const DomainLabels domain = domainOf(volume);
  EXPECT_TRUE(meets(domain, smallTriangle({0, 0, 0}, 2, 0.3)));
  // The same triangle moved onto the midpoint between the two labels is free.
  EXPECT_FALSE(meets(domain, smallTriangle({0.5, 0, 0}, 0, 0.3)));
  // Touching the centre with a corner only is still a contact.
  EXPECT_TRUE(meets(domain, {Vec3{0, 0, 0}, Vec3{0.4, 0.1, 0}, Vec3{0.4, -0.1, 0.1}}));
}

TEST(InteriorElements, EdgeBetweenEqualLabelsIsForbidden) {
  MemoryVolume volume = makeVolume(3, 1, 1, {0, 0, 1});
  const DomainLabels domain = domainOf(volume);
  // Crossing the 0-0 edge between voxels 0 and 1 (away from its ends) ...
  EXPECT_TRUE(meets(domain, smallTriangle({0.5, 0, 0}, 0, 0.1)));
  // ... but not the 0-1 edge between voxels 1 and 2.
  EXPECT_FALSE(meets(domain, smallTriangle({1.5, 0, 0}, 0, 0.1)));
}

TEST(InteriorElements, FaceAndTetrahedronOfOneLabelAreForbidden) {
  // A 2x2x2 block of label 0: the cube between the centres is interior.
  MemoryVolume block = makeVolume(2, 2, 2, std::vector<int32_t>(8, 0));
  const DomainLabels domain = domainOf(block);
  EXPECT_TRUE(meets(domain, smallTriangle({0.5, 0.5, 0.5}, 2, 0.05)));
  // A triangle strictly inside the central tetrahedron's face plane x+y+z=...
  // is also inside closed tetrahedra; and one in the middle of a cube face.
  EXPECT_TRUE(meets(domain, smallTriangle({0.5, 0.5, 0.0}, 2, 0.05)));
  // Between the block and the void padding layer (x = -0.5): free.
  EXPECT_FALSE(meets(domain, smallTriangle({-0.5, 0.5, 0.5}, 0, 0.3)));
}

TEST(InteriorElements, TriangleLeavingTheDomainIsRefused) {
  MemoryVolume volume = makeVolume(2, 1, 1, {0, 1});
  const DomainLabels domain = domainOf(volume);
  CollisionScratch scratch;
  EXPECT_TRUE(triangleMeetsInteriorElement(domain, {-1.5, 0, 0}, {0.5, 0.2, 0}, {0.5, 0, 0.2}, scratch));
  EXPECT_EQ(scratch.counters.refusedOutside, 1);
}

TEST(SweptVertex, TetrahedronContainingACentreIsFound) {
  MemoryVolume volume = makeVolume(2, 2, 2, {0, 1, 1, 0, 1, 0, 0, 1});
  const DomainLabels domain = domainOf(volume);
  CollisionScratch scratch;
  // A vertex moving from x = 0.5 to x = 1.5 past the centre (1, 0, 0).
  const Vec3 a{0.5, -0.3, -0.3}, b{0.5, 0.4, -0.3}, c{0.5, 0.0, 0.4};
  EXPECT_TRUE(tetrahedronContainsDomainVertex(domain, {1.5, 0, 0}, a, b, c, scratch));
  EXPECT_FALSE(tetrahedronContainsDomainVertex(domain, {0.9, 0, 0}, a, b, c, scratch));
  // Exactly reaching the centre counts (closed tetrahedron).
  EXPECT_TRUE(tetrahedronContainsDomainVertex(domain, {1.0, 0, 0}, a, b, c, scratch));
  // A flat tetrahedron (the apex in the triangle's plane) containing a centre.
  EXPECT_TRUE(tetrahedronContainsDomainVertex(domain, {1, 0.5, 0.5}, {1, -0.2, -0.2}, {1, 0.5, -0.2},
                                              {1, -0.2, 0.5}, scratch));
  EXPECT_FALSE(tetrahedronContainsDomainVertex(domain, {0.6, 0.5, 0.5}, {0.6, -0.2, -0.2}, {0.6, 0.5, -0.2},
                                               {0.6, -0.2, 0.5}, scratch));
}

TEST(EdgeSegments, MustStayInEdgeAndVertexTetrahedra) {
  // Three labels meet along the z axis between the four voxel columns.
  MemoryVolume volume = makeVolume(2, 2, 2, {0, 1, 2, 2, 0, 1, 2, 2});
  const DomainLabels domain = domainOf(volume);
  SurfaceMesh mesh = extractMidpointSurface(volume).mesh;
  const MeshTopology topology = analyzeTopology(mesh);
  CollisionScratch scratch;
  int segments = 0;
  for (const BoundaryEdge& edge : topology.boundaryEdges) {
    for (size_t i = 0; i + 1 < edge.vertices.size(); ++i) {
      const Vec3& p = mesh.vertices[static_cast<size_t>(edge.vertices[i])];
      const Vec3& q = mesh.vertices[static_cast<size_t>(edge.vertices[i + 1])];
      EXPECT_FALSE(segmentLeavesEdgeTetrahedra(domain, p, q, scratch));
      ++segments;
    }
  }
  EXPECT_GT(segments, 0);
  // A segment from inside the three-label region out to the middle of the
  // label-2 half (two-label or one-label tetrahedra there) leaves.
  EXPECT_TRUE(segmentLeavesEdgeTetrahedra(domain, {0.5, 0.5, 0.5}, {0.5, 1.0, 0.5}, scratch));
}

// Every triangle and boundary-edge segment of a midpoint surface satisfies
// the invariant the simplifier keeps: this also checks that the domain's
// tetrahedra are the extraction's.
TEST(InteriorElements, MidpointSurfacesAreFree) {
  std::mt19937 random(7);
  for (int trial = 0; trial < 3; ++trial) {
    const int64_t n = 5;
    std::vector<int32_t> labels(static_cast<size_t>(n * n * n));
    for (auto& l : labels) l = static_cast<int32_t>(random() % 4);
    MemoryVolume volume = makeVolume(n, n, n, labels);
    const DomainLabels domain = domainOf(volume);
    const SurfaceMesh mesh = extractMidpointSurface(volume).mesh;
    CollisionScratch scratch;
    for (const auto& t : mesh.triangles) {
      ASSERT_FALSE(triangleMeetsInteriorElement(domain, mesh.vertices[static_cast<size_t>(t[0])],
                                                mesh.vertices[static_cast<size_t>(t[1])],
                                                mesh.vertices[static_cast<size_t>(t[2])], scratch));
    }
    const MeshTopology topology = analyzeTopology(mesh);
    for (const BoundaryEdge& edge : topology.boundaryEdges) {
      for (size_t i = 0; i + 1 < edge.vertices.size(); ++i) {
        ASSERT_FALSE(segmentLeavesEdgeTetrahedra(domain, mesh.vertices[static_cast<size_t>(edge.vertices[i])],
                                                 mesh.vertices[static_cast<size_t>(edge.vertices[i + 1])], scratch));
      }
    }
  }
}

// ---------------------------------------------------------------- brute force

struct BruteDomain {
  const DomainLabels& domain;
  template <class Visit>
  void forEachTet(Visit&& visit) const {
    for (int64_t z = domain.cubeBegin()[2]; z < domain.cubeEnd()[2]; ++z)
      for (int64_t y = domain.cubeBegin()[1]; y < domain.cubeEnd()[1]; ++y)
        for (int64_t x = domain.cubeBegin()[0]; x < domain.cubeEnd()[0]; ++x)
          for (const auto& tet : cubeTetrahedra(cubeParity(x, y, z))) {
            std::array<Vec3, 4> p;
            std::array<int32_t, 4> l;
            for (int i = 0; i < 4; ++i) {
              const auto o = cubeCornerOffset(tet[i]);
              p[i] = domain.vertexPosition(x + o[0], y + o[1], z + o[2]);
              l[i] = domain.label(x + o[0], y + o[1], z + o[2]);
            }
            visit(p, l);
          }
  }
};

bool bruteTriangleMeets(const DomainLabels& domain, const Vec3& a, const Vec3& b, const Vec3& c) {
  bool found = false;
  BruteDomain{domain}.forEachTet([&](const std::array<Vec3, 4>& p, const std::array<int32_t, 4>& l) {
    for (int mask = 1; mask < 16 && !found; ++mask) {
      // Simplices with all corners of one label.
      std::vector<Vec3> s;
      int32_t label = 0;
      bool mono = true;
      for (int i = 0; i < 4; ++i) {
        if (!(mask & (1 << i))) continue;
        if (s.empty()) label = l[i];
        mono = mono && l[i] == label;
        s.push_back(p[i]);
      }
      if (!mono) continue;
      if (s.size() == 1) {
        found = classifySegmentTriangle(s[0], s[0], a, b, c) != SegmentTriangleContact::kDisjoint;
      } else if (s.size() == 2) {
        found = segmentIntersectsTriangle(s[0], s[1], a, b, c);
      } else if (s.size() == 3) {
        found = trianglesIntersect(a, b, c, s[0], s[1], s[2]);
      } else {
        for (const Vec3* q : {&a, &b, &c}) {
          found = found || locatePointInTetrahedron(*q, s[0], s[1], s[2], s[3]) != TetrahedronLocation::kOutside;
        }
      }
    }
  });
  return found;
}

bool bruteSegmentLeaves(const DomainLabels& domain, const Vec3& p, const Vec3& q) {
  bool found = false;
  BruteDomain{domain}.forEachTet([&](const std::array<Vec3, 4>& t, const std::array<int32_t, 4>& l) {
    if (found) return;
    std::vector<int32_t> distinct(l.begin(), l.end());
    std::sort(distinct.begin(), distinct.end());
    distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
    if (distinct.size() >= 3) return;
    if (locatePointInTetrahedron(p, t[0], t[1], t[2], t[3]) != TetrahedronLocation::kOutside ||
        locatePointInTetrahedron(q, t[0], t[1], t[2], t[3]) != TetrahedronLocation::kOutside) {
      found = true;
      return;
    }
    const int faces[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
    for (const auto& f : faces) found = found || segmentIntersectsTriangle(p, q, t[f[0]], t[f[1]], t[f[2]]);
  });
  return found;
}

bool bruteTetContainsVertex(const DomainLabels& domain, const Vec3& p0, const Vec3& p1, const Vec3& p2,
                            const Vec3& p3) {
  for (int64_t z = domain.cubeBegin()[2]; z <= domain.cubeEnd()[2]; ++z)
    for (int64_t y = domain.cubeBegin()[1]; y <= domain.cubeEnd()[1]; ++y)
      for (int64_t x = domain.cubeBegin()[0]; x <= domain.cubeEnd()[0]; ++x) {
        if (locatePointInTetrahedron(domain.vertexPosition(x, y, z), p0, p1, p2, p3) != TetrahedronLocation::kOutside) {
          return true;
        }
      }
  return false;
}

// Random points, often snapped onto domain vertices, edge midpoints and face
// planes so the exact fallbacks get exercised, kept inside the domain box.
Vec3 randomPoint(std::mt19937& random, int64_t n) {
  std::uniform_real_distribution<double> coordinate(-0.9, static_cast<double>(n) - 0.1);
  Vec3 p{coordinate(random), coordinate(random), coordinate(random)};
  const unsigned mode = random() % 4;
  for (double& x : p) {
    if (mode == 1) x = std::round(x);
    if (mode == 2) x = std::round(x * 2) / 2;
    if (mode == 3 && random() % 2) x = std::round(x);
  }
  return p;
}

TEST(CollisionBruteForce, FiltersAgreeWithExhaustiveExactTests) {
  std::mt19937 random(12345);
  const int64_t n = 4;
  int meetsCount = 0, freeCount = 0;
  for (int volumeTrial = 0; volumeTrial < 4; ++volumeTrial) {
    std::vector<int32_t> labels(static_cast<size_t>(n * n * n));
    for (auto& l : labels) l = static_cast<int32_t>(random() % 3);
    MemoryVolume volume = makeVolume(n, n, n, labels);
    const DomainLabels domain = domainOf(volume);
    CollisionScratch scratch;
    for (int trial = 0; trial < 150; ++trial) {
      const Vec3 a = randomPoint(random, n);
      Vec3 b = a, c = a;
      std::uniform_real_distribution<double> offset(-1.2, 1.2);
      for (int k = 0; k < 3; ++k) {
        b[k] = std::clamp(a[k] + offset(random), -1.0, static_cast<double>(n));
        c[k] = std::clamp(a[k] + offset(random), -1.0, static_cast<double>(n));
      }
      if (isDegenerateTriangle(a, b, c)) continue;
      const bool expected = bruteTriangleMeets(domain, a, b, c);
      ASSERT_EQ(triangleMeetsInteriorElement(domain, a, b, c, scratch), expected)
          << "triangle (" << a[0] << "," << a[1] << "," << a[2] << ") (" << b[0] << "," << b[1] << "," << b[2]
          << ") (" << c[0] << "," << c[1] << "," << c[2] << ")";
      (expected ? meetsCount : freeCount)++;
      ASSERT_EQ(segmentLeavesEdgeTetrahedra(domain, a, b, scratch), bruteSegmentLeaves(domain, a, b));
      const Vec3 d = randomPoint(random, n);
      ASSERT_EQ(tetrahedronContainsDomainVertex(domain, a, b, c, d, scratch), bruteTetContainsVertex(domain, a, b, c, d));
    }
  }
  // Both outcomes occur (the cases are not all trivial).
  EXPECT_GT(meetsCount, 50);
  EXPECT_GT(freeCount, 10);
}

}  // namespace
}  // namespace grainmesh
