// GCC 12 reports -Wmaybe-uninitialized inside <regex>'s automaton (a false
// positive, with the sanitizer build's flags), which the XML checks below use.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "grainmesh/io/dream3d_mesh.hpp"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/extract/midpoint_surface.hpp"
#include "grainmesh/io/memory_volume.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "grainmesh/volume/synth.hpp"
#include "hdf5_object_times.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

using testing::ScratchDir;

// Two tetrahedra sharing the face 012 (regions 1 and 2) in the void.
SurfaceMesh twoTetrahedra() {
  SurfaceMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.25, 0.5, -1.5}};
  mesh.triangles = {{0, 3, 1}, {0, 2, 3}, {1, 3, 2}, {0, 1, 4}, {1, 2, 4}, {2, 0, 4}, {0, 2, 1}};
  mesh.triangleLabels = {{-1, 1}, {-1, 1}, {-1, 1}, {-1, 2}, {-1, 2}, {-1, 2}, {1, 2}};
  return mesh;
}

SurfaceMesh sphereBoxesSurface(int64_t n) {
  MemoryVolume volume = testing::synthVolume(SynthShape::kSphereBoxes, {n, n, n});
  return extractMidpointSurface(volume).mesh;
}

std::string readText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

std::set<std::string> folderContents(const std::filesystem::path& folder) {
  std::set<std::string> found;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) found.insert(entry.path().filename());
  return found;
}

