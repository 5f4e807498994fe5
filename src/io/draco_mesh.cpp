// Draco boundary meshes (docs/formats.md, "Boundary meshes (Draco)").
//
// Layout: one Draco point per (vertex, label pair) combination used by some
// triangle corner. POSITION maps points to the vertices, a GENERIC int32 x 2
// attribute named "labels" maps them to the distinct label pairs. Draco's
// edgebreaker builds connectivity from the position values, so the label
// attribute only adds seams along the boundary edges and costs next to
// nothing inside a facet. Geometry metadata tags the format and records the
// vertex count, which the reader checks after merging points by position.
// Label ids of 2^20 and more travel as indices into a label table (format
// version 2): Draco predicts integer attributes in int32 and entropy-codes
// them with a histogram over their value range, so a large id costs memory in
// proportion to its value and an id near 2^31 overflows.
#include "grainmesh/io/draco_mesh.hpp"

#include <draco/compression/decode.h>
#include <draco/compression/encode.h>
#include <draco/mesh/mesh.h>
#include <draco/metadata/geometry_metadata.h>
#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "grainmesh/errors.hpp"
#include "io/validate.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh {
namespace {

constexpr const char* kFormatKey = "grainmesh_format";
constexpr const char* kFormatName = "grainmesh-boundary-mesh";
constexpr const char* kVersionKey = "grainmesh_format_version";
constexpr int32_t kFormatVersion = 2;       // the newest this build reads
constexpr int32_t kDirectLabelsVersion = 1;  // labels stored as themselves
constexpr int32_t kLabelTableVersion = 2;    // labels stored as indices into kLabelTableKey
constexpr const char* kLabelTableKey = "grainmesh_label_table";
// Labels below this are stored as themselves: Draco's histogram then stays
// at a few tens of MiB at most.
constexpr int32_t kDirectLabelLimit = 1 << 20;
constexpr const char* kVertexCountKey = "grainmesh_vertex_count";
constexpr const char* kTriangleCountKey = "grainmesh_triangle_count";
constexpr const char* kWindingKey = "grainmesh_winding";
constexpr const char* kPartKey = "grainmesh_part";    // 1-based, in files of a mesh written in parts
constexpr const char* kPartsKey = "grainmesh_parts";
constexpr const char* kLabelsName = "labels";

using LabelPair = std::array<int32_t, 2>;

// Exact-position key; +0.0f folds -0 into +0 so equal coordinates compare equal.
struct PositionKey {
  std::array<uint32_t, 3> bits;
  bool operator==(const PositionKey&) const = default;
};

PositionKey positionKey(const std::array<float, 3>& p) {
  return {{std::bit_cast<uint32_t>(p[0] + 0.0f), std::bit_cast<uint32_t>(p[1] + 0.0f),
           std::bit_cast<uint32_t>(p[2] + 0.0f)}};
}

struct PositionKeyHash {
  size_t operator()(const PositionKey& key) const {
    uint64_t h = 0x9e3779b97f4a7c15ull;
    for (uint32_t b : key.bits) {
      h = (h ^ b) * 0xff51afd7ed558ccdull;
      h ^= h >> 32;
    }
    return static_cast<size_t>(h);
  }
};

void checkOptions(const DracoWriteOptions& options) {
  if (options.positionQuantizationBits < 0 || options.positionQuantizationBits > 30) {
    throw ConfigError(fmt::format("draco position quantization bits {} out of range; expected 0 (none) or 1..30",
                                  options.positionQuantizationBits));
  }
  if (options.compressionLevel < 0 || options.compressionLevel > 10) {
    throw ConfigError(fmt::format("draco compression level {} out of range; expected 0..10",
                                  options.compressionLevel));
  }
}

void checkWritable(const std::filesystem::path& path, const SurfaceMesh& mesh) {
  const std::string what = "cannot write Draco mesh " + path.string();
  // Draco 1.5.5 cannot round-trip a mesh without faces (edgebreaker refuses
  // it, the sequential coder writes a file its decoder rejects).
  if (mesh.triangles.empty()) throw Error(what + ": the mesh has no triangles (Draco cannot store an empty mesh)");
  detail::checkMeshWritable(mesh, what, {.finiteVertices = true});
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    // Edgebreaker silently drops triangles with two equal corner positions.
    const auto& [a, b, c] = mesh.triangles[t];
    const auto& p = mesh.vertices;
    if (p[a] == p[b] || p[b] == p[c] || p[c] == p[a]) {
      throw Error(fmt::format("{}: triangle {} ({}, {}, {}) has two corners at one position; Draco cannot store "
                              "degenerate triangles",
                              what, t, a, b, c));
    }
  }
}

