// Seeded uniform test data for the kernel tests. Test-only.
#pragma once

#include <cstddef>
#include <random>
#include <vector>

namespace occwm::testing {

// n floats uniform in [lo, hi), the same for the same seed.
inline std::vector<float> random_vec(std::size_t n, unsigned seed, float lo = -1.0f,
                                     float hi = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

}  // namespace occwm::testing
