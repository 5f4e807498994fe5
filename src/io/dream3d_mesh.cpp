// DREAM.3D 6.x triangle geometry + XDMF sidecar (docs/formats.md, "Boundary
// meshes (DREAM.3D + XDMF)"). Attribute names, types and the XDMF layout
// follow what DREAM.3D's DataContainerWriter produces, so DREAM.3D and
// ParaView open the files; all HDF5 calls hold detail::hdf5Mutex().
#include "grainmesh/io/dream3d_mesh.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/mesh/topology.hpp"
#include "io/validate.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "grainmesh/volume/volume_header.hpp"
#include "io/hdf5_handle.hpp"

namespace grainmesh {
namespace {

using detail::H5Id;

constexpr const char* kGeometryGroup = "_SIMPL_GEOMETRY";
constexpr const char* kFaceGroup = "FaceData";
constexpr const char* kVertexGroup = "VertexData";
constexpr uint32_t kTriangleGeometryType = 4;  // IGeometry::Type::Triangle
constexpr uint32_t kVertexMatrixType = 0;      // AttributeMatrix::Type::Vertex
constexpr uint32_t kFaceMatrixType = 2;        // AttributeMatrix::Type::Face
constexpr int32_t kDataArrayVersion = 2;
// Rows per chunk of the compressed datasets (~1.5 MB of triangles).
constexpr hsize_t kChunkRows = 1 << 16;

// ---------------------------------------------------------------- writing

class Hdf5MeshFile {
 public:
  Hdf5MeshFile(const std::filesystem::path& temporary, std::string finalName, int compressionLevel)
      : final_(std::move(finalName)), compressionLevel_(compressionLevel) {
    H5Id access(H5Pcreate(H5P_FILE_ACCESS));
    H5Pset_fclose_degree(access, H5F_CLOSE_STRONG);  // closing the file closes what a failure left open
    H5Id creation = detail::untimedCreation(H5P_FILE_CREATE);
    file_ = H5Id(H5Fcreate(temporary.c_str(), H5F_ACC_TRUNC, creation, access));
    if (!file_.valid()) fail("cannot create the file");
  }
  ~Hdf5MeshFile() { file_.reset(); }

  hid_t file() const { return file_; }

  H5Id createGroup(hid_t parent, const std::string& name) {
    H5Id creation = detail::untimedCreation(H5P_GROUP_CREATE);
    H5Id group(H5Gcreate2(parent, name.c_str(), H5P_DEFAULT, creation, H5P_DEFAULT));
    if (!group.valid()) fail("cannot create group " + name);
    return group;
  }

  void stringAttribute(hid_t object, const char* name, const std::string& value) {
    // Fixed-length, null-terminated, scalar: what DREAM.3D's H5Lite writes.
    H5Id type(H5Tcopy(H5T_C_S1));
    H5Tset_size(type, value.size() + 1);
    H5Tset_strpad(type, H5T_STR_NULLTERM);
    H5Id space(H5Screate(H5S_SCALAR));
    H5Id attribute(H5Acreate2(object, name, type, space, H5P_DEFAULT, H5P_DEFAULT));
    if (!attribute.valid() || H5Awrite(attribute, type, value.c_str()) < 0) fail(std::string("cannot write attribute ") + name);
  }

  template <class T>
  void scalarAttribute(hid_t object, const char* name, hid_t fileType, hid_t memoryType, T value) {
    H5Id space(H5Screate(H5S_SCALAR));
    H5Id attribute(H5Acreate2(object, name, fileType, space, H5P_DEFAULT, H5P_DEFAULT));
    if (!attribute.valid() || H5Awrite(attribute, memoryType, &value) < 0) fail(std::string("cannot write attribute ") + name);
  }

  void dimensionsAttribute(hid_t object, const char* name, uint64_t value) {
    const hsize_t one = 1;
    H5Id space(H5Screate_simple(1, &one, nullptr));
    H5Id attribute(H5Acreate2(object, name, H5T_STD_U64LE, space, H5P_DEFAULT, H5P_DEFAULT));
    if (!attribute.valid() || H5Awrite(attribute, H5T_NATIVE_UINT64, &value) < 0) fail(std::string("cannot write attribute ") + name);
  }