// Sorts `points` (coordinates with -0 folded into +0) and counts the distinct
// ones: sorted rather than hashed, which costs only the points themselves.
template <class Point>
int64_t distinctCount(std::vector<Point>& points) {
  for (auto& p : points)
    for (auto& c : p) c += 0;
  std::sort(points.begin(), points.end());
  return std::unique(points.begin(), points.end()) - points.begin();
}

// Distinct positions among the vertices that triangles use: what the reader
// must find again after merging points.
std::vector<bool> usedVertices(const SurfaceMesh& mesh) {
  std::vector<bool> used(mesh.vertices.size(), false);
  for (const auto& triangle : mesh.triangles)
    for (int32_t v : triangle) used[v] = true;
  return used;
}

int64_t distinctUsedPositions(const SurfaceMesh& mesh) {
  const std::vector<bool> used = usedVertices(mesh);
  std::vector<Vec3> positions;
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (used[v]) positions.push_back(mesh.vertices[v]);
  }
  return distinctCount(positions);
}

// The distinct float32 positions of the vertices that triangles use, sorted.
std::array<float, 3> asFloat(const Vec3& p) {
  return {static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2])};
}

std::vector<std::array<float, 3>> usedFloatPositions(const SurfaceMesh& mesh) {
  const std::vector<bool> used = usedVertices(mesh);
  std::vector<std::array<float, 3>> positions;
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (used[v]) positions.push_back(asFloat(mesh.vertices[v]));
  }
  positions.resize(static_cast<size_t>(distinctCount(positions)));
  return positions;
}

// Whether the file must decode to the mesh's own (float32) positions: no
// quantisation, or the grid the positions were snapped to.
bool exactPositions(const DracoWriteOptions& options) {
  return options.grid.has_value() || options.positionQuantizationBits == 0;
}

struct PartOf {
  int32_t part = 0, parts = 0;  // 0: a whole mesh in one file
};

