#include "grainmesh/io/ply_mesh.hpp"

#include <fmt/format.h>

#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "grainmesh/errors.hpp"
#include "io/validate.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh {
namespace {

// ---------------------------------------------------------------- writing

void checkWritable(const SurfaceMesh& mesh) { detail::checkMeshWritable(mesh, "cannot write PLY"); }

// Writes `temporary`; errors name `path`, the file the user asked for.
class FileSink {
 public:
  FileSink(const std::filesystem::path& temporary, const std::filesystem::path& path)
      : path_(path), file_(std::fopen(temporary.c_str(), "wb")) {
    if (!file_) throw ResourceError("cannot open " + path.string() + " for writing: " + std::strerror(errno));
    buffer_.resize(kChunk);
  }
  ~FileSink() {
    if (file_) std::fclose(file_);
  }
  void append(const void* data, size_t size) {
    if (used_ + size > buffer_.size()) flush();
    if (size > buffer_.size()) {
      write(data, size);
      return;
    }
    std::memcpy(buffer_.data() + used_, data, size);
    used_ += size;
  }
  void append(std::string_view text) { append(text.data(), text.size()); }
  void close() {
    flush();
    std::FILE* file = file_;
    file_ = nullptr;
    if (std::fclose(file) != 0) throw ResourceError("cannot finish writing " + path_.string() + ": " + std::strerror(errno));
  }

 private:
  static constexpr size_t kChunk = 1 << 20;
  void flush() {
    write(buffer_.data(), used_);
    used_ = 0;
  }
  void write(const void* data, size_t size) {
    if (size > 0 && std::fwrite(data, 1, size, file_) != size) {
      throw ResourceError("cannot write " + path_.string() + ": " + std::strerror(errno));
    }
  }
  std::filesystem::path path_;
  std::FILE* file_;
  std::vector<char> buffer_;
  size_t used_ = 0;
};

template <class T>
void appendNumber(FileSink& sink, T value) {
  std::array<char, 40> text{};
  auto [end, ec] = std::to_chars(text.data(), text.data() + text.size(), value);
  sink.append(text.data(), static_cast<size_t>(end - text.data()));
}

// ---------------------------------------------------------------- reading

enum class ScalarType { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kFloat32, kFloat64 };

std::optional<ScalarType> parseScalarType(std::string_view name) {
  if (name == "char" || name == "int8") return ScalarType::kInt8;
  if (name == "uchar" || name == "uint8") return ScalarType::kUInt8;
  if (name == "short" || name == "int16") return ScalarType::kInt16;
  if (name == "ushort" || name == "uint16") return ScalarType::kUInt16;
  if (name == "int" || name == "int32") return ScalarType::kInt32;
  if (name == "uint" || name == "uint32") return ScalarType::kUInt32;
  if (name == "float" || name == "float32") return ScalarType::kFloat32;
  if (name == "double" || name == "float64") return ScalarType::kFloat64;
  return std::nullopt;
}

size_t scalarSize(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
    case ScalarType::kUInt8: return 1;
    case ScalarType::kInt16:
    case ScalarType::kUInt16: return 2;
    case ScalarType::kInt32:
    case ScalarType::kUInt32:
    case ScalarType::kFloat32: return 4;
    case ScalarType::kFloat64: return 8;
  }
  return 0;
}

bool isFloatType(ScalarType type) { return type == ScalarType::kFloat32 || type == ScalarType::kFloat64; }

struct PlyProperty {
  std::string name;
  bool isList = false;
  ScalarType countType = ScalarType::kUInt8;  // lists only
  ScalarType valueType = ScalarType::kInt32;
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
  int findProperty(std::string_view name) const {
    for (size_t i = 0; i < properties.size(); ++i)
      if (properties[i].name == name) return static_cast<int>(i);
    return -1;
  }
};

struct PlyHeader {
  PlyEncoding encoding = PlyEncoding::kAscii;
  std::vector<PlyElement> elements;
  size_t bodyOffset = 0;
};

std::vector<std::string_view> splitWords(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
    if (j > i) words.push_back(line.substr(i, j - i));
    i = j;
  }
  return words;
}

class PlyParser {
 public:
  PlyParser(std::filesystem::path path, std::string data) : path_(std::move(path)), data_(std::move(data)) {}