  void attributeMatrix(hid_t group, uint32_t type, uint64_t tuples) {
    scalarAttribute(group, "AttributeMatrixType", H5T_STD_U32LE, H5T_NATIVE_UINT32, type);
    dimensionsAttribute(group, "TupleDimensions", tuples);
  }

  // A DREAM.3D DataArray: dataset (tuples, components) and its attributes.
  void dataArray(hid_t group, const char* name, hid_t fileType, hid_t memoryType, const void* data, hsize_t tuples,
                 hsize_t components, const char* objectType) {
    const hsize_t shape[2] = {tuples, components};
    H5Id space(H5Screate_simple(2, shape, nullptr));
    H5Id properties = detail::untimedCreation(H5P_DATASET_CREATE);
    if (compressionLevel_ > 0 && tuples > 0) {
      const hsize_t chunk[2] = {std::min(tuples, kChunkRows), components};
      H5Pset_chunk(properties, 2, chunk);
      H5Pset_shuffle(properties);
      H5Pset_deflate(properties, static_cast<unsigned>(compressionLevel_));
    }
    H5Id dataset(H5Dcreate2(group, name, fileType, space, H5P_DEFAULT, properties, H5P_DEFAULT));
    if (!dataset.valid()) fail(std::string("cannot create dataset ") + name);
    if (tuples > 0 && H5Dwrite(dataset, memoryType, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) {
      fail(std::string("cannot write dataset ") + name);
    }
    scalarAttribute(dataset, "DataArrayVersion", H5T_STD_I32LE, H5T_NATIVE_INT32, kDataArrayVersion);
    stringAttribute(dataset, "ObjectType", objectType);
    dimensionsAttribute(dataset, "TupleDimensions", tuples);
    dimensionsAttribute(dataset, "ComponentDimensions", components);
    stringAttribute(dataset, "Tuple Axis Dimensions", fmt::format("x={}", tuples));
  }

  // A scalar string dataset (the pipeline JSON).
  void stringDataset(hid_t parent, const char* name, const std::string& value) {
    H5Id type(H5Tcopy(H5T_C_S1));
    H5Tset_size(type, value.size() + 1);
    H5Tset_strpad(type, H5T_STR_NULLTERM);
    H5Id space(H5Screate(H5S_SCALAR));
    H5Id properties = detail::untimedCreation(H5P_DATASET_CREATE);
    H5Id dataset(H5Dcreate2(parent, name, type, space, H5P_DEFAULT, properties, H5P_DEFAULT));
    if (!dataset.valid() || H5Dwrite(dataset, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, value.c_str()) < 0) {
      fail(std::string("cannot write dataset ") + name);
    }
  }

  void close() {
    bool ok = H5Fflush(file_, H5F_SCOPE_GLOBAL) >= 0;
    ok = file_.reset() && ok;
    if (!ok) fail("cannot finish the file");
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw ResourceError(fmt::format("{}: {} (disk full or not writable?)", final_, what));
  }

 private:
  std::string final_;
  int compressionLevel_;
  H5Id file_;
};

void checkOptions(const Dream3dMeshWriteOptions& options) {
  const std::string& name = options.dataContainerName;
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..") {
    throw ConfigError(fmt::format("DREAM.3D data container name '{}' is invalid; expected a non-empty name without '/'",
                                  name));
  }
  if (options.compressionLevel < 0 || options.compressionLevel > 9) {
    throw ConfigError(fmt::format("DREAM.3D compression level {} out of range; expected 0..9",
                                  options.compressionLevel));
  }
}

void checkWritable(const std::filesystem::path& path, const SurfaceMesh& mesh) {
  const std::string what = "cannot write DREAM.3D mesh " + path.string();
  detail::checkMeshWritable(mesh, what, {.finiteVertices = true});
}

std::string xmlEscape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

// The XDMF 2 sidecar, laid out as DREAM.3D writes it: two-component arrays
// become two scalar hyperslab attributes.
std::string xdmfText(const std::string& h5Name, const std::string& container, size_t vertices, size_t triangles) {
  const std::string base = xmlEscape(h5Name + ":/DataContainers/" + container);
  const std::string name = xmlEscape(container);
  std::string text;
  text += "<?xml version=\"1.0\"?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\"[]>\n";
  text += "<Xdmf xmlns:xi=\"http://www.w3.org/2003/XInclude\" Version=\"2.2\">\n <Domain>\n";
  text += fmt::format("  <Grid Name=\"{}\" GridType=\"Uniform\">\n", name);
  text += fmt::format("    <Topology TopologyType=\"Triangle\" NumberOfElements=\"{}\">\n", triangles);
  text += fmt::format("      <DataItem Format=\"HDF\" NumberType=\"Int\" Precision=\"8\" Dimensions=\"{} 3\">\n",
                      triangles);
  text += fmt::format("        {}/{}/SharedTriList\n      </DataItem>\n    </Topology>\n", base, kGeometryGroup);
  text += "    <Geometry Type=\"XYZ\">\n";
  text += fmt::format("      <DataItem Format=\"HDF\" Dimensions=\"{} 3\" NumberType=\"Float\" Precision=\"4\">\n",
                      vertices);
  text += fmt::format("        {}/{}/SharedVertexList\n      </DataItem>\n    </Geometry>\n", base, kGeometryGroup);
  for (int side = 0; side < 2; ++side) {
    text += fmt::format("    <Attribute Name=\"FaceLabels (Feature {})\" AttributeType=\"Scalar\" Center=\"Cell\">\n",
                        side);
    text += fmt::format("      <DataItem ItemType=\"HyperSlab\" Dimensions=\"{} 1\" Type=\"HyperSlab\">\n", triangles);
    text += fmt::format("        <DataItem Dimensions=\"3 2\" Format=\"XML\">0 {} 1 1 {} 1</DataItem>\n", side,
                        triangles);
    text += fmt::format("        <DataItem Format=\"HDF\" Dimensions=\"{} 2\" NumberType=\"Int\" Precision=\"4\">\n",
                        triangles);
    text += fmt::format("          {}/{}/FaceLabels\n        </DataItem>\n      </DataItem>\n    </Attribute>\n",
                        base, kFaceGroup);
  }
  text += "    <Attribute Name=\"NodeType\" AttributeType=\"Scalar\" Center=\"Node\">\n";
  text += fmt::format("      <DataItem Format=\"HDF\" Dimensions=\"{} 1\" NumberType=\"Char\" Precision=\"1\">\n",
                      vertices);
  text += fmt::format("        {}/{}/NodeType\n      </DataItem>\n    </Attribute>\n", base, kVertexGroup);
  text += "  </Grid>\n </Domain>\n</Xdmf>\n";
  return text;
}

void writeTextFile(const std::filesystem::path& temporary, const std::filesystem::path& finalPath,
                   const std::string& text) {
  std::FILE* file = std::fopen(temporary.c_str(), "wb");
  if (!file) throw ResourceError("cannot open " + finalPath.string() + " for writing: " + std::strerror(errno));
  const bool written = std::fwrite(text.data(), 1, text.size(), file) == text.size();
  const int writeErrno = errno;
  const bool closed = std::fclose(file) == 0;
  if (!written || !closed) {
    throw ResourceError("cannot write " + finalPath.string() + ": " + std::strerror(written ? errno : writeErrno));
  }
}

// ---------------------------------------------------------------- reading

class Hdf5MeshReader {
 public:
  explicit Hdf5MeshReader(const std::filesystem::path& path) : source_(path.string()) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) throw InputError(source_ + ": no such file");
    if (H5Fis_hdf5(path.c_str()) <= 0) {
      throw InputError(source_ + ": not an HDF5 file, or unreadable (expected a DREAM.3D surface mesh)");
    }
    file_ = H5Id(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT));
    if (!file_.valid()) throw InputError(source_ + ": cannot open the HDF5 file (truncated or damaged?)");
  }

  hid_t file() const { return file_; }
  const std::string& source() const { return source_; }

  bool exists(const std::string& path) const {
    std::string partial;
    size_t start = 1;
    while (start <= path.size()) {
      size_t end = path.find('/', start);
      if (end == std::string::npos) end = path.size();
      partial.push_back('/');
      partial.append(path, start, end - start);
      if (H5Lexists(file_, partial.c_str(), H5P_DEFAULT) <= 0) return false;
      start = end + 1;
    }
    return true;
  }

  std::optional<std::string> stringAttribute(const std::string& objectPath, const char* name) const {
    if (!exists(objectPath) || H5Aexists_by_name(file_, objectPath.c_str(), name, H5P_DEFAULT) <= 0) {
      return std::nullopt;
    }
    H5Id attribute(H5Aopen_by_name(file_, objectPath.c_str(), name, H5P_DEFAULT, H5P_DEFAULT));
    H5Id type(H5Aget_type(attribute));
    if (H5Tget_class(type) != H5T_STRING) return std::nullopt;
    if (H5Tis_variable_str(type) > 0) {
      H5Id memoryType(H5Tcopy(H5T_C_S1));
      H5Tset_size(memoryType, H5T_VARIABLE);
      char* value = nullptr;
      if (H5Aread(attribute, memoryType, &value) < 0 || !value) return std::nullopt;
      std::string result(value);
      H5free_memory(value);
      return result;
    }
    std::string value(H5Tget_size(type), '\0');
    if (H5Aread(attribute, type, value.data()) < 0) return std::nullopt;
    value.resize(std::strlen(value.c_str()));
    return value;
  }

  // Reads a 2-D dataset of `components` columns as T (HDF5 converts types).
  template <class T>
  std::vector<T> readTable(const std::string& path, hsize_t components, hid_t memoryType, H5T_class_t expected,
                           hsize_t& rows) const {
    if (!exists(path)) throw InputError(fmt::format("{}: no dataset {}", source_, path));
    H5Id dataset(H5Dopen2(file_, path.c_str(), H5P_DEFAULT));
    if (!dataset.valid()) throw InputError(fmt::format("{}: cannot open dataset {}", source_, path));
    H5Id type(H5Dget_type(dataset));
    if (H5Tget_class(type) != expected) {
      throw InputError(fmt::format("{}: dataset {} has the wrong type; expected {}", source_, path,
                                   expected == H5T_FLOAT ? "floating point values" : "integers"));
    }
    H5Id space(H5Dget_space(dataset));
    const int rank = H5Sget_simple_extent_ndims(space);
    hsize_t shape[2] = {0, 0};
    if (rank == 2) H5Sget_simple_extent_dims(space, shape, nullptr);
    if (rank != 2 || shape[1] != components) {
      throw InputError(fmt::format("{}: dataset {} must have shape (n, {})", source_, path, components));
    }
    rows = shape[0];
    std::vector<T> values(static_cast<size_t>(rows * components));
    if (!values.empty() && H5Dread(dataset, memoryType, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0) {
      throw InputError(fmt::format("{}: cannot read dataset {} (truncated or values out of range?)", source_, path));
    }
    return values;
  }

  // Names of the groups directly below `path`, in name order.
  std::vector<std::string> children(const std::string& path) const {
    std::vector<std::string> names;
    if (!exists(path)) return names;
    H5Id group(H5Gopen2(file_, path.c_str(), H5P_DEFAULT));
    if (!group.valid()) return names;
    H5Literate(group, H5_INDEX_NAME, H5_ITER_INC, nullptr,
                [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
                  static_cast<std::vector<std::string>*>(data)->push_back(name);
                  return 0;
                },
                &names);
    return names;
  }

 private:
  std::string source_;
  H5Id file_;
};

}  // namespace

