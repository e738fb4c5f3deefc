// AVX-512F segmented GEMM: 8 rows x 32 columns per tile (16 zmm accumulators), masked loads and
// stores for a partial last panel. Only the tile carries the target attribute (see
// gemm_avx2.cpp); selected at run time when the CPU reports avx512f.
#include <algorithm>

#include "kernels/gemm_driver.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define OCCWM_HAVE_AVX512_KERNEL 1
#endif

namespace occwm::kernels {

#if defined(OCCWM_HAVE_AVX512_KERNEL)
namespace {

constexpr int kMr = 8;

#define OCCWM_AVX512 __attribute__((target("avx512f,fma")))

template <int MR>
OCCWM_AVX512 void tile(const GemmCall& c, int m0, int p, int s0, int s1, bool first, bool last) {
  const int col0 = p * kPanel;
  const int ncols = std::min(kPanel, c.b->n - col0);
  const __mmask16 k0 = ncols >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << ncols) - 1u);
  const __mmask16 k1 = ncols >= 32  ? __mmask16(0xFFFF)
                       : ncols > 16 ? __mmask16((1u << (ncols - 16)) - 1u)
                                    : __mmask16(0);
  __m512 acc[MR][2];
  float* orow[MR];
  for (int i = 0; i < MR; ++i) orow[i] = c.out + c.o.offset(m0 + i) + col0;
  if (first) {
    __m512 b0 = _mm512_setzero_ps(), b1 = _mm512_setzero_ps();
    if (c.b->bias) {
      b0 = _mm512_loadu_ps(c.b->bias + col0);
      b1 = _mm512_loadu_ps(c.b->bias + col0 + 16);
    }
    for (int i = 0; i < MR; ++i) {
      acc[i][0] = b0;
      acc[i][1] = b1;
      if (c.res) {
        const float* r = c.res + c.r.offset(m0 + i) + col0;
        acc[i][0] = _mm512_add_ps(acc[i][0], _mm512_maskz_loadu_ps(k0, r));
        acc[i][1] = _mm512_add_ps(acc[i][1], _mm512_maskz_loadu_ps(k1, r + 16));
      }
    }
  } else {
    for (int i = 0; i < MR; ++i) {
      acc[i][0] = _mm512_maskz_loadu_ps(k0, orow[i]);
      acc[i][1] = _mm512_maskz_loadu_ps(k1, orow[i] + 16);
    }
  }
  const int len = c.seg_len;
  const float* bp =
      c.b->data + static_cast<long>(p) * c.b->k * kPanel + static_cast<long>(s0) * len * kPanel;
  long aoff[MR];
  for (int i = 0; i < MR; ++i) aoff[i] = c.a.offset(m0 + i);
  for (int s = s0; s < s1; ++s) {
    const float* a[MR];
    for (int i = 0; i < MR; ++i) a[i] = c.seg[s] + aoff[i];
    for (int k = 0; k < len; ++k, bp += kPanel) {
      const __m512 w0 = _mm512_loadu_ps(bp);
      const __m512 w1 = _mm512_loadu_ps(bp + 16);
#pragma GCC unroll 8
      for (int i = 0; i < MR; ++i) {
        const __m512 av = _mm512_set1_ps(a[i][k]);
        acc[i][0] = _mm512_fmadd_ps(av, w0, acc[i][0]);
        acc[i][1] = _mm512_fmadd_ps(av, w1, acc[i][1]);
      }
    }
  }
  if (last && c.act == Act::kRelu) {
    const __m512 z = _mm512_setzero_ps();
    for (int i = 0; i < MR; ++i) {
      acc[i][0] = _mm512_maskz_max_ps(__mmask16(0xFFFF), acc[i][0], z);
      acc[i][1] = _mm512_maskz_max_ps(__mmask16(0xFFFF), acc[i][1], z);
    }
  }
  for (int i = 0; i < MR; ++i) {
    _mm512_mask_storeu_ps(orow[i], k0, acc[i][0]);
    _mm512_mask_storeu_ps(orow[i] + 16, k1, acc[i][1]);
  }
  if (last && c.act == Act::kSilu)
    for (int i = 0; i < MR; ++i) silu_row(orow[i], ncols, Isa::kAvx512);
}

}  // namespace

void gemm_avx512(const GemmCall& call, const Exec& exec) noexcept {
  detail::run_gemm<kMr>(
      call, exec,
      [](const GemmCall& c, int m0, auto rows, int p, int s0, int s1, bool first, bool last) {
        tile<decltype(rows)::value>(c, m0, p, s0, s1, first, last);
      });
}

#else

void gemm_avx512(const GemmCall& call, const Exec& exec) noexcept { gemm_portable(call, exec); }

#endif

}  // namespace occwm::kernels
