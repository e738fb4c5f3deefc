// Grid lookups shared by the geometry head's kernels (geo.cpp, geo_history.cpp).
#pragma once

#include <cstdint>

#include "kernels/geo.h"

namespace occwm::kernels::geo_detail {

// A floored coordinate as an index: values beyond the grid (hostile poses: huge translations,
// inf, NaN) clamp to just outside it, so the conversion to an integer is always defined.
inline long grid_index(double v, int n) {
  const double lo = -2.0, hi = static_cast<double>(n) + 1.0;
  return static_cast<long>(v > lo ? (v < hi ? v : hi) : lo);
}

// The warp code (0..13) of source voxel (ix, iy, iz): its class, unknown, or outside the grid.
inline std::uint8_t code_at(const std::uint8_t* labels, int nx, int ny, int nz, int unknown,
                            long ix, long iy, long iz) {
  if (ix < 0 || iy < 0 || iz < 0 || ix >= nx || iy >= ny || iz >= nz) return kGeoOutsideCode;
  const std::uint8_t v = labels[(ix * ny + iy) * nz + iz];
  return v == unknown ? static_cast<std::uint8_t>(kGeoUnknownCode) : v;
}

// The class of the largest logit, the lowest index on ties.
inline std::uint8_t argmax_lowest(const float* l, int classes) {
  int best = 0;
  for (int c = 1; c < classes; ++c)
    if (l[c] > l[best]) best = c;
  return static_cast<std::uint8_t>(best);
}

}  // namespace occwm::kernels::geo_detail
