#include "grainmesh/extract/facet_table.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "grainmesh/errors.hpp"
#include "test_support.hpp"

namespace grainmesh {
namespace {

TEST(FacetTable, DefaultPathSitsBesideTheMesh) {
  EXPECT_EQ(defaultFacetTablePath("out/mesh.ply"), std::filesystem::path("out/mesh.facets.csv"));
  EXPECT_EQ(defaultFacetTablePath("mesh"), std::filesystem::path("mesh.facets.csv"));
}

TEST(FacetTable, OneRowPerFacet) {
  testing::ScratchDir dir;
  MeshTopology topology;
  Facet a;
  a.label0 = -1;
  a.label1 = 3;
  a.triangleCount = 12;
  a.boundsMin = {-0.5, 0, 1.25};
  a.boundsMax = {2, 3.5, 4};
  topology.facets = {a, a};
  topology.facets[1].label0 = 2;
  writeFacetTable(dir / "f.csv", topology);
  std::ifstream in(dir / "f.csv");
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(),
            "facet,label0,label1,triangles,min_x,min_y,min_z,max_x,max_y,max_z\n"
            "0,-1,3,12,-0.5,0,1.25,2,3.5,4\n"
            "1,2,3,12,-0.5,0,1.25,2,3.5,4\n");
  EXPECT_THROW(writeFacetTable(dir / "missing" / "f.csv", topology), ResourceError);
}

}  // namespace
}  // namespace grainmesh