// `grid` (Kind::kDraco): two position values that no point uses, at the
// grid's first and last corner. Draco then derives the quantisation from them
// (origin = the smallest value per axis, range = the largest extent): exactly
// the grid, where its explicit-quantisation options would round origin and
// range to six decimals (Draco 1.5.5 keeps options as std::to_string text).
std::unique_ptr<draco::Mesh> buildDracoMesh(const SurfaceMesh& mesh, int64_t expectedVertices, PartOf partOf,
                                            const std::optional<PositionGrid>& grid) {
  const size_t triangleCount = mesh.triangles.size();
  // Points: the first (vertex, pair) seen per vertex sits in flat arrays, the
  // rare extra pairs (triple lines) in a map.
  std::map<LabelPair, int32_t> pairIndex;
  std::vector<LabelPair> pairs;
  std::vector<int32_t> firstPair(mesh.vertices.size(), -1), firstPoint(mesh.vertices.size(), -1);
  std::unordered_map<uint64_t, int32_t> extraPoints;
  std::vector<int32_t> pointVertex, pointPair;
  pointVertex.reserve(mesh.vertices.size() + mesh.vertices.size() / 4);
  pointPair.reserve(pointVertex.capacity());
  std::vector<std::array<int32_t, 3>> faces(triangleCount);

  for (size_t t = 0; t < triangleCount; ++t) {
    auto [it, inserted] = pairIndex.emplace(mesh.triangleLabels[t], static_cast<int32_t>(pairs.size()));
    if (inserted) pairs.push_back(mesh.triangleLabels[t]);
    const int32_t pair = it->second;
    for (int k = 0; k < 3; ++k) {
      const int32_t v = mesh.triangles[t][k];
      int32_t point;
      if (firstPair[v] < 0) {
        firstPair[v] = pair;
        point = firstPoint[v] = static_cast<int32_t>(pointVertex.size());
        pointVertex.push_back(v);
        pointPair.push_back(pair);
      } else if (firstPair[v] == pair) {
        point = firstPoint[v];
      } else {
        const uint64_t key = (static_cast<uint64_t>(v) << 32) | static_cast<uint32_t>(pair);
        auto [extra, added] = extraPoints.emplace(key, static_cast<int32_t>(pointVertex.size()));
        if (added) {
          pointVertex.push_back(v);
          pointPair.push_back(pair);
        }
        point = extra->second;
      }
      faces[t][k] = point;
    }
  }

  auto result = std::make_unique<draco::Mesh>();
  draco::Mesh& draco = *result;
  draco.set_num_points(static_cast<uint32_t>(pointVertex.size()));
  for (const auto& face : faces) {
    draco.AddFace({draco::PointIndex(face[0]), draco::PointIndex(face[1]), draco::PointIndex(face[2])});
  }

  draco::GeometryAttribute position;
  position.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32, false, sizeof(float) * 3, 0);
  const size_t cornerValues = grid ? 2 : 0;
  const int positionId =
      draco.AddAttribute(position, false, static_cast<uint32_t>(mesh.vertices.size() + cornerValues));
  draco::PointAttribute* positions = draco.attribute(positionId);
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    const std::array<float, 3> p = asFloat(mesh.vertices[v]);
    positions->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(v)), p.data());
  }
  if (grid) {
    std::array<float, 3> first{}, last{};
    for (int k = 0; k < 3; ++k) {
      first[k] = static_cast<float>(grid->origin[k]);
      last[k] = static_cast<float>(grid->origin[k] + grid->range());
    }
    positions->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(mesh.vertices.size())), first.data());
    positions->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(mesh.vertices.size() + 1)),
                                 last.data());
  }

  // Large ids: every pair becomes indices into the sorted table of the labels
  // used, which keeps label0 < label1.
  std::vector<int32_t> labelTable;
  const bool largeLabels = std::any_of(pairs.begin(), pairs.end(),
                                       [](const LabelPair& pair) { return pair[1] >= kDirectLabelLimit; });
  if (largeLabels) {
    for (const LabelPair& pair : pairs) labelTable.insert(labelTable.end(), pair.begin(), pair.end());
    std::sort(labelTable.begin(), labelTable.end());
    labelTable.erase(std::unique(labelTable.begin(), labelTable.end()), labelTable.end());
    auto indexOf = [&](int32_t label) {
      return static_cast<int32_t>(std::lower_bound(labelTable.begin(), labelTable.end(), label) - labelTable.begin());
    };
    for (LabelPair& pair : pairs) pair = {indexOf(pair[0]), indexOf(pair[1])};
  }
  draco::GeometryAttribute labels;
  labels.Init(draco::GeometryAttribute::GENERIC, nullptr, 2, draco::DT_INT32, false, sizeof(int32_t) * 2, 0);
  const int labelsId = draco.AddAttribute(labels, false, static_cast<uint32_t>(pairs.size()));
  draco::PointAttribute* labelValues = draco.attribute(labelsId);
  for (size_t i = 0; i < pairs.size(); ++i) {
    labelValues->SetAttributeValue(draco::AttributeValueIndex(static_cast<uint32_t>(i)), pairs[i].data());
  }
  for (size_t p = 0; p < pointVertex.size(); ++p) {
    const draco::PointIndex point(static_cast<uint32_t>(p));
    positions->SetPointMapEntry(point, draco::AttributeValueIndex(static_cast<uint32_t>(pointVertex[p])));
    labelValues->SetPointMapEntry(point, draco::AttributeValueIndex(static_cast<uint32_t>(pointPair[p])));
  }

  auto metadata = std::make_unique<draco::GeometryMetadata>();
  metadata->AddEntryString(kFormatKey, kFormatName);
  metadata->AddEntryInt(kVersionKey, largeLabels ? kLabelTableVersion : kDirectLabelsVersion);
  if (largeLabels) metadata->AddEntryIntArray(kLabelTableKey, labelTable);
  metadata->AddEntryInt(kVertexCountKey, static_cast<int32_t>(expectedVertices));
  metadata->AddEntryInt(kTriangleCountKey, static_cast<int32_t>(triangleCount));
  metadata->AddEntryString(kWindingKey, "right-hand normal from label0 into label1");
  if (partOf.parts > 0) {
    metadata->AddEntryInt(kPartKey, partOf.part);
    metadata->AddEntryInt(kPartsKey, partOf.parts);
  }
  draco.AddMetadata(std::move(metadata));
  auto labelMetadata = std::make_unique<draco::AttributeMetadata>();
  labelMetadata->AddEntryString("name", kLabelsName);
  draco.AddAttributeMetadata(labelsId, std::move(labelMetadata));
  return result;
}