  SurfaceMesh parse() {
    parseHeader();
    const PlyElement* vertexElement = nullptr;
    const PlyElement* faceElement = nullptr;
    for (const auto& element : header_.elements) {
      if (element.name == "vertex") vertexElement = &element;
      if (element.name == "face") faceElement = &element;
    }
    if (!vertexElement) fail("header has no 'element vertex'");
    if (!faceElement) fail("header has no 'element face'");
    if (vertexElement->count > std::numeric_limits<int32_t>::max()) {
      fail(fmt::format("{} vertices exceed the int index range", vertexElement->count));
    }
    for (const char* name : {"x", "y", "z"}) {
      const int p = vertexElement->findProperty(name);
      if (p < 0 || vertexElement->properties[p].isList) {
        fail(fmt::format("vertex element needs a scalar property '{}' (float or double)", name));
      }
    }
    int indexProperty = faceElement->findProperty("vertex_indices");
    if (indexProperty < 0) indexProperty = faceElement->findProperty("vertex_index");
    if (indexProperty < 0 || !faceElement->properties[indexProperty].isList ||
        isFloatType(faceElement->properties[indexProperty].valueType) ||
        isFloatType(faceElement->properties[indexProperty].countType)) {
      fail("face element needs 'property list uchar int vertex_indices'");
    }
    for (const char* name : {"label0", "label1"}) {
      const int p = faceElement->findProperty(name);
      if (p < 0 || faceElement->properties[p].isList || isFloatType(faceElement->properties[p].valueType)) {
        fail(fmt::format("face element needs an integer property '{}' (int)", name));
      }
    }

    checkDeclaredSize();

    SurfaceMesh mesh;
    cursor_ = header_.bodyOffset;
    for (const auto& element : header_.elements) {
      if (&element == vertexElement) {
        readVertices(element, mesh);
      } else if (&element == faceElement) {
        readFaces(element, indexProperty, vertexElement->count, mesh);
      } else {
        skipElement(element);
      }
    }
    if (header_.encoding == PlyEncoding::kBinaryLittleEndian && cursor_ != data_.size()) {
      fail(fmt::format("{} bytes after the last {} element; expected the file to end there",
                       data_.size() - cursor_, header_.elements.empty() ? "" : header_.elements.back().name));
    }
    return mesh;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw InputError(fmt::format("PLY file {}: {}", path_.string(), what));
  }

  void parseHeader() {
    size_t position = 0;
    int lineNumber = 0;
    auto nextLine = [&]() -> std::optional<std::string_view> {
      if (position >= data_.size()) return std::nullopt;
      const size_t end = data_.find('\n', position);
      if (end == std::string::npos) return std::nullopt;  // the header always ends in a newline
      std::string_view line(data_.data() + position, end - position);
      position = end + 1;
      ++lineNumber;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      return line;
    };
    auto magic = nextLine();
    if (!magic || *magic != "ply") fail("not a PLY file (expected 'ply' on the first line)");
    bool sawFormat = false;
    for (;;) {
      auto line = nextLine();
      if (!line) fail("header ends without 'end_header'");
      const auto words = splitWords(*line);
      if (words.empty()) continue;
      const std::string_view keyword = words[0];
      if (keyword == "end_header") break;
      if (keyword == "comment" || keyword == "obj_info") continue;
      if (keyword == "format") {
        if (words.size() != 3 || words[2] != "1.0") {
          fail(fmt::format("header line {}: expected 'format ascii|binary_little_endian 1.0'", lineNumber));
        }
        if (words[1] == "ascii") {
          header_.encoding = PlyEncoding::kAscii;
        } else if (words[1] == "binary_little_endian") {
          header_.encoding = PlyEncoding::kBinaryLittleEndian;
        } else {
          fail(fmt::format("header line {}: format '{}' not supported, expected ascii or binary_little_endian",
                           lineNumber, words[1]));
        }
        sawFormat = true;
      } else if (keyword == "element") {
        int64_t count = -1;
        if (words.size() == 3) {
          auto [ptr, ec] = std::from_chars(words[2].data(), words[2].data() + words[2].size(), count);
          if (ec != std::errc() || ptr != words[2].data() + words[2].size()) count = -1;
        }
        if (count < 0) fail(fmt::format("header line {}: expected 'element NAME COUNT'", lineNumber));
        header_.elements.push_back(PlyElement{std::string(words[1]), count, {}});
      } else if (keyword == "property") {
        if (header_.elements.empty()) fail(fmt::format("header line {}: property before any element", lineNumber));
        PlyProperty property;
        if (words.size() == 5 && words[1] == "list") {
          auto countType = parseScalarType(words[2]);
          auto valueType = parseScalarType(words[3]);
          if (!countType || !valueType) fail(fmt::format("header line {}: unknown property type", lineNumber));
          property.isList = true;
          property.countType = *countType;
          property.valueType = *valueType;
          property.name = std::string(words[4]);
        } else if (words.size() == 3) {
          auto valueType = parseScalarType(words[1]);
          if (!valueType) fail(fmt::format("header line {}: unknown property type '{}'", lineNumber, words[1]));
          property.valueType = *valueType;
          property.name = std::string(words[2]);
        } else {
          fail(fmt::format("header line {}: expected 'property TYPE NAME' or 'property list TYPE TYPE NAME'",
                           lineNumber));
        }
        header_.elements.back().properties.push_back(std::move(property));
      } else {
        fail(fmt::format("header line {}: unexpected keyword '{}'", lineNumber, keyword));
      }
    }
    if (!sawFormat) fail("header has no 'format' line");
    header_.bodyOffset = position;
  }

