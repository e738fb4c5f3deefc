// bfloat16 (the top 16 bits of an IEEE float) as the bf16 GEMM stores weights and activations.
// Conversion rounds to nearest even, as the AVX512_BF16 instructions do; NaN stays a quiet NaN.
#pragma once

#include <bit>
#include <cstdint>

namespace occwm::kernels {

inline std::uint16_t to_bf16(float x) noexcept {
  const std::uint32_t u = std::bit_cast<std::uint32_t>(x);
  if ((u & 0x7F800000u) == 0x7F800000u && (u & 0x007FFFFFu) != 0)
    return static_cast<std::uint16_t>((u >> 16) | 0x0040u);  // quiet NaN
  const std::uint32_t rounding = 0x7FFFu + ((u >> 16) & 1u);
  return static_cast<std::uint16_t>((u + rounding) >> 16);
}

inline float from_bf16(std::uint16_t h) noexcept {
  return std::bit_cast<float>(static_cast<std::uint32_t>(h) << 16);
}

// x rounded to the nearest bf16, as a float.
inline float round_bf16(float x) noexcept { return from_bf16(to_bf16(x)); }

}  // namespace occwm::kernels
