#pragma once
// Deterministic synthetic label volumes: the paper's test cases (Fig. 3/4/7/8)
// and Voronoi polycrystals like its tantalum sample (Section 6). Volumes are
// generated slab by slab and streamed into writers, so large sizes need little
// memory. The same options give bit-identical volumes for any TBB thread count.
//
// Shapes (voxel (x, y, z) has its centre at integer grid coordinates; sizes
// below are the defaults):
//  - sphere (Fig. 7), 32^3: label 1 inside a ball of radius 0.309*n (9.9
//    voxels at 32^3) centred in the volume, label 0 around it. The radius is
//    calibrated so the ball's midpoint surface from five-tetrahedra marching
//    tetrahedra has 8,924 triangles (paper: 8,912).
//  - sphere-boxes (Fig. 8 and the topology of Fig. 3), 64^3: two boxes fill the
//    volume, label 0 for x < nx/2 and label 1 for x >= nx/2; a ball (label 2) of
//    radius min(nx, ny, nz)/4 is centred on the top face (z = nz - 1/2) on the
//    split plane (x = nx/2 - 1/2, y = (ny - 1)/2), so half of it lies inside
//    the volume. With the void (-1) outside, the boundary surface has six facets
//    (0|1: the split plane outside the ball; 0|2 and 1|2: the two quarter
//    spheres; 0|void, 1|void: the outer faces of each box; 2|void: the disk on
//    the top face), four boundary edges (0|1|2: the semicircle on the split
//    plane; 0|1|void: the split plane's outline on the border; 0|2|void and
//    1|2|void: the two half circles on the top face) and two boundary vertices
//    (where the split plane, the ball and the top face meet).
//  - spiral (Fig. 4), 128^3: five regions, label = floor(5 * frac(phase)) with
//    phase = (theta - k*r) / (2*pi) + 2*z/nz about the slice centre; each arm
//    is about min(nx, ny)/10 voxels wide and the pattern turns twice over the
//    stack. A boundary moves by about r*dtheta per slice near the centre and
//    by dtheta/k (1 voxel per slice at 128^3) on the outer arms.
//  - voronoi: `grains` seeds uniformly distributed by a counter-based hash of
//    the seed; each voxel takes the index of its nearest seed (ties: lower
//    index). Distances are physical (scaled by the spacing) so grains are
//    equiaxed in world space even with thick slices.
//
// The optional optical volume (bright interiors, dark boundaries) is
// 1 - exp(-d^2 / (2 w^2)) plus Gaussian noise of sigma `opticalNoise`, clamped
// to [0, 1]; d is the distance to the nearest boundary between two regions
// (the volume border with the void is not a boundary in the image), w is
// `boundaryWidth`. The analytic shapes live on the voxel grid (spacing is only
// metadata), so their d is in voxels; for voronoi d is the exact distance to
// the nearest bisector plane of the voxel's cell, in units of the smallest
// spacing. Noise is a hash of (seed, voxel index), so it is independent of the
// thread count. Grey values are quantised to steps of 1/65536 (16-bit camera
// levels), which also lets the writers compress them.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "grainmesh/io/volume_io.hpp"
#include "grainmesh/util/progress.hpp"
#include "grainmesh/volume/volume_header.hpp"

namespace grainmesh {

enum class SynthShape { kSphere, kSphereBoxes, kSpiral, kVoronoi };

// "sphere", "sphere-boxes", "spiral", "voronoi"; throws ConfigError naming the choices.
SynthShape parseSynthShape(std::string_view name);
std::string_view synthShapeName(SynthShape shape);
// 32^3, 64^3, 128^3 and (voronoi) 128x128x64.
Dims synthDefaultDims(SynthShape shape);

struct SynthOptions {
  SynthShape shape = SynthShape::kVoronoi;
  Dims dims{};             // all zero: the shape's default size
  int64_t grains = 100;    // voronoi seeds; at least 1, at most the voxel count
  uint64_t seed = 1;       // voronoi seeds and optical noise
  std::array<double, 3> spacing{1.0, 1.0, 1.0};  // x, y, z
  bool optical = true;     // also write the grey-value guide
  double opticalNoise = 0.1;   // Gaussian sigma added to the optical values
  double boundaryWidth = 1.0;  // dark band half-width (Gaussian sigma)
  int keepEvery = 0;  // sparse output keeps slices 0, K, 2K, ... and nz-1; 0 = none
};

// Header of the ground truth (every slice known); validates `options`
// (ConfigError on bad values). Open the writers with these before synthesize().
VolumeHeader synthHeader(const SynthOptions& options);
// Header of the sparse input: knownSlices = sparseKnownSlices(nz, keepEvery).
VolumeHeader synthSparseHeader(const SynthOptions& options);
// 0, K, 2K, ... plus nz-1, so the known slices bracket the stack.
std::vector<int32_t> sparseKnownSlices(int64_t nz, int keepEvery);
// OUT.h5 -> OUT.sparse.h5, OUT.vdb -> OUT.sparse.vdb (same folder).
std::filesystem::path synthSparsePath(const std::filesystem::path& truthPath);

// Voronoi seed positions in voxel grid coordinates (x, y, z), in label order.
std::vector<std::array<double, 3>> voronoiSeeds(const SynthOptions& options);

struct SynthResult {
  VolumeHeader header;        // ground truth
  VolumeHeader sparseHeader;  // empty knownSlices when no sparse output was written
  int64_t regions = 0;        // distinct labels that own at least one voxel
  int64_t voxels = 0;
  double seconds = 0.0;
};

// Generates the volume and streams every slice (labels and, if enabled,
// optical) into `truth` and, when given, `sparse` (requires keepEvery > 0;
// unknown slices are written as -2, optical on every slice). The writers must
// have been opened with synthHeader / synthSparseHeader; they are not committed.
SynthResult synthesize(const SynthOptions& options, VolumeWriter& truth, VolumeWriter* sparse,
                       ProgressSink& progress = nullProgress());

}  // namespace grainmesh