  // The fewest bytes one element can take: binary, every scalar and list
  // count; ASCII, one character and a separator per property.
  size_t minimumElementBytes(const PlyElement& element) const {
    size_t bytes = 0;
    for (const auto& property : element.properties) {
      if (header_.encoding == PlyEncoding::kAscii) {
        bytes += 2;
      } else {
        bytes += scalarSize(property.isList ? property.countType : property.valueType);
      }
    }
    return bytes;
  }

  // Counts come from the header: check them against the file before
  // allocating, so a damaged count is an error, not an out-of-memory kill.
  void checkDeclaredSize() const {
    const uint64_t available = data_.size() - header_.bodyOffset;
    // ASCII: the last value needs no separator after it.
    const uint64_t slack = header_.encoding == PlyEncoding::kAscii ? 1 : 0;
    uint64_t needed = 0;
    for (const auto& element : header_.elements) {
      const uint64_t each = minimumElementBytes(element);
      if (each == 0 || element.count == 0) continue;
      const uint64_t count = static_cast<uint64_t>(element.count);
      // needed + count * each > available + slack, without overflow.
      if (needed > available + slack || count > (available + slack - needed) / each) {
        fail(fmt::format("truncated: the header declares {} {} elements, at least {} bytes each{}, but only {} "
                         "bytes follow the header",
                         element.count, element.name, each,
                         needed > 0 ? fmt::format(" after {} bytes of the elements before", needed) : "", available));
      }
      needed += count * each;
    }
  }

  // One value of `type` from the body; `what` describes it for messages.
  double readFloat(ScalarType type, const char* element, int64_t index) {
    if (header_.encoding == PlyEncoding::kAscii) {
      std::string_view token = nextToken(element, index);
      double value = 0;
      auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
      if (ec != std::errc() || ptr != token.data() + token.size()) {
        fail(fmt::format("{} {}: expected a number, found '{}'", element, index, token));
      }
      return value;
    }
    const size_t size = scalarSize(type);
    if (cursor_ + size > data_.size()) truncated(element, index);
    const char* p = data_.data() + cursor_;
    cursor_ += size;
    switch (type) {
      case ScalarType::kFloat32: {
        float v;
        std::memcpy(&v, p, 4);
        return v;
      }
      case ScalarType::kFloat64: {
        double v;
        std::memcpy(&v, p, 8);
        return v;
      }
      default: return static_cast<double>(decodeInteger(type, p));
    }
  }

  int64_t readInteger(ScalarType type, const char* element, int64_t index) {
    if (header_.encoding == PlyEncoding::kAscii) {
      std::string_view token = nextToken(element, index);
      int64_t value = 0;
      auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
      if (ec != std::errc() || ptr != token.data() + token.size()) {
        fail(fmt::format("{} {}: expected an integer, found '{}'", element, index, token));
      }
      return value;
    }
    const size_t size = scalarSize(type);
    if (cursor_ + size > data_.size()) truncated(element, index);
    const char* p = data_.data() + cursor_;
    cursor_ += size;
    if (isFloatType(type)) {
      double v = 0;
      if (type == ScalarType::kFloat32) {
        float f;
        std::memcpy(&f, p, 4);
        v = f;
      } else {
        std::memcpy(&v, p, 8);
      }
      return static_cast<int64_t>(v);
    }
    return decodeInteger(type, p);
  }

