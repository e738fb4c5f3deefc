// What the two AVX-512 GEMM tiles share (fp32 gemm_avx512.cpp, bf16 gemm_avx512_bf16.cpp): one
// 32-column panel of MR output rows held in 2 x MR zmm accumulators, begun from the bias and the
// residual (first K block) or the partial sums in the output (later blocks), ended with the
// activation (last block) and masked stores. Only their K loops differ. Include after
// <immintrin.h>, on x86-64 with GCC or clang; the functions are inlined into the tiles (whose
// target attributes include these).
#pragma once

#include <algorithm>

#include "kernels/activation.h"
#include "kernels/gemm.h"

namespace occwm::kernels::avx512_tile {

#define OCCWM_AVX512_TILE_INLINE __attribute__((target("avx512f,fma"), always_inline)) inline

template <int MR>
struct Tile {
  __m512 acc[MR][2];
  float* orow[MR];
  int ncols;
  __mmask16 k0, k1;  // the live columns of each half
};

template <int MR>
OCCWM_AVX512_TILE_INLINE void begin(const GemmCall& c, int m0, int p, bool first, Tile<MR>& t) {
  const int col0 = p * kPanel;
  t.ncols = std::min(kPanel, c.b->n - col0);
  t.k0 = t.ncols >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << t.ncols) - 1u);
  t.k1 = t.ncols >= 32  ? __mmask16(0xFFFF)
         : t.ncols > 16 ? __mmask16((1u << (t.ncols - 16)) - 1u)
                        : __mmask16(0);
  for (int i = 0; i < MR; ++i) t.orow[i] = c.out + c.o.offset(m0 + i) + col0;
  if (first) {
    __m512 b0 = _mm512_setzero_ps(), b1 = _mm512_setzero_ps();
    if (c.b->bias) {
      b0 = _mm512_loadu_ps(c.b->bias + col0);
      b1 = _mm512_loadu_ps(c.b->bias + col0 + 16);
    }
    for (int i = 0; i < MR; ++i) {
      t.acc[i][0] = b0;
      t.acc[i][1] = b1;
      if (c.res) {
        const float* r = c.res + c.r.offset(m0 + i) + col0;
        t.acc[i][0] = _mm512_add_ps(t.acc[i][0], _mm512_maskz_loadu_ps(t.k0, r));
        t.acc[i][1] = _mm512_add_ps(t.acc[i][1], _mm512_maskz_loadu_ps(t.k1, r + 16));
      }
    }
  } else {
    for (int i = 0; i < MR; ++i) {
      t.acc[i][0] = _mm512_maskz_loadu_ps(t.k0, t.orow[i]);
      t.acc[i][1] = _mm512_maskz_loadu_ps(t.k1, t.orow[i] + 16);
    }
  }
}

template <int MR>
OCCWM_AVX512_TILE_INLINE void end(const GemmCall& c, bool last, Tile<MR>& t) {
  if (last && c.act == Act::kRelu) {
    const __m512 z = _mm512_setzero_ps();
    for (int i = 0; i < MR; ++i) {
      t.acc[i][0] = _mm512_maskz_max_ps(__mmask16(0xFFFF), t.acc[i][0], z);
      t.acc[i][1] = _mm512_maskz_max_ps(__mmask16(0xFFFF), t.acc[i][1], z);
    }
  }
  for (int i = 0; i < MR; ++i) {
    _mm512_mask_storeu_ps(t.orow[i], t.k0, t.acc[i][0]);
    _mm512_mask_storeu_ps(t.orow[i] + 16, t.k1, t.acc[i][1]);
  }
  // SiLU on the stored rows (hot in L1): silu_row's loop rather than a second exp here.
  if (last && c.act == Act::kSilu)
    for (int i = 0; i < MR; ++i) silu_row(t.orow[i], t.ncols, Isa::kAvx512);
}

#undef OCCWM_AVX512_TILE_INLINE

}  // namespace occwm::kernels::avx512_tile
