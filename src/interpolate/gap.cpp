// Gap allocation and the two reference methods: nearest slice and the
// per-label signed-distance (shape-based) interpolation.
#include "grainmesh/interpolate/gap.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace grainmesh {

Gap makeGap(int64_t nx, int64_t ny, int64_t lowerSlice, int64_t upperSlice, GreyValues grey,
            std::array<double, 3> spacing) {
  Gap gap;
  gap.nx = nx;
  gap.ny = ny;
  gap.lowerSlice = lowerSlice;
  gap.upperSlice = upperSlice;
  gap.spacing = spacing;
  gap.labels.assign(static_cast<size_t>(gap.depth() * gap.sliceVoxels()), kUnknownLabel);
  if (grey == GreyValues::kPresent) gap.grey.assign(gap.labels.size(), 0.0f);
  return gap;
}

void solveNearestGap(Gap& gap) {
  const int64_t m = gap.unknownSlices();
  const int64_t n = gap.sliceVoxels();
  for (int64_t z = 1; z <= m; ++z) {
    const int64_t source = z <= m + 1 - z ? 0 : m + 1;  // ties go to the lower slice
    std::copy_n(gap.slice(source), n, gap.slice(z));
  }
}

namespace {

// Distance from (x, y) to the nearest pixel of `label` in `slice`, searching
// square rings outwards; `cap` when there is none within `radius` rings.
double distanceToLabel(const int32_t* slice, int64_t nx, int64_t ny, int64_t x, int64_t y, int32_t label,
                       int64_t radius, double sx, double sy, double cap) {
  double best = cap;
  const double step = std::min(sx, sy);
  for (int64_t r = 1; r <= radius && double(r) * step < best; ++r) {
    auto test = [&](int64_t qx, int64_t qy) {
      if (qx < 0 || qy < 0 || qx >= nx || qy >= ny || slice[qy * nx + qx] != label) return;
      const double dx = double(qx - x) * sx, dy = double(qy - y) * sy;
      best = std::min(best, std::sqrt(dx * dx + dy * dy));
    };
    for (int64_t qx = x - r; qx <= x + r; ++qx) {
      test(qx, y - r);
      test(qx, y + r);
    }
    for (int64_t qy = y - r + 1; qy <= y + r - 1; ++qy) {
      test(x - r, qy);
      test(x + r, qy);
    }
  }
  return best;
}

constexpr double kFar = 1e30;

// Squared Euclidean distance transform along one line (Felzenszwalb and
// Huttenlocher's lower envelope of parabolas), sample spacing `step`.
void distanceTransform1d(const double* f, double* d, int64_t n, double step, std::vector<int64_t>& v,
                         std::vector<double>& z) {
  v.resize(n);
  z.resize(n + 1);
  const double step2 = step * step;
  int64_t k = 0;
  // Skip leading infinite samples: they never form the envelope.
  int64_t first = 0;
  while (first < n && f[first] >= kFar) ++first;
  if (first == n) {
    std::fill(d, d + n, kFar);
    return;
  }
  v[0] = first;
  z[0] = -kFar;
  z[1] = kFar;
  for (int64_t q = first + 1; q < n; ++q) {
    if (f[q] >= kFar) continue;
    double s;
    for (;;) {
      const int64_t p = v[k];
      s = ((f[q] + step2 * double(q) * double(q)) - (f[p] + step2 * double(p) * double(p))) /
          (2.0 * step2 * double(q - p));
      if (s <= z[k] && k > 0) {
        --k;
      } else {
        break;
      }
    }
    if (s <= z[k]) {  // k == 0 and the new parabola dominates everywhere
      v[0] = q;
      z[1] = kFar;
      continue;
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kFar;
  }
  k = 0;
  for (int64_t q = 0; q < n; ++q) {
    while (z[k + 1] < double(q)) ++k;
    const double dq = step * double(q - v[k]);
    d[q] = dq * dq + f[v[k]];
  }
}

// Distances (not squared) from every pixel of a w x h box to the nearest pixel
// where `feature` is set; kFar where there is none.
void distanceTransform2d(const std::vector<uint8_t>& feature, int64_t w, int64_t h, double sx, double sy,
                         std::vector<double>& out) {
  out.assign(static_cast<size_t>(w * h), kFar);
  std::vector<double> line(std::max(w, h)), result(std::max(w, h));
  std::vector<int64_t> v;
  std::vector<double> z;
  for (int64_t y = 0; y < h; ++y) {
    for (int64_t x = 0; x < w; ++x) line[x] = feature[y * w + x] ? 0.0 : kFar;
    distanceTransform1d(line.data(), result.data(), w, sx, v, z);
    for (int64_t x = 0; x < w; ++x) out[y * w + x] = result[x];
  }
  for (int64_t x = 0; x < w; ++x) {
    for (int64_t y = 0; y < h; ++y) line[y] = out[y * w + x];
    distanceTransform1d(line.data(), result.data(), h, sy, v, z);
    for (int64_t y = 0; y < h; ++y) out[y * w + x] = result[y] >= kFar ? kFar : std::sqrt(result[y]);
  }
}

// Signed distance of a mask (negative inside), clamped to [-cap, cap].
void signedDistance(const std::vector<uint8_t>& mask, int64_t w, int64_t h, double sx, double sy, double cap,
                    std::vector<float>& out, std::vector<uint8_t>& scratch, std::vector<double>& inside,
                    std::vector<double>& outside) {
  out.resize(mask.size());
  if (std::find(mask.begin(), mask.end(), uint8_t{1}) == mask.end()) {
    std::fill(out.begin(), out.end(), static_cast<float>(cap));
    return;
  }
  distanceTransform2d(mask, w, h, sx, sy, outside);
  scratch.resize(mask.size());
  for (size_t i = 0; i < mask.size(); ++i) scratch[i] = mask[i] ? 0 : 1;
  distanceTransform2d(scratch, w, h, sx, sy, inside);
  for (size_t i = 0; i < mask.size(); ++i) {
    const double d = mask[i] ? -inside[i] : outside[i];
    out[i] = static_cast<float>(std::clamp(d, -cap, cap));
  }
}

}  // namespace

void solveLinearGap(Gap& gap, int searchRadius) {
  const int64_t m = gap.unknownSlices();
  if (m <= 0) return;
  const int64_t n = gap.sliceVoxels();
  const int32_t* lower = gap.slice(0);
  const int32_t* upper = gap.slice(m + 1);
  const int64_t radius = std::max(searchRadius, 1);
  const double cap = double(radius) * std::min(gap.spacing[0], gap.spacing[1]);
  // Switch point in (0, 1) of each pixel; 2 where both slices agree.
  std::vector<float> switchAt(static_cast<size_t>(n), 2.0f);
  for (int64_t y = 0; y < gap.ny; ++y) {
    for (int64_t x = 0; x < gap.nx; ++x) {
      const int64_t i = y * gap.nx + x;
      if (lower[i] == upper[i]) continue;
      const double dLower = distanceToLabel(lower, gap.nx, gap.ny, x, y, upper[i], radius, gap.spacing[0],
                                            gap.spacing[1], cap);
      const double dUpper = distanceToLabel(upper, gap.nx, gap.ny, x, y, lower[i], radius, gap.spacing[0],
                                            gap.spacing[1], cap);
      switchAt[i] = static_cast<float>(dLower / (dLower + dUpper));
    }
  }
  for (int64_t z = 1; z <= m; ++z) {
    const float alpha = static_cast<float>(double(z) / double(m + 1));
    int32_t* out = gap.slice(z);
    for (int64_t i = 0; i < n; ++i) out[i] = alpha > switchAt[i] ? upper[i] : lower[i];
  }
}

void solveDistanceGap(Gap& gap, int distanceMargin) {
  const int64_t m = gap.unknownSlices();
  if (m <= 0) return;
  const int64_t n = gap.sliceVoxels();
  const int32_t* lower = gap.slice(0);
  const int32_t* upper = gap.slice(m + 1);
  solveNearestGap(gap);  // fallback where no label comes within the margin
  std::vector<float> best(static_cast<size_t>(m * n), std::numeric_limits<float>::infinity());

  // Pixels of both slices grouped by label: (label, slice * n + pixel).
  std::vector<std::pair<int32_t, int64_t>> pixels;
  pixels.reserve(static_cast<size_t>(2 * n));
  for (int64_t i = 0; i < n; ++i) pixels.emplace_back(lower[i], i);
  for (int64_t i = 0; i < n; ++i) pixels.emplace_back(upper[i], n + i);
  std::sort(pixels.begin(), pixels.end());

  const int64_t margin = std::max(distanceMargin, 1);
  const double cap = double(margin) * std::min(gap.spacing[0], gap.spacing[1]);
  std::vector<uint8_t> maskLower, maskUpper, scratch;
  std::vector<float> distanceLower, distanceUpper;
  std::vector<double> inside, outside;
  for (size_t begin = 0; begin < pixels.size();) {
    const int32_t label = pixels[begin].first;
    size_t end = begin;
    int64_t x0 = gap.nx, y0 = gap.ny, x1 = -1, y1 = -1;
    for (; end < pixels.size() && pixels[end].first == label; ++end) {
      const int64_t pixel = pixels[end].second % n;
      x0 = std::min(x0, pixel % gap.nx);
      x1 = std::max(x1, pixel % gap.nx);
      y0 = std::min(y0, pixel / gap.nx);
      y1 = std::max(y1, pixel / gap.nx);
    }
    x0 = std::max<int64_t>(x0 - margin, 0);
    y0 = std::max<int64_t>(y0 - margin, 0);
    x1 = std::min(x1 + margin, gap.nx - 1);
    y1 = std::min(y1 + margin, gap.ny - 1);
    const int64_t w = x1 - x0 + 1, h = y1 - y0 + 1;
    maskLower.assign(static_cast<size_t>(w * h), 0);
    maskUpper.assign(static_cast<size_t>(w * h), 0);
    for (size_t k = begin; k < end; ++k) {
      const int64_t pixel = pixels[k].second % n;
      const int64_t local = (pixel / gap.nx - y0) * w + (pixel % gap.nx - x0);
      (pixels[k].second < n ? maskLower : maskUpper)[local] = 1;
    }
    signedDistance(maskLower, w, h, gap.spacing[0], gap.spacing[1], cap, distanceLower, scratch, inside, outside);
    signedDistance(maskUpper, w, h, gap.spacing[0], gap.spacing[1], cap, distanceUpper, scratch, inside, outside);
    for (int64_t z = 1; z <= m; ++z) {
      const float alpha = static_cast<float>(double(z) / double(m + 1));
      int32_t* out = gap.slice(z);
      float* bestSlice = best.data() + (z - 1) * n;
      for (int64_t y = 0; y < h; ++y) {
        for (int64_t x = 0; x < w; ++x) {
          const int64_t local = y * w + x;
          const float d = (1.0f - alpha) * distanceLower[local] + alpha * distanceUpper[local];
          const int64_t pixel = (y0 + y) * gap.nx + x0 + x;
          if (d < bestSlice[pixel]) {  // labels ascend, so ties keep the smaller label
            bestSlice[pixel] = d;
            out[pixel] = label;
          }
        }
      }
    }
    begin = end;
  }
}

}  // namespace grainmesh
