#pragma once
// Boundary meshes as a DREAM.3D 6.x triangle geometry (HDF5) with an XDMF
// sidecar for ParaView (docs/formats.md, "Boundary meshes (DREAM.3D + XDMF)").
//
// Layout (DC = the data container name, default "TriangleDataContainer"):
//   /  FileVersion "7.0", "DREAM3D Version"; groups DataContainerBundles, Pipeline
//   /DataContainers/DC/_SIMPL_GEOMETRY   GeometryType 4, GeometryTypeName
//       "TriangleGeometry", GeometryName, SpatialDimensionality 3, UnitDimensionality 2
//       SharedVertexList  float32 (nv, 3)     world x, y, z
//       SharedTriList     int64   (nt, 3)     winding: normal from label0 into label1
//   /DataContainers/DC/FaceData   (AttributeMatrixType 2 = Face)
//       FaceLabels        int32   (nt, 2)     label0 < label1, void = -1
//   /DataContainers/DC/VertexData (AttributeMatrixType 0 = Vertex)
//       NodeType          int8    (nv, 1)     see Dream3dNodeType
// Every array carries DREAM.3D's DataArray attributes (DataArrayVersion 2,
// ObjectType "DataArray<T>", TupleDimensions, ComponentDimensions, "Tuple Axis
// Dimensions"), so DREAM.3D's reader accepts the file.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "grainmesh/mesh/surface_mesh.hpp"

namespace grainmesh {

// DREAM.3D's NodeType values, computed from the boundary topology
// (mesh/topology.hpp). DREAM.3D's "surface" variants (12..14, nodes on the
// outer volume surface) are not used: the void is an ordinary region here.
enum class Dream3dNodeType : int8_t {
  kUnused = 0,      // no triangle uses the vertex
  kFacet = 2,       // inside one facet
  kTripleLine = 3,  // on a boundary edge, not at its end
  kQuadPoint = 4,   // a boundary vertex (four boundary edges meet)
};

// NodeType of every vertex of `mesh`.
std::vector<int8_t> dream3dNodeTypes(const SurfaceMesh& mesh);

struct Dream3dMeshWriteOptions {
  std::string dataContainerName = "TriangleDataContainer";  // no '/'
  // Also write the XDMF sidecar (dream3dXdmfPath) that lets ParaView open the file.
  bool writeXdmf = true;
  // 0: contiguous datasets, as DREAM.3D writes them; 1..9: chunked with
  // shuffle + deflate at that level (any HDF5 reader, ParaView included, reads them).
  int compressionLevel = 1;
};

// The sidecar beside an .h5/.dream3d file: same folder and stem, ".xdmf".
std::filesystem::path dream3dXdmfPath(const std::filesystem::path& h5Path);

// Writes the HDF5 file (and the XDMF sidecar) atomically; vertices are stored
// as float32. Throws Error for an inconsistent mesh (index out of range,
// label0 >= label1, non-finite coordinate), ConfigError for bad options,
// ResourceError when a file cannot be written (nothing is left under the
// final names then).
void writeDream3dSurfaceMesh(const std::filesystem::path& h5Path, const SurfaceMesh& mesh,
                             const Dream3dMeshWriteOptions& options = {});

struct Dream3dMeshReadOptions {
  // Empty: the first data container (by name) holding a TriangleGeometry.
  std::string dataContainerName;
};

// Reads SharedVertexList (float32/64), SharedTriList (any integer type) and
// FaceData/FaceLabels. A pair with label0 > label1 (DREAM.3D does not sort
// them) is swapped and its triangle's winding reversed, so the normal keeps
// pointing from FaceLabels[0] into FaceLabels[1]. Throws InputError naming the
// file and dataset for a missing or malformed array, out-of-range indices,
// equal labels or labels below -1. The result has no vertexIds.
SurfaceMesh readDream3dSurfaceMesh(const std::filesystem::path& h5Path, const Dream3dMeshReadOptions& options = {});

}  // namespace grainmesh
