// The only translation unit that includes OpenVDB (its headers are slow).
#include "grainmesh/volume/label_volume.hpp"

#include <fmt/format.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Prune.h>

#include <fstream>
#include <mutex>
#include <sstream>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "io/validate.hpp"

namespace grainmesh {
namespace {

void initializeVdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

openvdb::math::Transform::Ptr makeTransform(const VolumeHeader& header) {
  const openvdb::Vec3d scale(header.spacing[0], header.spacing[1], header.spacing[2]);
  const openvdb::Vec3d translation(header.origin[0], header.origin[1], header.origin[2]);
  auto map = std::make_shared<openvdb::math::ScaleTranslateMap>(scale, translation);
  return std::make_shared<openvdb::math::Transform>(map);
}

std::string joinSlices(const std::vector<int32_t>& slices) {
  std::string text;
  for (size_t i = 0; i < slices.size(); ++i) text += (i ? "," : "") + std::to_string(slices[i]);
  return text;
}

}  // namespace

struct LabelVolume::Impl {
  VolumeHeader header;
  openvdb::Int32Grid::Ptr labels;
  openvdb::FloatGrid::Ptr optical;
};

LabelVolume::LabelVolume(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

LabelVolume::LabelVolume(const VolumeHeader& header) : impl_(std::make_unique<Impl>()) {
  initializeVdb();
  detail::validateGeometry("label volume", header);
  impl_->header = header;
  // Background is void: everything outside the volume is region -1.
  impl_->labels = openvdb::Int32Grid::create(kVoidLabel);
  impl_->labels->setName("labels");
  impl_->labels->setTransform(makeTransform(header));
  const openvdb::CoordBBox box(openvdb::Coord(0, 0, 0),
                               openvdb::Coord(static_cast<int>(header.dims.nx - 1),
                                              static_cast<int>(header.dims.ny - 1),
                                              static_cast<int>(header.dims.nz - 1)));
  impl_->labels->tree().fill(box, kUnknownLabel, true);
  if (header.hasOptical) {
    impl_->optical = openvdb::FloatGrid::create(0.0f);
    impl_->optical->setName("optical");
    impl_->optical->setTransform(makeTransform(header));
  }
}

LabelVolume::~LabelVolume() = default;
LabelVolume::LabelVolume(LabelVolume&&) noexcept = default;
LabelVolume& LabelVolume::operator=(LabelVolume&&) noexcept = default;

const VolumeHeader& LabelVolume::header() const { return impl_->header; }

void LabelVolume::setLabelSlice(int64_t z, std::span<const int32_t> labels) {
  const Dims& dims = impl_->header.dims;
  if (z < 0 || z >= dims.nz || static_cast<int64_t>(labels.size()) != dims.sliceVoxels()) {
    throw Error(fmt::format("label volume: bad slice {} of {} values", z, labels.size()));
  }
  auto accessor = impl_->labels->getAccessor();
  openvdb::Coord ijk(0, 0, static_cast<int>(z));
  size_t i = 0;
  for (int64_t y = 0; y < dims.ny; ++y) {
    ijk.y() = static_cast<int>(y);
    for (int64_t x = 0; x < dims.nx; ++x, ++i) {
      ijk.x() = static_cast<int>(x);
      accessor.setValueOn(ijk, labels[i]);
    }
  }
}

void LabelVolume::labelSlice(int64_t z, std::span<int32_t> labels) const {
  const Dims& dims = impl_->header.dims;
  copyLabels(VoxelBox{0, 0, z, dims.nx, dims.ny, z + 1}, labels);
}

void LabelVolume::setOpticalSlice(int64_t z, std::span<const float> grey) {
  const Dims& dims = impl_->header.dims;
  if (!impl_->optical) throw Error("label volume: no optical grid");
  if (z < 0 || z >= dims.nz || static_cast<int64_t>(grey.size()) != dims.sliceVoxels()) {
    throw Error(fmt::format("label volume: bad optical slice {}", z));
  }
  auto accessor = impl_->optical->getAccessor();
  size_t i = 0;
  for (int64_t y = 0; y < dims.ny; ++y)
    for (int64_t x = 0; x < dims.nx; ++x, ++i)
      accessor.setValueOn(openvdb::Coord(static_cast<int>(x), static_cast<int>(y), static_cast<int>(z)), grey[i]);
}

void LabelVolume::opticalSlice(int64_t z, std::span<float> grey) const {
  const Dims& dims = impl_->header.dims;
  if (!impl_->optical) throw Error("label volume: no optical grid");
  auto accessor = impl_->optical->getConstAccessor();
  size_t i = 0;
  for (int64_t y = 0; y < dims.ny; ++y)
    for (int64_t x = 0; x < dims.nx; ++x, ++i)
      grey[i] = accessor.getValue(openvdb::Coord(static_cast<int>(x), static_cast<int>(y), static_cast<int>(z)));
}

int32_t LabelVolume::label(int64_t x, int64_t y, int64_t z) const {
  const Dims& dims = impl_->header.dims;
  if (x < 0 || y < 0 || z < 0 || x >= dims.nx || y >= dims.ny || z >= dims.nz) return kVoidLabel;
  return impl_->labels->tree().getValue(
      openvdb::Coord(static_cast<int>(x), static_cast<int>(y), static_cast<int>(z)));
}

void LabelVolume::copyLabels(const VoxelBox& box, std::span<int32_t> out) const {
  if (static_cast<int64_t>(out.size()) != box.voxels()) throw Error("label volume: copy buffer has wrong size");
  const Dims& dims = impl_->header.dims;
  auto accessor = impl_->labels->getConstAccessor();
  size_t i = 0;
  for (int64_t z = box.z0; z < box.z1; ++z)
    for (int64_t y = box.y0; y < box.y1; ++y)
      for (int64_t x = box.x0; x < box.x1; ++x, ++i) {
        const bool inside = x >= 0 && y >= 0 && z >= 0 && x < dims.nx && y < dims.ny && z < dims.nz;
        out[i] = inside ? accessor.getValue(openvdb::Coord(static_cast<int>(x), static_cast<int>(y),
                                                           static_cast<int>(z)))
                        : kVoidLabel;
      }
}

void LabelVolume::prune() {
  openvdb::tools::prune(impl_->labels->tree());
  if (impl_->optical) openvdb::tools::prune(impl_->optical->tree());
}

LabelVolumeStats LabelVolume::stats() const {
  LabelVolumeStats stats;
  stats.leafNodes = static_cast<int64_t>(impl_->labels->tree().leafCount());
  stats.tiles = static_cast<int64_t>(impl_->labels->tree().activeTileCount());
  stats.memoryBytes = static_cast<int64_t>(impl_->labels->memUsage());
  if (impl_->optical) stats.memoryBytes += static_cast<int64_t>(impl_->optical->memUsage());
  return stats;
}

LabelVolume LabelVolume::fromReader(VolumeReader& reader) {
  const VolumeHeader& header = reader.header();
  LabelVolume volume(header);
  std::vector<int32_t> labels(header.dims.sliceVoxels());
  std::vector<float> grey(header.hasOptical ? header.dims.sliceVoxels() : 0);
  for (int64_t z = 0; z < header.dims.nz; ++z) {
    reader.readLabels(z, labels);
    volume.setLabelSlice(z, labels);
    if (header.hasOptical) {
      reader.readOptical(z, grey);
      volume.setOpticalSlice(z, grey);
    }
    // Pruning as we go keeps memory near the sparse size while loading.
    if ((z + 1) % 8 == 0) volume.prune();
  }
  volume.prune();
  return volume;
}

void LabelVolume::writeTo(VolumeWriter& writer) const {
  const VolumeHeader& header = impl_->header;
  std::vector<int32_t> labels(header.dims.sliceVoxels());
  std::vector<float> grey(header.hasOptical ? header.dims.sliceVoxels() : 0);
  for (int64_t z = 0; z < header.dims.nz; ++z) {
    labelSlice(z, labels);
    writer.writeLabels(z, labels);
    if (header.hasOptical) {
      opticalSlice(z, grey);
      writer.writeOptical(z, grey);
    }
  }
}

void LabelVolume::saveVdb(const std::filesystem::path& path) const {
  initializeVdb();
  AtomicOutputPath output(path);
  const VolumeHeader& header = impl_->header;
  openvdb::GridPtrVec grids;
  auto labels = impl_->labels->deepCopy();
  labels->insertMeta("grainmesh_dims", openvdb::Vec3IMetadata(openvdb::Vec3i(
                                           static_cast<int>(header.dims.nx), static_cast<int>(header.dims.ny),
                                           static_cast<int>(header.dims.nz))));
  labels->insertMeta("grainmesh_known_slices", openvdb::StringMetadata(joinSlices(header.knownSlices)));
  labels->insertMeta("grainmesh_format_version", openvdb::Int32Metadata(1));
  // Exact copies: the transform's voxelSize() is recomputed and may round.
  labels->insertMeta("grainmesh_spacing", openvdb::Vec3DMetadata(openvdb::Vec3d(
                                              header.spacing[0], header.spacing[1], header.spacing[2])));
  labels->insertMeta("grainmesh_origin", openvdb::Vec3DMetadata(openvdb::Vec3d(
                                             header.origin[0], header.origin[1], header.origin[2])));
  grids.push_back(labels);
  if (impl_->optical) grids.push_back(impl_->optical);
  {
    std::ofstream stream(output.temporaryPath(), std::ios::binary | std::ios::trunc);
    if (!stream) throw ResourceError(path.string() + ": cannot create the file");
    try {
      openvdb::io::Stream vdbStream(stream);
      vdbStream.setCompression(openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
      vdbStream.write(grids);
    } catch (const openvdb::Exception& error) {
      throw ResourceError(path.string() + ": cannot write the VDB file: " + error.what());
    }
    stream.flush();
    if (!stream) throw ResourceError(path.string() + ": cannot write the VDB file (disk full?)");
    stream.close();
    if (stream.fail()) throw ResourceError(path.string() + ": cannot finish the VDB file (disk full?)");
  }
  output.commit();
}

LabelVolume LabelVolume::loadVdb(const std::filesystem::path& path) {
  initializeVdb();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw InputError(path.string() + ": no such file");
  std::ifstream stream(path, std::ios::binary);
  if (!stream) throw InputError(path.string() + ": cannot open the file");
  openvdb::GridPtrVecPtr grids;
  try {
    openvdb::io::Stream vdbStream(stream);
    grids = vdbStream.getGrids();
  } catch (const std::exception& error) {
    throw InputError(path.string() + ": not a readable VDB file (truncated or damaged?): " + error.what());
  }
  auto impl = std::make_unique<Impl>();
  for (const auto& grid : *grids) {
    if (grid->getName() == "labels") impl->labels = openvdb::gridPtrCast<openvdb::Int32Grid>(grid);
    if (grid->getName() == "optical") impl->optical = openvdb::gridPtrCast<openvdb::FloatGrid>(grid);
  }
  if (!impl->labels) throw InputError(path.string() + ": no Int32 grid named 'labels'");
  auto dims = impl->labels->getMetadata<openvdb::Vec3IMetadata>("grainmesh_dims");
  if (!dims) throw InputError(path.string() + ": grid 'labels' lacks grainmesh_dims metadata");
  VolumeHeader& header = impl->header;
  header.dims = Dims{dims->value().x(), dims->value().y(), dims->value().z()};
  const auto& transform = impl->labels->transform();
  const openvdb::Vec3d voxelSize = transform.voxelSize();
  const openvdb::Vec3d origin = transform.indexToWorld(openvdb::Vec3d(0, 0, 0));
  header.spacing = {voxelSize.x(), voxelSize.y(), voxelSize.z()};
  header.origin = {origin.x(), origin.y(), origin.z()};
  if (auto spacing = impl->labels->getMetadata<openvdb::Vec3DMetadata>("grainmesh_spacing")) {
    header.spacing = {spacing->value().x(), spacing->value().y(), spacing->value().z()};
  }
  if (auto exactOrigin = impl->labels->getMetadata<openvdb::Vec3DMetadata>("grainmesh_origin")) {
    header.origin = {exactOrigin->value().x(), exactOrigin->value().y(), exactOrigin->value().z()};
  }
  if (auto known = impl->labels->getMetadata<openvdb::StringMetadata>("grainmesh_known_slices")) {
    std::stringstream text(known->value());
    std::string item;
    while (std::getline(text, item, ',')) {
      try {
        header.knownSlices.push_back(std::stoi(item));
      } catch (const std::exception&) {
        throw InputError(path.string() + ": bad known-slice entry '" + item + "'");
      }
    }
  }
  detail::validateGeometry(path.string(), header);
  detail::normalizeKnownSlices(path.string(), header.dims.nz, header.knownSlices);
  header.hasOptical = static_cast<bool>(impl->optical);
  return LabelVolume(std::move(impl));
}

}  // namespace grainmesh