// The quantisation grid of a mesh written in parts: the whole mesh's box,
// so a vertex shared by two parts decodes to one position in both.
struct QuantisationBox {
  std::array<float, 3> origin{};
  float range = 0;  // 0: Draco's own, from the file's vertices
};

std::string encode(const std::filesystem::path& path, const draco::Mesh& mesh, const DracoWriteOptions& options,
                   const QuantisationBox& box = {}) {
  draco::Encoder encoder;
  const int speed = 10 - options.compressionLevel;
  encoder.SetSpeedOptions(speed, speed);
  if (options.grid) {
    encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, options.grid->bits);  // see buildDracoMesh
  } else if (options.positionQuantizationBits > 0 && box.range > 0) {
    encoder.SetAttributeExplicitQuantization(draco::GeometryAttribute::POSITION, options.positionQuantizationBits, 3,
                                             box.origin.data(), box.range);
  } else if (options.positionQuantizationBits > 0) {
    encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, options.positionQuantizationBits);
  }
  draco::EncoderBuffer buffer;
  const draco::Status status = encoder.EncodeMeshToBuffer(mesh, &buffer);
  if (!status.ok()) {
    throw Error(fmt::format("cannot write Draco mesh {}: the encoder failed: {}", path.string(), status.error_msg()));
  }
  return std::string(buffer.data(), buffer.size());
}

struct DecodedMesh {
  SurfaceMesh mesh;
  int32_t recordedVertices = -1;  // -1: not recorded
  int32_t recordedTriangles = -1;
  PartOf partOf;  // as recorded; 0 of 0 for a whole mesh
};

