// The per-voxel pieces of the aligned history warp (kernels/aligned.h) that the portable loop
// (aligned.cpp) and the AVX-512 one (aligned_avx512.cpp) share, so that both compute each
// voxel's vote with the same arithmetic: the source point, a source's trilinear code
// histogram and the voxel's vote -> features / prior / mass. Both files are built without FP
// contraction (engine.cmake): separate multiplies and adds, as the reference's double maths.
#pragma once

#include <cmath>
#include <cstdint>

#include "kernels/aligned.h"
#include "kernels/geo_grid.h"

namespace occwm::kernels::aligned_detail {

// Voxels of one z run the kernels accumulate together (the AVX-512 loop's double lanes).
inline constexpr int kLanes = 8;

inline void source_point(const GeoWarp& w, double cx, double cy, double cz, double q[3]) {
  for (int a = 0; a < 3; ++a) q[a] = ((w.r[a][0] * cx + w.r[a][1] * cy) + w.t[a]) + w.r[a][2] * cz;
}

inline int code_of(const std::uint8_t* labels, const AlignedShape& s, long x, long y, long z) {
  if (x < 0 || y < 0 || z < 0 || x >= s.nx || y >= s.ny || z >= s.nz) return s.classes + 1;
  const int v = labels[(x * s.ny + y) * s.nz + z];
  return v == s.unknown ? s.classes : v;
}

// acc[k * stride] += float(the trilinear code histogram of one source at q)[k], corners in
// (dx, dy, dz) order in double; `own` (optional) receives that float histogram at own[k *
// stride] (zero elsewhere).
inline void add_histogram(const std::uint8_t* labels, const AlignedShape& s, const double q[3],
                          double* acc, float* own, int stride) {
  long u0[3];
  double w1[3];
  const int n[3] = {s.nx, s.ny, s.nz};
  for (int a = 0; a < 3; ++a) {
    const double u = q[a] - 0.5;
    const double f = std::floor(u);
    u0[a] = geo_detail::grid_index(f, n[a]);
    w1[a] = u - f;
  }
  int codes[8];
  int c = 0;
  bool uniform = true;
  if (u0[0] >= 0 && u0[1] >= 0 && u0[2] >= 0 && u0[0] + 1 < s.nx && u0[1] + 1 < s.ny &&
      u0[2] + 1 < s.nz) {
    // The whole 2 x 2 x 2 neighbourhood inside the grid (most voxels): no bounds checks.
    const long sy = s.nz, sx = static_cast<long>(s.ny) * s.nz;
    const std::uint8_t* b = labels + u0[0] * sx + u0[1] * sy + u0[2];
    const long off[8] = {0, 1, sy, sy + 1, sx, sx + 1, sx + sy, sx + sy + 1};
    for (; c < 8; ++c) {
      const int v = b[off[c]];
      codes[c] = v == s.unknown ? s.classes : v;
      uniform = uniform && codes[c] == codes[0];
    }
  } else {
    for (int dx = 0; dx < 2; ++dx)
      for (int dy = 0; dy < 2; ++dy)
        for (int dz = 0; dz < 2; ++dz, ++c) {
          codes[c] = code_of(labels, s, u0[0] + dx, u0[1] + dy, u0[2] + dz);
          uniform = uniform && codes[c] == codes[0];
        }
  }
  if (uniform) {
    // One code at every corner (most voxels: open space, walls, unknown): the double sum of the
    // eight weights is 1 within a few ulps, which rounds to exactly 1.0f.
    acc[codes[0] * stride] += 1.0;
    if (own != nullptr) own[codes[0] * stride] = 1.0f;
    return;
  }
  double hist[kAlignedMaxCodes];
  c = 0;
  for (int dx = 0; dx < 2; ++dx)
    for (int dy = 0; dy < 2; ++dy)
      for (int dz = 0; dz < 2; ++dz, ++c) {
        const double wt =
            ((dx ? w1[0] : 1.0 - w1[0]) * (dy ? w1[1] : 1.0 - w1[1])) * (dz ? w1[2] : 1.0 - w1[2]);
        const int k = codes[c];
        bool seen = false;
        for (int i = 0; i < c; ++i) seen = seen || codes[i] == k;
        hist[k] = seen ? hist[k] + wt : wt;
      }
  for (int i = 0; i < 8; ++i) {
    const int k = codes[i];
    bool first = true;
    for (int j = 0; j < i; ++j) first = first && codes[j] != k;
    if (!first) continue;
    const float h = static_cast<float>(hist[k]);
    acc[k * stride] += static_cast<double>(h);
    if (own != nullptr) own[k * stride] = h;
  }
}

// One voxel's vote from its accumulated histograms (acc[k * stride] over `count` sources,
// newest[k * stride]: the newest source's): adds its share to the cell's features `feat` at height
// z, writes its prior row `pr` (K) and, unless nullptr, its class mass. log_eps =
// std::log(rule.eps): the prior of a class no source saw (most of a voxel's classes), without a log
// per class.
inline void finish_voxel(const double* acc, const float* newest, int stride, int count,
                         const AlignedShape& s, const AlignedPrior& rule, float log_eps, int z,
                         float* feat, float* pr, float* known) {
  const int K = s.classes, codes = s.codes(), nz = s.nz;
  float vote[kAlignedMaxCodes];
  float mass = 0.0f;
  for (int k = 0; k < codes; ++k) {
    const double a = acc[k * stride];
    vote[k] = a == 0.0 ? 0.0f : static_cast<float>(a / count);  // most codes: no division
    feat[k * nz + z] += vote[k];
    feat[(codes + k) * nz + z] += newest[k * stride];
    if (k < K) mass += vote[k];
  }
  const float div = rule.known && mass > 0.0f ? mass : 1.0f;
  for (int k = 0; k < K; ++k) {
    if (vote[k] == 0.0f) {  // (0 x empty_scale) / div + eps == eps
      pr[k] = log_eps;
      continue;
    }
    const float pk = k == 0 ? vote[k] * rule.empty_scale : vote[k];
    pr[k] = std::log((rule.known ? pk / div : pk) + rule.eps);
  }
  if (known != nullptr) *known = mass;
}

}  // namespace occwm::kernels::aligned_detail