std::vector<int8_t> dream3dNodeTypes(const SurfaceMesh& mesh) {
  // From each vertex's curve edges alone (mesh/topology.hpp), not the whole
  // analyzeTopology: its facets and polylines cost several times as much
  // memory on the out-of-core pipeline's large surfaces.
  const std::vector<int32_t> curveEdges = curveEdgeCounts(mesh);
  std::vector<int8_t> types(curveEdges.size());
  for (size_t v = 0; v < curveEdges.size(); ++v) {
    const Dream3dNodeType type = curveEdges[v] < 0    ? Dream3dNodeType::kUnused
                                 : curveEdges[v] == 0 ? Dream3dNodeType::kFacet
                                 : curveEdges[v] == 2 ? Dream3dNodeType::kTripleLine
                                                      : Dream3dNodeType::kQuadPoint;
    types[v] = static_cast<int8_t>(type);
  }
  return types;
}

std::filesystem::path dream3dXdmfPath(const std::filesystem::path& h5Path) {
  std::filesystem::path xdmf = h5Path;
  return xdmf.replace_extension(".xdmf");
}

void writeDream3dSurfaceMesh(const std::filesystem::path& h5Path, const SurfaceMesh& mesh,
                             const Dream3dMeshWriteOptions& options) {
  checkOptions(options);
  checkWritable(h5Path, mesh);
  if (options.writeXdmf && dream3dXdmfPath(h5Path) == h5Path) {
    throw ConfigError(h5Path.string() + ": the DREAM.3D mesh file must not itself end in .xdmf");
  }

  // Everything but the HDF5 calls happens outside the global lock.
  const std::vector<int8_t> nodeTypes = dream3dNodeTypes(mesh);
  // Vertices (double -> float32) and triangles (int32 -> int64) are
  // converted by HDF5 piece by piece while writing: no whole-mesh copies,
  // which for the out-of-core pipeline's large surfaces would cost 36 bytes a
  // triangle.
  static_assert(sizeof(Vec3) == 3 * sizeof(double) && sizeof(mesh.triangles[0]) == 3 * sizeof(int32_t));
  const hsize_t nv = mesh.vertices.size(), nt = mesh.triangles.size();

  AtomicOutputPath h5Output(h5Path);
  std::optional<AtomicOutputPath> xdmfOutput;
  if (options.writeXdmf) xdmfOutput.emplace(dream3dXdmfPath(h5Path));
  {
    detail::Hdf5Lock lock;
    Hdf5MeshFile file(h5Output.temporaryPath(), h5Path.string(), options.compressionLevel);
    const hid_t root = file.file();
    file.stringAttribute(root, "FileVersion", "7.0");
    file.stringAttribute(root, "DREAM3D Version", "6.5.0 (grainmesh)");
    {
      H5Id pipeline = file.createGroup(root, "Pipeline");
      file.scalarAttribute(pipeline, "Pipeline Version", H5T_STD_I32LE, H5T_NATIVE_INT32, int32_t{2});
      file.stringDataset(pipeline, "Pipeline",
                         R"({"PipelineBuilder":{"Name":"grainmesh boundary mesh","Number_Filters":0,"Version":6}})");
    }
    file.createGroup(root, "DataContainerBundles");
    H5Id containers = file.createGroup(root, "DataContainers");
    H5Id container = file.createGroup(containers, options.dataContainerName);
    {
      H5Id geometry = file.createGroup(container, kGeometryGroup);
      file.scalarAttribute(geometry, "GeometryType", H5T_STD_U32LE, H5T_NATIVE_UINT32, kTriangleGeometryType);
      file.stringAttribute(geometry, "GeometryTypeName", "TriangleGeometry");
      file.stringAttribute(geometry, "GeometryName", "TriangleGeometry");
      file.scalarAttribute(geometry, "UnitDimensionality", H5T_STD_U32LE, H5T_NATIVE_UINT32, uint32_t{2});
      file.scalarAttribute(geometry, "SpatialDimensionality", H5T_STD_U32LE, H5T_NATIVE_UINT32, uint32_t{3});
      file.dataArray(geometry, "SharedVertexList", H5T_IEEE_F32LE, H5T_NATIVE_DOUBLE, mesh.vertices.data(), nv, 3,
                     "DataArray<float>");
      file.dataArray(geometry, "SharedTriList", H5T_STD_I64LE, H5T_NATIVE_INT32, mesh.triangles.data(), nt, 3,
                     "DataArray<int64_t>");
    }
    {
      H5Id faces = file.createGroup(container, kFaceGroup);
      file.attributeMatrix(faces, kFaceMatrixType, nt);
      file.dataArray(faces, "FaceLabels", H5T_STD_I32LE, H5T_NATIVE_INT32, mesh.triangleLabels.data(), nt, 2,
                     "DataArray<int32_t>");
    }
    {
      H5Id nodes = file.createGroup(container, kVertexGroup);
      file.attributeMatrix(nodes, kVertexMatrixType, nv);
      file.dataArray(nodes, "NodeType", H5T_STD_I8LE, H5T_NATIVE_INT8, nodeTypes.data(), nv, 1, "DataArray<int8_t>");
    }
    container.reset();
    containers.reset();
    file.close();
  }
  if (xdmfOutput) {
    writeTextFile(xdmfOutput->temporaryPath(), xdmfOutput->finalPath(),
                  xdmfText(h5Path.filename().string(), options.dataContainerName, nv, nt));
  }
  h5Output.commit();
  if (xdmfOutput) xdmfOutput->commit();
}