// Decodes and merges points with identical positions. `source` names the
// file in messages.
DecodedMesh decode(const std::string& bytes, const std::string& source) {
  draco::DecoderBuffer buffer;
  buffer.Init(bytes.data(), bytes.size());
  auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
  if (!type.ok()) {
    throw InputError(fmt::format("{}: not a Draco file ({})", source, type.status().error_msg()));
  }
  if (type.value() != draco::TRIANGULAR_MESH) {
    throw InputError(source + ": the Draco file holds a point cloud; expected a triangle mesh");
  }
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
  if (!decoded.ok()) {
    throw InputError(fmt::format("{}: cannot decode the Draco mesh ({})", source, decoded.status().error_msg()));
  }
  const std::unique_ptr<draco::Mesh> draco = std::move(decoded).value();

  DecodedMesh result;
  std::vector<int32_t> labelTable;  // used when the labels are stored as indices
  bool labelsAreIndices = false;
  const draco::GeometryMetadata* metadata = draco->GetMetadata();
  if (metadata) {
    std::string format;
    int32_t version = 0;
    if (metadata->GetEntryString(kFormatKey, &format) && format == kFormatName &&
        metadata->GetEntryInt(kVersionKey, &version) && version > kFormatVersion) {
      throw InputError(fmt::format("{}: grainmesh Draco format version {}; this build reads up to {}", source,
                                   version, kFormatVersion));
    }
    labelsAreIndices = version >= kLabelTableVersion;
    if (labelsAreIndices && !metadata->GetEntryIntArray(kLabelTableKey, &labelTable)) {
      throw InputError(fmt::format("{}: grainmesh Draco format version {} without its label table '{}'", source,
                                   version, kLabelTableKey));
    }
    metadata->GetEntryInt(kVertexCountKey, &result.recordedVertices);
    metadata->GetEntryInt(kTriangleCountKey, &result.recordedTriangles);
    metadata->GetEntryInt(kPartKey, &result.partOf.part);
    metadata->GetEntryInt(kPartsKey, &result.partOf.parts);
  }

  const draco::PointAttribute* positions = draco->GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (!positions || positions->num_components() != 3) {
    throw InputError(source + ": the Draco mesh has no 3-component POSITION attribute");
  }
  const int labelsId = draco->GetAttributeIdByMetadataEntry("name", kLabelsName);
  if (labelsId < 0) {
    throw InputError(source + ": the Draco mesh has no attribute named 'labels' (expected the triangles' label "
                              "pairs, as grainmesh writes them)");
  }
  const draco::PointAttribute* labels = draco->attribute(labelsId);
  if (labels->num_components() != 2 || !draco::IsDataTypeIntegral(labels->data_type())) {
    throw InputError(source + ": the Draco 'labels' attribute must hold 2 integer components per corner");
  }

  SurfaceMesh& mesh = result.mesh;
  const uint32_t faceCount = draco->num_faces();
  mesh.triangles.resize(faceCount);
  mesh.triangleLabels.resize(faceCount);
  std::vector<int32_t> valueVertex(positions->size(), -1);  // position value -> merged vertex
  std::unordered_map<PositionKey, int32_t, PositionKeyHash> vertexAt;
  vertexAt.reserve(positions->size());
  for (uint32_t f = 0; f < faceCount; ++f) {
    const draco::Mesh::Face& face = draco->face(draco::FaceIndex(f));
    std::array<LabelPair, 3> corner{};
    for (int k = 0; k < 3; ++k) {
      if (face[k].value() >= draco->num_points()) {
        throw InputError(fmt::format("{}: face {} refers to a missing point", source, f));
      }
      const draco::AttributeValueIndex value = positions->mapped_index(face[k]);
      const draco::AttributeValueIndex labelValue = labels->mapped_index(face[k]);
      if (value.value() >= positions->size() || labelValue.value() >= labels->size()) {
        throw InputError(fmt::format("{}: face {} refers to a missing position or label value", source, f));
      }
      int32_t& vertex = valueVertex[value.value()];
      if (vertex < 0) {
        std::array<float, 3> p{};
        if (!positions->ConvertValue<float>(value, 3, p.data())) {
          throw InputError(fmt::format("{}: cannot read position {}", source, value.value()));
        }
        for (float c : p) {
          if (!std::isfinite(c)) throw InputError(fmt::format("{}: position {} is not finite", source, value.value()));
        }
        auto [it, inserted] = vertexAt.emplace(positionKey(p), static_cast<int32_t>(mesh.vertices.size()));
        if (inserted) mesh.vertices.push_back({p[0], p[1], p[2]});
        vertex = it->second;
      }
      mesh.triangles[f][k] = vertex;
      if (!labels->ConvertValue<int32_t>(labelValue, 2, corner[k].data())) {
        throw InputError(fmt::format("{}: cannot read the labels of face {}", source, f));
      }
      if (labelsAreIndices) {
        for (int32_t& label : corner[k]) {
          if (label < 0 || static_cast<size_t>(label) >= labelTable.size()) {
            throw InputError(fmt::format("{}: face {} refers to label {} of a table of {}", source, f, label,
                                         labelTable.size()));
          }
          label = labelTable[static_cast<size_t>(label)];
        }
      }
    }
    if (corner[0] != corner[1] || corner[0] != corner[2]) {
      throw InputError(fmt::format("{}: face {} has different labels at its corners ({}, {}), ({}, {}), ({}, {}); "
                                   "expected one pair per triangle",
                                   source, f, corner[0][0], corner[0][1], corner[1][0], corner[1][1], corner[2][0],
                                   corner[2][1]));
    }
    if (!(corner[0][0] < corner[0][1]) || corner[0][0] < kVoidLabel) {
      throw InputError(fmt::format("{}: face {} has labels ({}, {}); expected -1 <= label0 < label1", source, f,
                                   corner[0][0], corner[0][1]));
    }
    mesh.triangleLabels[f] = corner[0];
  }
  return result;
}

void checkCounts(const DecodedMesh& decoded, const std::string& source) {
  if (decoded.recordedTriangles >= 0 &&
      static_cast<int64_t>(decoded.mesh.triangles.size()) != decoded.recordedTriangles) {
    throw InputError(fmt::format("{}: {} triangles decoded, the writer recorded {}", source,
                                 decoded.mesh.triangles.size(), decoded.recordedTriangles));
  }
  if (decoded.recordedVertices >= 0 &&
      static_cast<int64_t>(decoded.mesh.vertices.size()) != decoded.recordedVertices) {
    throw InputError(fmt::format("{}: {} distinct vertex positions decoded, the writer recorded {} (vertices "
                                 "collapsed by quantisation?)",
                                 source, decoded.mesh.vertices.size(), decoded.recordedVertices));
  }
}


std::string quantisationName(const DracoWriteOptions& options) {
  if (options.grid) return fmt::format("the {}-bit position grid of step {}", options.grid->bits, options.grid->step);
  return options.positionQuantizationBits > 0
             ? fmt::format("{}-bit position quantisation", options.positionQuantizationBits)
             : std::string("rounding to float32");
}

