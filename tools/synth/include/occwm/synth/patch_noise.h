#pragma once
// Deterministic noise fields for the observers: blocky patches of uniform values over a lattice
// (every point of one cell gets the cell's value, so "a fraction p of patches" is exactly a
// threshold p), and smooth Gaussian fields bilinear between lattice values. The values are
// hashes of (seed, cell), so no storage and no order of draws.
#include <cmath>
#include <cstdint>

#include "occwm/synth/rng.h"

namespace occwm::synth {

// A hash of a 3D lattice cell under a stream seed, uniform in [0, 1).
inline double cell_uniform(std::uint64_t seed, long x, long y, long z) {
  std::uint64_t s = seed ^ (static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ull);
  s ^= static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4Full;
  s ^= static_cast<std::uint64_t>(z) * 0x165667B19E3779F9ull;
  splitmix64(s);
  return static_cast<double>(splitmix64(s) >> 11) * 0x1.0p-53;
}

// Uniform values per patch: cells of `size` metres, the lattice offset by the seed.
struct PatchField {
  std::uint64_t seed = 0;
  double size = 1.0;
  double off = 0.0;
  PatchField() = default;
  PatchField(std::uint64_t s, double sz) : seed(s), size(sz), off(cell_uniform(s, 7, 7, 7) * sz) {}
  [[nodiscard]] double at(double x, double y, double z) const {
    return cell_uniform(seed, static_cast<long>(std::floor((x + off) / size)),
                        static_cast<long>(std::floor((y + off) / size)),
                        static_cast<long>(std::floor((z + off) / size)));
  }
};

// A standard normal per 2D lattice node (Box-Muller over two hashes).
inline double node_normal(std::uint64_t seed, long x, long y) {
  const double u1 = 1.0 - cell_uniform(seed, x, y, 0);
  const double u2 = cell_uniform(seed, x, y, 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// Bilinear interpolation of node_normal over a 2D lattice of `cell` units: a smooth field,
// correlated over about one cell.
inline double smooth_normal2(std::uint64_t seed, double cell, double x, double y) {
  const double gx = x / cell, gy = y / cell;
  const double fx = std::floor(gx), fy = std::floor(gy);
  const long ix = static_cast<long>(fx), iy = static_cast<long>(fy);
  const double wx = gx - fx, wy = gy - fy;
  const double a = node_normal(seed, ix, iy) * (1 - wx) + node_normal(seed, ix + 1, iy) * wx;
  const double b =
      node_normal(seed, ix, iy + 1) * (1 - wx) + node_normal(seed, ix + 1, iy + 1) * wx;
  return a * (1 - wy) + b * wy;
}

}  // namespace occwm::synth
