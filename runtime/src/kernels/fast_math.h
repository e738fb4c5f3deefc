// exp and SiLU the compiler can vectorise (no libm call): Cephes' single-precision exp
// (range reduction by ln 2 split in two, degree-6 polynomial, exponent by bit arithmetic),
// within a few ulp of expf; the argument is clamped to [-87.3, 88.37] (results 1.2e-38 ..
// 2.7e38: no denormals, no overflow). Loops over these need -fno-trapping-math to vectorise.
#pragma once

#include <algorithm>
#include <bit>
#include <cstdint>

namespace occwm::kernels {

inline float exp_fast(float x) {
  // (written so that it vectorises). The bound comes first in std::max so that NaN maps to the
  // lower bound: the float-to-int conversion below must never see NaN (undefined behaviour,
  // found by fuzz_session); a NaN input to silu_fast still gives NaN (x / ...).
  x = std::min(88.37f, std::max(-87.3f, x));
  // n = round(x / ln 2) by the 1.5 * 2^23 trick (|x / ln 2| < 2^22)
  const float shifter = 12582912.0f;
  const float n = (x * 1.44269504088896341f + shifter) - shifter;
  float r = x - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  const std::int32_t e = (static_cast<std::int32_t>(n) + 127) << 23;
  return p * std::bit_cast<float>(e);
}

inline float silu_fast(float x) { return x / (1.0f + exp_fast(-x)); }

}  // namespace occwm::kernels