  static int64_t decodeInteger(ScalarType type, const char* p) {
    switch (type) {
      case ScalarType::kInt8: return static_cast<int8_t>(*p);
      case ScalarType::kUInt8: return static_cast<uint8_t>(*p);
      case ScalarType::kInt16: {
        int16_t v;
        std::memcpy(&v, p, 2);
        return v;
      }
      case ScalarType::kUInt16: {
        uint16_t v;
        std::memcpy(&v, p, 2);
        return v;
      }
      case ScalarType::kInt32: {
        int32_t v;
        std::memcpy(&v, p, 4);
        return v;
      }
      case ScalarType::kUInt32: {
        uint32_t v;
        std::memcpy(&v, p, 4);
        return v;
      }
      default: return 0;
    }
  }

  std::string_view nextToken(const char* element, int64_t index) {
    while (cursor_ < data_.size() && std::isspace(static_cast<unsigned char>(data_[cursor_]))) ++cursor_;
    if (cursor_ >= data_.size()) truncated(element, index);
    const size_t start = cursor_;
    while (cursor_ < data_.size() && !std::isspace(static_cast<unsigned char>(data_[cursor_]))) ++cursor_;
    return std::string_view(data_.data() + start, cursor_ - start);
  }

  [[noreturn]] void truncated(const char* element, int64_t index) const {
    const PlyElement* described = nullptr;
    for (const auto& e : header_.elements)
      if (e.name == element) described = &e;
    fail(fmt::format("truncated: the header declares {} {} elements but the data ends in {} {}",
                     described ? described->count : 0, element, element, index));
  }

  void readVertices(const PlyElement& element, SurfaceMesh& mesh) {
    const int px = element.findProperty("x"), py = element.findProperty("y"), pz = element.findProperty("z");
    mesh.vertices.resize(static_cast<size_t>(element.count));
    for (int64_t v = 0; v < element.count; ++v) {
      Vec3 point{};
      for (int p = 0; p < static_cast<int>(element.properties.size()); ++p) {
        const PlyProperty& property = element.properties[p];
        if (property.isList) {
          skipList(property, "vertex", v);
          continue;
        }
        const double value = readFloat(property.valueType, "vertex", v);
        if (p == px || p == py || p == pz) {
          if (!std::isfinite(value)) fail(fmt::format("vertex {}: coordinate {} is not finite", v, value));
          point[p == px ? 0 : (p == py ? 1 : 2)] = value;
        }
      }
      mesh.vertices[static_cast<size_t>(v)] = point;
    }
  }

  void readFaces(const PlyElement& element, int indexProperty, int64_t vertexCount, SurfaceMesh& mesh) {
    const int p0 = element.findProperty("label0"), p1 = element.findProperty("label1");
    mesh.triangles.resize(static_cast<size_t>(element.count));
    mesh.triangleLabels.resize(static_cast<size_t>(element.count));
    for (int64_t f = 0; f < element.count; ++f) {
      std::array<int32_t, 3> triangle{};
      std::array<int64_t, 2> labels{};
      for (int p = 0; p < static_cast<int>(element.properties.size()); ++p) {
        const PlyProperty& property = element.properties[p];
        if (p == indexProperty) {
          const int64_t corners = readInteger(property.countType, "face", f);
          if (corners != 3) fail(fmt::format("face {}: has {} vertices, expected a triangle (3)", f, corners));
          for (int c = 0; c < 3; ++c) {
            const int64_t index = readInteger(property.valueType, "face", f);
            if (index < 0 || index >= vertexCount) {
              fail(fmt::format("face {}: vertex index {} outside [0, {})", f, index, vertexCount));
            }
            triangle[c] = static_cast<int32_t>(index);
          }
        } else if (property.isList) {
          skipList(property, "face", f);
        } else if (p == p0 || p == p1) {
          labels[p == p0 ? 0 : 1] = readInteger(property.valueType, "face", f);
        } else {
          readFloat(property.valueType, "face", f);
        }
      }
      if (labels[0] < kVoidLabel || labels[1] > std::numeric_limits<int32_t>::max() || !(labels[0] < labels[1])) {
        fail(fmt::format("face {}: labels ({}, {}), expected -1 <= label0 < label1 (reversed pairs are not flipped)",
                         f, labels[0], labels[1]));
      }
      mesh.triangles[static_cast<size_t>(f)] = triangle;
      mesh.triangleLabels[static_cast<size_t>(f)] = {static_cast<int32_t>(labels[0]), static_cast<int32_t>(labels[1])};
    }
  }