std::string quantisationAdvice(const DracoWriteOptions& options) {
  if (options.grid) return "the mesh's positions are not all on the grid";
  return options.positionQuantizationBits > 0 ? "raise the quantisation bits (or use 0 for none)"
                                              : "vertices closer than float32 resolution cannot be stored in Draco";
}

// Encodes one file's mesh, checks (optionally) that decoding finds every
// distinct vertex again and writes it to a temporary beside `path`, returned
// uncommitted (the caller commits every part together). Returns the decoded
// positions when `decodedPositions` is set (the parts' cross-check).
std::unique_ptr<AtomicOutputPath> writeOneFile(const std::filesystem::path& path, const SurfaceMesh& mesh,
                                               const DracoWriteOptions& options, PartOf partOf,
                                               const QuantisationBox& box,
                                               std::vector<std::array<float, 3>>* decodedPositions) {
  auto output = std::make_unique<AtomicOutputPath>(path);
  const int64_t expectedVertices = distinctUsedPositions(mesh);
  const std::string bytes = encode(path, *buildDracoMesh(mesh, expectedVertices, partOf, options.grid), options, box);

  if (options.verifyVertices) {
    const DecodedMesh check = decode(bytes, path.string() + " (encoded)");
    const auto found = static_cast<int64_t>(check.mesh.vertices.size());
    if (found != expectedVertices || check.mesh.triangles.size() != mesh.triangles.size()) {
      throw ConfigError(fmt::format("cannot write Draco mesh {}: {} merges {} of {} distinct vertices ({} of {} "
                                    "triangles left); {}",
                                    path.string(), quantisationName(options), expectedVertices - found,
                                    expectedVertices, check.mesh.triangles.size(), mesh.triangles.size(),
                                    quantisationAdvice(options)));
    }
    if (exactPositions(options)) {
      std::vector<std::array<float, 3>> decoded;
      for (const Vec3& p : check.mesh.vertices) decoded.push_back(asFloat(p));
      decoded.resize(static_cast<size_t>(distinctCount(decoded)));
      const std::vector<std::array<float, 3>> expected = usedFloatPositions(mesh);
      const auto differ = std::mismatch(expected.begin(), expected.end(), decoded.begin(), decoded.end());
      if (differ.first != expected.end()) {
        const auto& p = *differ.first;
        throw Error(fmt::format("cannot write Draco mesh {}: with {} it does not decode to the mesh's own "
                                "positions (vertex ({}, {}, {}) is not found again)",
                                path.string(), quantisationName(options), p[0], p[1], p[2]));
      }
    }
    if (decodedPositions) {
      for (const Vec3& p : check.mesh.vertices) decodedPositions->push_back(asFloat(p));
    }
  }

  std::FILE* file = std::fopen(output->temporaryPath().c_str(), "wb");
  if (!file) throw ResourceError("cannot open " + path.string() + " for writing: " + std::strerror(errno));
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), file) == bytes.size();
  const int writeErrno = errno;
  const bool closed = std::fclose(file) == 0;
  if (!written || !closed) {
    throw ResourceError("cannot write " + path.string() + ": " + std::strerror(written ? errno : writeErrno));
  }
  return output;
}

// Every part written: all renamed into place, then an earlier write's file
// or parts that the new set does not overwrite removed, so the folder never
// lacks a whole surface nor mixes two.
void commitReplacingEarlierOutputs(const std::filesystem::path& path,
                                   std::vector<std::unique_ptr<AtomicOutputPath>>& outputs) {
  for (auto& output : outputs) output->commit();
  std::error_code error;
  auto isNew = [&](const std::filesystem::path& candidate) {
    return std::any_of(outputs.begin(), outputs.end(),
                       [&](const auto& output) { return output->finalPath() == candidate; });
  };
  if (!isNew(path)) std::filesystem::remove(path, error);
  for (const auto& part : existingDracoParts(path)) {
    if (!isNew(part)) std::filesystem::remove(part, error);
  }
}

