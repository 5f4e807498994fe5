#include "grainmesh/interpolate/preview.hpp"

#include <fmt/format.h>
#include <png.h>

#include <algorithm>
#include <cstdio>
#include <vector>

#include "grainmesh/errors.hpp"
#include "grainmesh/util/atomic_file.hpp"
#include "interpolate/random.hpp"

namespace grainmesh {
namespace {

constexpr int kSeparator = 4;  // white pixels between panels

struct Panel {
  std::vector<int32_t> labels;  // or empty for a grey panel
  std::vector<float> grey;
};

void writePng(const std::filesystem::path& path, int64_t width, int64_t height, const std::vector<uint8_t>& rgb) {
  AtomicOutputPath output(path);
  FILE* file = std::fopen(output.temporaryPath().c_str(), "wb");
  if (!file) throw ResourceError(fmt::format("{}: cannot create the preview file", path.string()));
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(file);
    throw ResourceError(fmt::format("{}: cannot write the preview PNG (disk full?)", path.string()));
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int64_t y = 0; y < height; ++y) {
    png_write_row(png, const_cast<png_bytep>(rgb.data() + y * width * 3));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(file) != 0) throw ResourceError(fmt::format("{}: cannot finish the preview PNG", path.string()));
  output.commit();
}

}  // namespace

std::array<uint8_t, 3> labelColour(int32_t label) {
  if (label == kVoidLabel) return {0, 0, 0};
  if (label == kUnknownLabel) return {128, 128, 128};
  const uint64_t h = mix64(static_cast<uint64_t>(static_cast<uint32_t>(label)) + 0x51ed2701ULL);
  // Keep colours away from black and white so void and separators stand out.
  return {static_cast<uint8_t>(40 + (h & 0xff) * 180 / 255), static_cast<uint8_t>(40 + ((h >> 8) & 0xff) * 180 / 255),
          static_cast<uint8_t>(40 + ((h >> 16) & 0xff) * 180 / 255)};
}

void writeInterpolationPreview(const std::filesystem::path& path, VolumeReader& sparse, VolumeReader& result,
                               VolumeReader* truth, int64_t z, const PreviewOptions& options) {
  const VolumeHeader& header = sparse.header();
  const int64_t nx = header.dims.nx, ny = header.dims.ny, n = header.dims.sliceVoxels();
  if (z < 0 || z >= header.dims.nz) {
    throw ConfigError(fmt::format("preview slice {} is outside the volume (0..{})", z, header.dims.nz - 1));
  }
  const auto& known = header.knownSlices;
  auto above = std::upper_bound(known.begin(), known.end(), static_cast<int32_t>(z));
  const int64_t lowerZ = above == known.begin() ? known.front() : *(above - 1);
  const int64_t upperZ = header.isKnown(z) ? z : (above == known.end() ? known.back() : *above);
  const int64_t nearestZ = (z - lowerZ <= upperZ - z || lowerZ > z) ? lowerZ : upperZ;

  std::vector<Panel> panels;
  auto labelsOf = [&](VolumeReader& reader, int64_t slice) {
    Panel panel;
    panel.labels.resize(n);
    reader.readLabels(slice, panel.labels);
    return panel;
  };
  panels.push_back(labelsOf(sparse, lowerZ));
  panels.push_back(labelsOf(sparse, nearestZ));
  panels.push_back(labelsOf(result, z));
  panels.push_back(labelsOf(sparse, upperZ));
  if (truth) panels.push_back(labelsOf(*truth, z));
  if (header.hasOptical) {
    Panel grey;
    grey.grey.resize(n);
    sparse.readOptical(z, grey.grey);
    panels.push_back(std::move(grey));
  }

  const int scale = options.scale > 0 ? options.scale : static_cast<int>(std::clamp<int64_t>((256 + nx - 1) / nx, 1, 8));
  const int64_t panelWidth = nx * scale, height = ny * scale;
  const int64_t count = static_cast<int64_t>(panels.size());
  const int64_t width = count * panelWidth + (count - 1) * kSeparator;
  std::vector<uint8_t> rgb(static_cast<size_t>(width * height * 3), 255);
  for (int64_t p = 0; p < count; ++p) {
    const Panel& panel = panels[p];
    const int64_t left = p * (panelWidth + kSeparator);
    for (int64_t y = 0; y < height; ++y) {
      for (int64_t x = 0; x < panelWidth; ++x) {
        const int64_t voxel = (y / scale) * nx + x / scale;
        std::array<uint8_t, 3> colour;
        if (!panel.labels.empty()) {
          colour = labelColour(panel.labels[voxel]);
        } else {
          const auto g = static_cast<uint8_t>(std::clamp(panel.grey[voxel], 0.0f, 1.0f) * 255.0f + 0.5f);
          colour = {g, g, g};
        }
        std::copy(colour.begin(), colour.end(), rgb.begin() + (y * width + left + x) * 3);
      }
    }
  }
  writePng(path, width, height, rgb);
}

}  // namespace grainmesh
