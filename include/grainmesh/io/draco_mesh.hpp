#pragma once
// Boundary meshes as Google Draco files (.drc, docs/formats.md, "Boundary
// meshes (Draco)"): a compressed triangle mesh whose every corner carries the
// triangle's label pair in a GENERIC int32 x 2 attribute named "labels", so
// the pair travels with the face through Draco's reordering of faces and
// vertices. Winding is kept: the right-hand normal still points from label0
// into label1.
//
// A vertex where facets of different label pairs meet gets one Draco point
// per pair (and Draco splits non-manifold vertices further); the reader merges
// points with identical decoded positions again, so the result has shared
// vertices like the PLY output. Vertex and triangle order are not kept.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <vector>

#include "grainmesh/mesh/position_grid.hpp"
#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

struct DracoWriteOptions {
  // Position quantisation (1..30 bits) on a grid over the bounding box's
  // largest side L: each coordinate moves by at most L / (2^(bits+1) - 2)
  // (plus float32 rounding). 20 bits: 3.1e-5 for L = 64 voxels. 0 = none:
  // float32 coordinates, exact for float data but much larger files.
  int positionQuantizationBits = 20;
  // The mesh's positions lie on this Draco grid (PositionGrid::Kind::kDraco,
  // e.g. the run's): quantise on exactly it, so the file decodes to the
  // mesh's own positions; positionQuantizationBits is then ignored. With
  // verifyVertices, a grid file and an unquantised one are checked to decode
  // to exactly the mesh's positions.
  std::optional<PositionGrid> grid{};
  // 0..10 as draco_encoder's -cl: 0 is fastest (sequential connectivity, no
  // prediction), 10 smallest; 7 is draco_encoder's default.
  int compressionLevel = 7;
  // Decode the encoded bytes before writing and check that no two distinct
  // vertices were quantised onto one point (a ConfigError: raise the bits).
  bool verifyVertices = true;
  // A mesh with more triangles is written as several files of nearly equal
  // triangle ranges, at most this many each (0: always one file), which bounds
  // the writer's memory (encoder and check: 200-250 bytes a triangle). The parts share one
  // quantisation grid (the whole mesh's box), so a vertex on two parts decodes
  // to one position in both and readDracoMeshParts joins them again.
  int64_t maxTrianglesPerFile = 0;
};

// Files for a mesh of `triangles`: 1, or ceil(triangles / maxTrianglesPerFile).
int64_t dracoPartCount(int64_t triangles, const DracoWriteOptions& options);
// `path` itself for one part; else STEM.part-K-of-N.EXT, K from 1 (zero-padded
// to N's width), beside it.
std::vector<std::filesystem::path> dracoPartPaths(const std::filesystem::path& path, int64_t parts);
// Whether `candidate` is one of `path`'s parts for some N (beside it, named as
// dracoPartPaths names them): how a new run finds an old run's parts.
bool isDracoPartPath(const std::filesystem::path& path, const std::filesystem::path& candidate);
// The files beside `path` that are its parts (isDracoPartPath), in name order.
std::vector<std::filesystem::path> existingDracoParts(const std::filesystem::path& path);

// Writes every part to a temporary file and renames them all into place
// only once all are written and checked; then removes an earlier write's
// file or parts of `path` that the new ones did not replace. Returns the
// files written (dracoPartPaths). Each part records "grainmesh_part" K and
// "grainmesh_parts" N in its metadata. Vertices with identical positions are stored once and
// unreferenced vertices are dropped. Throws Error for an inconsistent mesh
// (index out of range, label0 >= label1, non-finite coordinate), ConfigError
// for bad options or a quantisation that merges vertices, ResourceError when
// the file cannot be written.
std::vector<std::filesystem::path> writeDracoMesh(const std::filesystem::path& path, const SurfaceMesh& mesh,
                                                  const DracoWriteOptions& options = {});

// Reads a Draco mesh with a "labels" attribute (as written above). Throws
// InputError naming the file for anything undecodable, a missing or malformed
// labels attribute, corners of one face with different labels, label0 >=
// label1, or a vertex count that differs from the one the writer recorded.
// The result has no vertexIds.
SurfaceMesh readDracoMesh(const std::filesystem::path& path);
// Reads the N parts of one mesh (any order) and merges vertices with identical
// positions across them; a single path may also be a whole mesh. Throws InputError as
// readDracoMesh, and for a file that is not one of N parts or a part given
// twice.
SurfaceMesh readDracoMeshParts(std::span<const std::filesystem::path> paths);

}  // namespace grainmesh