// Triangles [first, last) of `mesh` with the vertices they use, renumbered
// in order of first use. `partVertex` (one entry per mesh vertex, all -1) is
// scratch, left all -1 again.
SurfaceMesh triangleRange(const SurfaceMesh& mesh, size_t first, size_t last, std::vector<int32_t>& partVertex) {
  SurfaceMesh part;
  std::vector<int32_t> used;
  part.triangles.reserve(last - first);
  part.triangleLabels.assign(mesh.triangleLabels.begin() + static_cast<std::ptrdiff_t>(first),
                             mesh.triangleLabels.begin() + static_cast<std::ptrdiff_t>(last));
  for (size_t t = first; t < last; ++t) {
    std::array<int32_t, 3> corners{};
    for (int k = 0; k < 3; ++k) {
      const auto v = static_cast<size_t>(mesh.triangles[t][k]);
      if (partVertex[v] < 0) {
        partVertex[v] = static_cast<int32_t>(part.vertices.size());
        part.vertices.push_back(mesh.vertices[v]);
        used.push_back(static_cast<int32_t>(v));
      }
      corners[k] = partVertex[v];
    }
    part.triangles.push_back(corners);
  }
  for (int32_t v : used) partVertex[static_cast<size_t>(v)] = -1;
  return part;
}

}  // namespace

int64_t dracoPartCount(int64_t triangles, const DracoWriteOptions& options) {
  if (options.maxTrianglesPerFile <= 0 || triangles <= options.maxTrianglesPerFile) return 1;
  return (triangles + options.maxTrianglesPerFile - 1) / options.maxTrianglesPerFile;
}

std::vector<std::filesystem::path> dracoPartPaths(const std::filesystem::path& path, int64_t parts) {
  if (parts <= 1) return {path};
  const std::string count = std::to_string(parts);
  std::vector<std::filesystem::path> paths;
  for (int64_t k = 1; k <= parts; ++k) {
    std::filesystem::path part = path;
    part.replace_filename(fmt::format("{}.part-{:0{}}-of-{}{}", path.stem().string(), k, count.size(), count,
                                      path.extension().string()));
    paths.push_back(part);
  }
  return paths;
}

bool isDracoPartPath(const std::filesystem::path& path, const std::filesystem::path& candidate) {
  if (candidate.parent_path() != path.parent_path()) return false;
  const std::string name = candidate.filename().string();
  const std::string head = path.stem().string() + ".part-", tail = path.extension().string();
  if (name.size() <= head.size() + tail.size() || name.compare(0, head.size(), head) != 0 ||
      name.compare(name.size() - tail.size(), tail.size(), tail) != 0) {
    return false;
  }
  const std::string middle = name.substr(head.size(), name.size() - head.size() - tail.size());
  const size_t of = middle.find("-of-");
  auto digits = [](const std::string& text) {
    return !text.empty() && std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  return of != std::string::npos && digits(middle.substr(0, of)) && digits(middle.substr(of + 4));
}

std::vector<std::filesystem::path> existingDracoParts(const std::filesystem::path& path) {
  std::vector<std::filesystem::path> parts;
  std::error_code error;
  const std::filesystem::path folder = path.parent_path().empty() ? "." : path.parent_path();
  for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
    const std::filesystem::path candidate = path.parent_path() / entry.path().filename();
    if (isDracoPartPath(path, candidate)) parts.push_back(candidate);
  }
  std::sort(parts.begin(), parts.end());
  return parts;
}