  void skipList(const PlyProperty& property, const char* element, int64_t index) {
    const int64_t count = readInteger(property.countType, element, index);
    if (count < 0) fail(fmt::format("{} {}: negative list length {}", element, index, count));
    for (int64_t i = 0; i < count; ++i) readFloat(property.valueType, element, index);
  }

  void skipElement(const PlyElement& element) {
    for (int64_t i = 0; i < element.count; ++i) {
      for (const auto& property : element.properties) {
        if (property.isList) {
          skipList(property, element.name.c_str(), i);
        } else {
          readFloat(property.valueType, element.name.c_str(), i);
        }
      }
    }
  }

  std::filesystem::path path_;
  std::string data_;
  PlyHeader header_;
  size_t cursor_ = 0;
};

}  // namespace

void writePlyMesh(const std::filesystem::path& path, const SurfaceMesh& mesh, const PlyWriteOptions& options) {
  static_assert(std::endian::native == std::endian::little, "binary PLY output assumes a little-endian host");
  checkWritable(mesh);
  AtomicOutputPath output(path);
  FileSink sink(output.temporaryPath(), path);
  const bool ascii = options.encoding == PlyEncoding::kAscii;
  const bool doubles = options.precision == PlyVertexPrecision::kDouble;
  const char* coordinateType = doubles ? "double" : "float";
  sink.append(fmt::format(
      "ply\nformat {} 1.0\ncomment grainmesh boundary mesh: normal of (v0, v1, v2) points from label0 into label1\n"
      "element vertex {}\nproperty {} x\nproperty {} y\nproperty {} z\n"
      "element face {}\nproperty list uchar int vertex_indices\nproperty int label0\nproperty int label1\n"
      "end_header\n",
      ascii ? "ascii" : "binary_little_endian", mesh.vertices.size(), coordinateType, coordinateType, coordinateType,
      mesh.triangles.size()));
  for (const Vec3& p : mesh.vertices) {
    if (!ascii) {
      if (doubles) {
        sink.append(p.data(), sizeof p);
      } else {
        const std::array<float, 3> q{static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2])};
        sink.append(q.data(), sizeof q);
      }
      continue;
    }
    for (int a = 0; a < 3; ++a) {
      if (a) sink.append(" ");
      if (doubles) {
        appendNumber(sink, p[a]);
      } else {
        appendNumber(sink, static_cast<float>(p[a]));
      }
    }
    sink.append("\n");
  }
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& triangle = mesh.triangles[t];
    const auto& labels = mesh.triangleLabels[t];
    if (ascii) {
      sink.append("3");
      for (int32_t v : triangle) {
        sink.append(" ");
        appendNumber(sink, v);
      }
      for (int32_t label : labels) {
        sink.append(" ");
        appendNumber(sink, label);
      }
      sink.append("\n");
    } else {
      std::array<char, 1 + 5 * 4> record{};
      record[0] = 3;
      std::memcpy(record.data() + 1, triangle.data(), 12);
      std::memcpy(record.data() + 13, labels.data(), 8);
      sink.append(record.data(), record.size());
    }
  }
  sink.close();
  output.commit();
}

SurfaceMesh readPlyMesh(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("PLY file {}: cannot open for reading", path.string()));
  std::string data;
  in.seekg(0, std::ios::end);
  const auto size = in.tellg();
  if (size < 0) throw InputError(fmt::format("PLY file {}: cannot read", path.string()));
  data.resize(static_cast<size_t>(size));
  in.seekg(0);
  in.read(data.data(), size);
  if (!in) throw InputError(fmt::format("PLY file {}: read failed", path.string()));
  return PlyParser(path, std::move(data)).parse();
}

}  // namespace grainmesh