// Minimal HDF5 inspection for the layout checks.
class H5File {
 public:
  explicit H5File(const std::filesystem::path& path, unsigned flags = H5F_ACC_RDONLY)
      : id_(H5Fopen(path.c_str(), flags, H5P_DEFAULT)) {}
  ~H5File() {
    if (id_ >= 0) H5Fclose(id_);
  }
  hid_t id() const { return id_; }
  bool exists(const std::string& path) const {
    std::string partial;
    for (size_t start = 1; start <= path.size();) {
      size_t end = std::min(path.find('/', start), path.size());
      partial.push_back('/');
      partial.append(path, start, end - start);
      if (H5Lexists(id_, partial.c_str(), H5P_DEFAULT) <= 0) return false;
      start = end + 1;
    }
    return true;
  }
  std::string stringAttribute(const std::string& object, const char* name) const {
    hid_t attribute = H5Aopen_by_name(id_, object.c_str(), name, H5P_DEFAULT, H5P_DEFAULT);
    if (attribute < 0) return "<missing>";
    hid_t type = H5Aget_type(attribute);
    std::string value(H5Tget_size(type), '\0');
    H5Aread(attribute, type, value.data());
    H5Tclose(type);
    H5Aclose(attribute);
    return value.substr(0, std::strlen(value.c_str()));
  }
  std::vector<uint64_t> numberAttribute(const std::string& object, const char* name) const {
    hid_t attribute = H5Aopen_by_name(id_, object.c_str(), name, H5P_DEFAULT, H5P_DEFAULT);
    if (attribute < 0) return {};
    hid_t space = H5Aget_space(attribute);
    std::vector<uint64_t> values(static_cast<size_t>(H5Sget_simple_extent_npoints(space)));
    H5Aread(attribute, H5T_NATIVE_UINT64, values.data());
    H5Sclose(space);
    H5Aclose(attribute);
    return values;
  }
  // Dataset shape and (class, size in bytes, signed).
  std::vector<hsize_t> shape(const std::string& path) const {
    hid_t dataset = H5Dopen2(id_, path.c_str(), H5P_DEFAULT);
    hid_t space = H5Dget_space(dataset);
    std::vector<hsize_t> dims(H5Sget_simple_extent_ndims(space));
    H5Sget_simple_extent_dims(space, dims.data(), nullptr);
    H5Sclose(space);
    H5Dclose(dataset);
    return dims;
  }
  std::string typeName(const std::string& path) const {
    hid_t dataset = H5Dopen2(id_, path.c_str(), H5P_DEFAULT);
    hid_t type = H5Dget_type(dataset);
    std::string name = H5Tget_class(type) == H5T_FLOAT ? "float" : H5Tget_sign(type) == H5T_SGN_2 ? "int" : "uint";
    name += std::to_string(8 * H5Tget_size(type));
    H5Tclose(type);
    H5Dclose(dataset);
    return name;
  }
  template <class T>
  std::vector<T> read(const std::string& path, hid_t memoryType) const {
    hid_t dataset = H5Dopen2(id_, path.c_str(), H5P_DEFAULT);
    hid_t space = H5Dget_space(dataset);
    std::vector<T> values(static_cast<size_t>(H5Sget_simple_extent_npoints(space)));
    H5Dread(dataset, memoryType, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
    H5Sclose(space);
    H5Dclose(dataset);
    return values;
  }
  template <class T>
  void write(const std::string& path, hid_t memoryType, const std::vector<T>& values) const {
    hid_t dataset = H5Dopen2(id_, path.c_str(), H5P_DEFAULT);
    H5Dwrite(dataset, memoryType, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
    H5Dclose(dataset);
  }

 private:
  hid_t id_;
};

const std::string kBase = "/DataContainers/TriangleDataContainer";

TEST(Dream3dMesh, RoundTripKeepsVerticesTrianglesAndLabels) {
  ScratchDir dir;
  SurfaceMesh mesh = twoTetrahedra();
  mesh.vertices[4] = {0.1, 1.0 / 3.0, -2.5e3};  // not exact in float32
  for (int level : {0, 1}) {
    writeDream3dSurfaceMesh(dir / "m.dream3d", mesh, {.compressionLevel = level});
    const SurfaceMesh back = readDream3dSurfaceMesh(dir / "m.dream3d");
    ASSERT_EQ(back.vertices.size(), mesh.vertices.size());
    for (size_t v = 0; v < mesh.vertices.size(); ++v)
      for (int k = 0; k < 3; ++k) EXPECT_EQ(back.vertices[v][k], static_cast<float>(mesh.vertices[v][k]));
    EXPECT_EQ(back.triangles, mesh.triangles);
    EXPECT_EQ(back.triangleLabels, mesh.triangleLabels);
    EXPECT_TRUE(back.vertexIds.empty());
  }
  EXPECT_EQ(folderContents(dir.path()), (std::set<std::string>{"m.dream3d", "m.xdmf"}));
}

// No object times: the same surface gives the same bytes, as a resumed run's
// outputs must equal an uninterrupted run's.
TEST(Dream3dMesh, FileCarriesNoObjectTimes) {
  ScratchDir dir;
  for (int level : {0, 1}) {
    writeDream3dSurfaceMesh(dir / "m.dream3d", twoTetrahedra(), {.compressionLevel = level});
    EXPECT_EQ(testing::countTimedHdf5Objects(dir / "m.dream3d"), 0);
  }
}

TEST(Dream3dMesh, FileHasDream3dLayoutAndAttributes) {
  ScratchDir dir;
  const SurfaceMesh mesh = twoTetrahedra();
  writeDream3dSurfaceMesh(dir / "m.h5", mesh, {.dataContainerName = "Surface"});
  const H5File file(dir / "m.h5");
  ASSERT_GE(file.id(), 0);
  EXPECT_EQ(file.stringAttribute("/", "FileVersion"), "7.0");
  EXPECT_NE(file.stringAttribute("/", "DREAM3D Version"), "<missing>");
  EXPECT_TRUE(file.exists("/DataContainerBundles"));
  EXPECT_TRUE(file.exists("/Pipeline/Pipeline"));

  const std::string geometry = "/DataContainers/Surface/_SIMPL_GEOMETRY";
  EXPECT_EQ(file.stringAttribute(geometry, "GeometryTypeName"), "TriangleGeometry");
  EXPECT_EQ(file.stringAttribute(geometry, "GeometryName"), "TriangleGeometry");
  EXPECT_EQ(file.numberAttribute(geometry, "GeometryType"), std::vector<uint64_t>{4});
  EXPECT_EQ(file.numberAttribute(geometry, "SpatialDimensionality"), std::vector<uint64_t>{3});
  EXPECT_EQ(file.numberAttribute(geometry, "UnitDimensionality"), std::vector<uint64_t>{2});

  struct Expected {
    std::string path, type, objectType;
    std::vector<hsize_t> shape;
  };
  const std::vector<Expected> arrays = {
      {geometry + "/SharedVertexList", "float32", "DataArray<float>", {5, 3}},
      {geometry + "/SharedTriList", "int64", "DataArray<int64_t>", {7, 3}},
      {"/DataContainers/Surface/FaceData/FaceLabels", "int32", "DataArray<int32_t>", {7, 2}},
      {"/DataContainers/Surface/VertexData/NodeType", "int8", "DataArray<int8_t>", {5, 1}},
  };
  for (const Expected& array : arrays) {
    SCOPED_TRACE(array.path);
    ASSERT_TRUE(file.exists(array.path));
    EXPECT_EQ(file.typeName(array.path), array.type);
    EXPECT_EQ(file.shape(array.path), array.shape);
    EXPECT_EQ(file.stringAttribute(array.path, "ObjectType"), array.objectType);
    EXPECT_EQ(file.numberAttribute(array.path, "DataArrayVersion"), std::vector<uint64_t>{2});
    EXPECT_EQ(file.numberAttribute(array.path, "TupleDimensions"), std::vector<uint64_t>{array.shape[0]});
    EXPECT_EQ(file.numberAttribute(array.path, "ComponentDimensions"), std::vector<uint64_t>{array.shape[1]});
    EXPECT_EQ(file.stringAttribute(array.path, "Tuple Axis Dimensions"), "x=" + std::to_string(array.shape[0]));
  }
  EXPECT_EQ(file.numberAttribute("/DataContainers/Surface/FaceData", "AttributeMatrixType"), std::vector<uint64_t>{2});
  EXPECT_EQ(file.numberAttribute("/DataContainers/Surface/FaceData", "TupleDimensions"), std::vector<uint64_t>{7});
  EXPECT_EQ(file.numberAttribute("/DataContainers/Surface/VertexData", "AttributeMatrixType"),
            std::vector<uint64_t>{0});
  EXPECT_EQ(file.numberAttribute("/DataContainers/Surface/VertexData", "TupleDimensions"), std::vector<uint64_t>{5});
  // The shared face's three edges carry three triangles each and form one
  // closed boundary loop through vertices 0, 1, 2: triple lines, no quad points.
  const auto nodeTypes = file.read<int8_t>("/DataContainers/Surface/VertexData/NodeType", H5T_NATIVE_INT8);
  EXPECT_EQ(nodeTypes, dream3dNodeTypes(mesh));
  EXPECT_EQ(nodeTypes, (std::vector<int8_t>{3, 3, 3, 2, 2}));
}

TEST(Dream3dMesh, NodeTypesFollowTheTopology) {
  ScratchDir dir;
  const SurfaceMesh mesh = sphereBoxesSurface(16);
  const MeshTopology topology = analyzeTopology(mesh);
  ASSERT_EQ(topology.boundaryVertices.size(), 2u);
  ASSERT_EQ(topology.boundaryEdges.size(), 4u);
  std::set<int32_t> onEdges;
  for (const auto& edge : topology.boundaryEdges) onEdges.insert(edge.vertices.begin(), edge.vertices.end());

  writeDream3dSurfaceMesh(dir / "s.dream3d", mesh);
  const H5File file(dir / "s.dream3d");
  const auto types = file.read<int8_t>(kBase + "/VertexData/NodeType", H5T_NATIVE_INT8);
  ASSERT_EQ(types.size(), mesh.vertices.size());
  EXPECT_EQ(std::count(types.begin(), types.end(), 4), static_cast<long>(topology.boundaryVertices.size()));
  EXPECT_EQ(std::count(types.begin(), types.end(), 3), static_cast<long>(onEdges.size() - 2));
  EXPECT_EQ(std::count(types.begin(), types.end(), 2), static_cast<long>(mesh.vertices.size() - onEdges.size()));
  for (const auto& vertex : topology.boundaryVertices) EXPECT_EQ(types[vertex.vertex], 4);
}

// Tag balance of an XML text (ignoring declarations and comments); returns
// the first problem or "".
std::string xmlProblem(const std::string& text) {
  std::vector<std::string> open;
  const std::regex tag(R"(<(/?)([A-Za-z_][\w:.-]*)[^<>]*?(/?)>)");
  std::string stripped = std::regex_replace(text, std::regex(R"(<\?[^>]*\?>|<!--[\s\S]*?-->|<!DOCTYPE[^>]*>)"), "");
  for (auto it = std::sregex_iterator(stripped.begin(), stripped.end(), tag); it != std::sregex_iterator(); ++it) {
    const std::smatch& m = *it;
    if (m[1] == "/") {
      if (open.empty() || open.back() != m[2]) return "unexpected </" + m[2].str() + ">";
      open.pop_back();
    } else if (m[3] != "/") {
      open.push_back(m[2]);
    }
  }
  return open.empty() ? "" : "unclosed <" + open.back() + ">";
}

TEST(Dream3dMesh, XdmfNamesTheDatasetsAndSizes) {
  ScratchDir dir;
  const SurfaceMesh mesh = sphereBoxesSurface(12);
  const size_t nv = mesh.vertices.size(), nt = mesh.triangles.size();
  writeDream3dSurfaceMesh(dir / "surface.dream3d", mesh);
  EXPECT_EQ(dream3dXdmfPath(dir / "surface.dream3d"), dir / "surface.xdmf");
  const std::string xdmf = readText(dir / "surface.xdmf");
  EXPECT_EQ(xmlProblem(xdmf), "");
  EXPECT_NE(xdmf.find("<Xdmf "), std::string::npos);
  EXPECT_NE(xdmf.find("TopologyType=\"Triangle\" NumberOfElements=\"" + std::to_string(nt) + "\""), std::string::npos);
  EXPECT_NE(xdmf.find("<Geometry Type=\"XYZ\">"), std::string::npos);

  // Every HDF reference is relative (file name only), exists, and its
  // Dimensions match the dataset.
  const H5File file(dir / "surface.dream3d");
  const std::regex item(R"re(<DataItem Format="HDF"[^>]*Dimensions="(\d+) (\d+)"[^>]*>\s*([^<\s][^<]*?)\s*</DataItem>)re");
  std::set<std::string> referenced;
  for (auto it = std::sregex_iterator(xdmf.begin(), xdmf.end(), item); it != std::sregex_iterator(); ++it) {
    const std::string reference = (*it)[3];
    const std::string prefix = "surface.dream3d:";
    ASSERT_EQ(reference.rfind(prefix, 0), 0u) << reference;
    const std::string dataset = reference.substr(prefix.size());
    ASSERT_TRUE(file.exists(dataset)) << dataset;
    EXPECT_EQ(file.shape(dataset), (std::vector<hsize_t>{std::stoull((*it)[1]), std::stoull((*it)[2])})) << dataset;
    referenced.insert(dataset);
  }
  EXPECT_EQ(referenced, (std::set<std::string>{kBase + "/_SIMPL_GEOMETRY/SharedTriList",
                                               kBase + "/_SIMPL_GEOMETRY/SharedVertexList",
                                               kBase + "/FaceData/FaceLabels", kBase + "/VertexData/NodeType"}));
  // FaceLabels as two cell scalars (hyperslabs of column 0 and 1), NodeType on the nodes.
  EXPECT_NE(xdmf.find("FaceLabels (Feature 0)\" AttributeType=\"Scalar\" Center=\"Cell\""), std::string::npos);
  EXPECT_NE(xdmf.find("0 1 1 1 " + std::to_string(nt) + " 1</DataItem>"), std::string::npos);
  EXPECT_NE(xdmf.find("\"NodeType\" AttributeType=\"Scalar\" Center=\"Node\""), std::string::npos);
  EXPECT_NE(xdmf.find("Dimensions=\"" + std::to_string(nv) + " 1\" NumberType=\"Char\""), std::string::npos);

  if (std::system("command -v xmllint > /dev/null 2>&1") == 0) {
    const std::string command = "xmllint --noout --nonet '" + (dir / "surface.xdmf").string() + "' 2>&1";
    EXPECT_EQ(std::system(command.c_str()), 0);
  }
}

TEST(Dream3dMesh, XdmfCanBeSkipped) {
  ScratchDir dir;
  writeDream3dSurfaceMesh(dir / "m.h5", twoTetrahedra(), {.writeXdmf = false});
  EXPECT_EQ(folderContents(dir.path()), std::set<std::string>{"m.h5"});
}

TEST(Dream3dMesh, ReversedPairsInForeignFilesAreSwappedWithTheirWinding) {
  ScratchDir dir;
  const SurfaceMesh mesh = twoTetrahedra();
  writeDream3dSurfaceMesh(dir / "m.dream3d", mesh);
  {
    const H5File file(dir / "m.dream3d", H5F_ACC_RDWR);
    auto labels = file.read<int32_t>(kBase + "/FaceData/FaceLabels", H5T_NATIVE_INT32);
    std::swap(labels[12], labels[13]);  // triangle 6: (2, 1)
    file.write(kBase + "/FaceData/FaceLabels", H5T_NATIVE_INT32, labels);
  }
  const SurfaceMesh back = readDream3dSurfaceMesh(dir / "m.dream3d");
  EXPECT_EQ(back.triangleLabels[6], (std::array<int32_t, 2>{1, 2}));
  EXPECT_EQ(back.triangles[6], (std::array<int32_t, 3>{0, 1, 2}));  // reversed
}

TEST(Dream3dMesh, MalformedFilesAreInputErrors) {
  ScratchDir dir;
  EXPECT_THROW(readDream3dSurfaceMesh(dir / "none.dream3d"), InputError);
  { std::ofstream(dir / "junk.dream3d") << "not hdf5"; }
  EXPECT_THROW(readDream3dSurfaceMesh(dir / "junk.dream3d"), InputError);

  writeDream3dSurfaceMesh(dir / "m.dream3d", twoTetrahedra());
  EXPECT_THROW(readDream3dSurfaceMesh(dir / "m.dream3d", {.dataContainerName = "Other"}), InputError);
  {
    const H5File file(dir / "m.dream3d", H5F_ACC_RDWR);
    auto triangles = file.read<int64_t>(kBase + "/_SIMPL_GEOMETRY/SharedTriList", H5T_NATIVE_INT64);
    triangles[4] = 5;  // one past the last vertex
    file.write(kBase + "/_SIMPL_GEOMETRY/SharedTriList", H5T_NATIVE_INT64, triangles);
  }
  try {
    readDream3dSurfaceMesh(dir / "m.dream3d");
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("m.dream3d"), std::string::npos) << message;
    EXPECT_NE(message.find("SharedTriList row 1"), std::string::npos) << message;
  }

  writeDream3dSurfaceMesh(dir / "e.dream3d", twoTetrahedra());
  {
    const H5File file(dir / "e.dream3d", H5F_ACC_RDWR);
    auto labels = file.read<int32_t>(kBase + "/FaceData/FaceLabels", H5T_NATIVE_INT32);
    labels[0] = labels[1];  // equal labels
    file.write(kBase + "/FaceData/FaceLabels", H5T_NATIVE_INT32, labels);
  }
  EXPECT_THROW(readDream3dSurfaceMesh(dir / "e.dream3d"), InputError);
}

TEST(Dream3dMesh, UnwritablePathIsAResourceErrorAndLeavesNoFile) {
  ScratchDir dir;
  EXPECT_THROW(writeDream3dSurfaceMesh(dir / "missing" / "m.dream3d", twoTetrahedra()), ResourceError);
  // The final name is taken by a folder: the HDF5 file cannot be renamed
  // into place, and neither temporary (nor the sidecar) is left behind.
  std::filesystem::create_directories(dir / "taken.dream3d" / "inside");
  EXPECT_THROW(writeDream3dSurfaceMesh(dir / "taken.dream3d", twoTetrahedra()), ResourceError);
  EXPECT_EQ(folderContents(dir.path()), std::set<std::string>{"taken.dream3d"});
}

TEST(Dream3dMesh, BadOptionsAndMeshesAreRejected) {
  ScratchDir dir;
  const SurfaceMesh mesh = twoTetrahedra();
  EXPECT_THROW(writeDream3dSurfaceMesh(dir / "m.h5", mesh, {.dataContainerName = "a/b"}), ConfigError);
  EXPECT_THROW(writeDream3dSurfaceMesh(dir / "m.h5", mesh, {.compressionLevel = 10}), ConfigError);
  EXPECT_THROW(writeDream3dSurfaceMesh(dir / "m.xdmf", mesh), ConfigError);
  SurfaceMesh reversed = mesh;
  reversed.triangleLabels[0] = {1, -1};
  EXPECT_THROW(writeDream3dSurfaceMesh(dir / "m.h5", reversed), Error);
  SurfaceMesh outOfRange = mesh;
  outOfRange.triangles[0][1] = 5;
  EXPECT_THROW(writeDream3dSurfaceMesh(dir / "m.h5", outOfRange), Error);
  EXPECT_TRUE(folderContents(dir.path()).empty());
}

TEST(Dream3dMesh, EmptyMeshRoundTrips) {
  ScratchDir dir;
  writeDream3dSurfaceMesh(dir / "e.h5", SurfaceMesh{});
  const SurfaceMesh back = readDream3dSurfaceMesh(dir / "e.h5");
  EXPECT_TRUE(back.vertices.empty());
  EXPECT_TRUE(back.triangles.empty());
}

}  // namespace
}  // namespace grainmesh