SurfaceMesh readDream3dSurfaceMesh(const std::filesystem::path& h5Path, const Dream3dMeshReadOptions& options) {
  detail::Hdf5Lock lock;
  const Hdf5MeshReader file(h5Path);
  const std::string& source = file.source();

  std::string container = options.dataContainerName;
  if (container.empty()) {
    for (const std::string& name : file.children("/DataContainers")) {
      const std::string geometry = "/DataContainers/" + name + "/" + kGeometryGroup;
      if (file.stringAttribute(geometry, "GeometryTypeName") == "TriangleGeometry") {
        container = name;
        break;
      }
    }
    if (container.empty()) {
      throw InputError(source + ": no data container under /DataContainers holds a TriangleGeometry (expected a "
                                "DREAM.3D surface mesh)");
    }
  }
  const std::string base = "/DataContainers/" + container;
  if (!file.exists(base)) throw InputError(fmt::format("{}: no data container {}", source, base));

  SurfaceMesh mesh;
  hsize_t nv = 0, nt = 0, nl = 0;
  const std::string vertexPath = base + "/" + kGeometryGroup + "/SharedVertexList";
  const std::vector<double> vertices = file.readTable<double>(vertexPath, 3, H5T_NATIVE_DOUBLE, H5T_FLOAT, nv);
  const std::string trianglePath = base + "/" + kGeometryGroup + "/SharedTriList";
  const std::vector<int64_t> triangles = file.readTable<int64_t>(trianglePath, 3, H5T_NATIVE_INT64, H5T_INTEGER, nt);
  std::string labelPath = base + "/" + kFaceGroup + "/FaceLabels";
  if (!file.exists(labelPath)) {
    // Another face attribute matrix name: take the first holding FaceLabels.
    for (const std::string& name : file.children(base)) {
      if (file.exists(base + "/" + name + "/FaceLabels")) {
        labelPath = base + "/" + name + "/FaceLabels";
        break;
      }
    }
  }
  const std::vector<int64_t> labels = file.readTable<int64_t>(labelPath, 2, H5T_NATIVE_INT64, H5T_INTEGER, nl);
  if (nl != nt) {
    throw InputError(fmt::format("{}: {} has {} rows but {} has {} triangles", source, labelPath, nl, trianglePath, nt));
  }
  if (nv > static_cast<hsize_t>(std::numeric_limits<int32_t>::max())) {
    throw InputError(fmt::format("{}: {} vertices exceed the int32 index range", source, nv));
  }

  mesh.vertices.resize(nv);
  for (size_t v = 0; v < nv; ++v) {
    for (int k = 0; k < 3; ++k) {
      mesh.vertices[v][k] = vertices[3 * v + k];
      if (!std::isfinite(mesh.vertices[v][k])) {
        throw InputError(fmt::format("{}: {} row {} is not finite", source, vertexPath, v));
      }
    }
  }
  mesh.triangles.resize(nt);
  mesh.triangleLabels.resize(nt);
  for (size_t t = 0; t < nt; ++t) {
    std::array<int32_t, 3> triangle{};
    for (int k = 0; k < 3; ++k) {
      const int64_t v = triangles[3 * t + k];
      if (v < 0 || v >= static_cast<int64_t>(nv)) {
        throw InputError(fmt::format("{}: {} row {} has vertex index {}; expected 0..{}", source, trianglePath, t, v,
                                     static_cast<int64_t>(nv) - 1));
      }
      triangle[k] = static_cast<int32_t>(v);
    }
    int64_t a = labels[2 * t], b = labels[2 * t + 1];
    if (a > b) {
      std::swap(a, b);
      std::swap(triangle[1], triangle[2]);  // keep the normal pointing from FaceLabels[0] into [1]
    }
    if (a == b || a < kVoidLabel || b > std::numeric_limits<int32_t>::max()) {
      throw InputError(fmt::format("{}: {} row {} holds ({}, {}); expected two different labels >= -1", source,
                                   labelPath, t, labels[2 * t], labels[2 * t + 1]));
    }
    mesh.triangles[t] = triangle;
    mesh.triangleLabels[t] = {static_cast<int32_t>(a), static_cast<int32_t>(b)};
  }
  return mesh;
}

}  // namespace grainmesh