std::vector<std::filesystem::path> writeDracoMesh(const std::filesystem::path& path, const SurfaceMesh& mesh,
                                                  const DracoWriteOptions& options) {
  checkOptions(options);
  checkWritable(path, mesh);
  const int64_t parts = dracoPartCount(static_cast<int64_t>(mesh.triangles.size()), options);
  const std::vector<std::filesystem::path> paths = dracoPartPaths(path, parts);
  std::vector<std::unique_ptr<AtomicOutputPath>> outputs;
  if (options.grid && options.grid->kind != PositionGrid::Kind::kDraco) {
    throw ConfigError("cannot write Draco mesh " + path.string() + ": the given position grid is not a Draco grid");
  }
  if (parts == 1) {
    outputs.push_back(writeOneFile(path, mesh, options, {}, {}, nullptr));
    commitReplacingEarlierOutputs(path, outputs);
    return paths;
  }
  // One quantisation grid for every part: the whole mesh's box, as Draco
  // would compute it for one file (float32 coordinates).
  QuantisationBox box;
  if (!options.grid) {
    std::array<float, 3> lo, hi;
    lo.fill(std::numeric_limits<float>::infinity());
    hi.fill(-std::numeric_limits<float>::infinity());
    for (const auto& triangle : mesh.triangles)
      for (int32_t v : triangle)
        for (int k = 0; k < 3; ++k) {
          const float c = static_cast<float>(mesh.vertices[static_cast<size_t>(v)][k]);
          lo[k] = std::min(lo[k], c);
          hi[k] = std::max(hi[k], c);
        }
    box.origin = lo;
    for (int k = 0; k < 3; ++k) box.range = std::max(box.range, hi[k] - lo[k]);
    if (box.range <= 0) box.range = 1.0f;
  }
  // Consecutive triangle ranges of (nearly) equal size.
  const size_t triangles = mesh.triangles.size();
  const size_t perPart = (triangles + static_cast<size_t>(parts) - 1) / static_cast<size_t>(parts);
  std::vector<std::array<float, 3>> decodedPositions;
  std::vector<int32_t> partVertex(mesh.vertices.size(), -1);
  for (int64_t k = 0; k < parts; ++k) {
    const size_t first = static_cast<size_t>(k) * perPart, last = std::min(triangles, first + perPart);
    const SurfaceMesh part = triangleRange(mesh, first, last, partVertex);
    outputs.push_back(writeOneFile(paths[static_cast<size_t>(k)], part, options,
                                   {static_cast<int32_t>(k + 1), static_cast<int32_t>(parts)}, box,
                                   options.verifyVertices ? &decodedPositions : nullptr));
  }
  if (options.verifyVertices) {
    // Within each part nothing merged; across parts, distinct vertices
    // quantised onto one point would merge when the parts are read together.
    const int64_t expected = distinctUsedPositions(mesh);
    const int64_t found = distinctCount(decodedPositions);
    if (found != expected) {
      throw ConfigError(fmt::format("cannot write Draco mesh {} in {} parts: {} merges {} of {} distinct vertices "
                                    "across the parts; {}",
                                    path.string(), parts, quantisationName(options), expected - found, expected,
                                    quantisationAdvice(options)));
    }
  }
  commitReplacingEarlierOutputs(path, outputs);
  return paths;
}

namespace {

DecodedMesh readFile(const std::filesystem::path& path) {
  const std::string source = path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw InputError(source + ": no such file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(source + ": cannot open for reading");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(source + ": read error");
  DecodedMesh decoded = decode(bytes, source);
  checkCounts(decoded, source);
  return decoded;
}

}  // namespace

SurfaceMesh readDracoMesh(const std::filesystem::path& path) { return std::move(readFile(path).mesh); }

SurfaceMesh readDracoMeshParts(std::span<const std::filesystem::path> paths) {
  if (paths.empty()) throw InputError("no Draco files to read");
  SurfaceMesh mesh;
  std::unordered_map<PositionKey, int32_t, PositionKeyHash> vertexAt;
  std::vector<bool> seenPart(paths.size(), false);
  for (const std::filesystem::path& path : paths) {
    const std::string source = path.string();
    DecodedMesh decoded = readFile(path);
    const SurfaceMesh& part = decoded.mesh;
    const PartOf& partOf = decoded.partOf;
    if (partOf.parts == 0 && paths.size() == 1) return std::move(decoded.mesh);  // a whole mesh
    if (partOf.parts != static_cast<int32_t>(paths.size()) || partOf.part < 1 || partOf.part > partOf.parts) {
      throw InputError(fmt::format("{}: recorded as part {} of {}; expected one of the {} parts given", source,
                                   partOf.part, partOf.parts, paths.size()));
    }
    if (seenPart[static_cast<size_t>(partOf.part - 1)]) {
      throw InputError(fmt::format("{}: part {} of {} given twice", source, partOf.part, partOf.parts));
    }
    seenPart[static_cast<size_t>(partOf.part - 1)] = true;
    std::vector<int32_t> merged(part.vertices.size());
    for (size_t v = 0; v < part.vertices.size(); ++v) {
      const Vec3& p = part.vertices[v];
      const std::array<float, 3> key = asFloat(p);
      auto [it, inserted] = vertexAt.emplace(positionKey(key), static_cast<int32_t>(mesh.vertices.size()));
      if (inserted) mesh.vertices.push_back(p);
      merged[v] = it->second;
    }
    for (size_t t = 0; t < part.triangles.size(); ++t) {
      const auto& [a, b, c] = part.triangles[t];
      mesh.triangles.push_back({merged[static_cast<size_t>(a)], merged[static_cast<size_t>(b)],
                                merged[static_cast<size_t>(c)]});
      mesh.triangleLabels.push_back(part.triangleLabels[t]);
    }
  }
  return mesh;
}

}  // namespace grainmesh
