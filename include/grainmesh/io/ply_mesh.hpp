#pragma once
// Boundary meshes as PLY 1.0 (docs/formats.md, "Boundary meshes (PLY)"):
// vertex x y z (float or double), face `list uchar int vertex_indices`,
// `int label0`, `int label1` with label0 < label1 (void = -1), right-hand
// normal from label0 into label1.
#include <filesystem>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

enum class PlyEncoding { kBinaryLittleEndian, kAscii };
enum class PlyVertexPrecision { kFloat, kDouble };

struct PlyWriteOptions {
  PlyEncoding encoding = PlyEncoding::kBinaryLittleEndian;
  // Float halves the file; double keeps coordinates exact (e.g. for a
  // verifier run on a simplified mesh whose vertices are not on a grid).
  PlyVertexPrecision precision = PlyVertexPrecision::kFloat;
};

// Writes atomically (temporary name, renamed on success). Throws Error for an
// inconsistent mesh (index out of range, label0 >= label1), ResourceError when
// the file cannot be written.
void writePlyMesh(const std::filesystem::path& path, const SurfaceMesh& mesh, const PlyWriteOptions& options = {});

// Reads ascii or binary_little_endian PLY 1.0 with float or double vertices;
// other elements and properties are skipped. Throws InputError naming the file
// and what was expected for anything malformed or truncated, non-triangle
// faces, out-of-range indices, non-finite coordinates, labels below -1 or
// label0 >= label1 (a reversed pair is rejected, never silently flipped).
// The result has no vertexIds.
SurfaceMesh readPlyMesh(const std::filesystem::path& path);

}  // namespace grainmesh
