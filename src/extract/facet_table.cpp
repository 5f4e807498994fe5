#include "grainmesh/extract/facet_table.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "grainmesh/errors.hpp"
#include "grainmesh/util/atomic_file.hpp"

namespace grainmesh {

std::filesystem::path defaultFacetTablePath(const std::filesystem::path& meshPath) {
  std::filesystem::path path = meshPath;
  path.replace_extension(".facets.csv");
  return path;
}

void writeFacetTable(const std::filesystem::path& path, const MeshTopology& topology) {
  AtomicOutputPath output(path);
  std::FILE* file = std::fopen(output.temporaryPath().c_str(), "w");
  if (!file) throw ResourceError("cannot open " + path.string() + " for writing: " + std::strerror(errno));
  std::string text = "facet,label0,label1,triangles,min_x,min_y,min_z,max_x,max_y,max_z\n";
  bool failed = false;
  for (size_t f = 0; f < topology.facets.size(); ++f) {
    const Facet& facet = topology.facets[f];
    fmt::format_to(std::back_inserter(text), "{},{},{},{},{},{},{},{},{},{}\n", f, facet.label0, facet.label1,
                   facet.triangleCount, facet.boundsMin[0], facet.boundsMin[1], facet.boundsMin[2], facet.boundsMax[0],
                   facet.boundsMax[1], facet.boundsMax[2]);
    if (text.size() > (1 << 20)) {
      failed = failed || std::fwrite(text.data(), 1, text.size(), file) != text.size();
      text.clear();
    }
  }
  failed = failed || std::fwrite(text.data(), 1, text.size(), file) != text.size();
  failed = (std::fclose(file) != 0) || failed;
  if (failed) throw ResourceError("cannot write " + path.string() + ": " + std::strerror(errno));
  output.commit();
}

}  // namespace grainmesh
