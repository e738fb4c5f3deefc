// AVX2 + FMA segmented GEMM: 6 rows x 16 columns per tile (12 ymm accumulators), two tiles per
// 32-wide panel. Compiled for the baseline ISA; only the tile carries the target attribute, so
// nothing compiled here can leak AVX2 code into portable paths. Selected at run time.
#include <algorithm>

#include "kernels/gemm_driver.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define OCCWM_HAVE_AVX2_KERNEL 1
#endif

namespace occwm::kernels {

#if defined(OCCWM_HAVE_AVX2_KERNEL)
namespace {

constexpr int kMr = 6;
constexpr int kHalf = 16;

#define OCCWM_AVX2 __attribute__((target("avx2,fma")))

OCCWM_AVX2 inline void load16(const float* p, int n, __m256& lo, __m256& hi) {
  if (n == kHalf) {
    lo = _mm256_loadu_ps(p);
    hi = _mm256_loadu_ps(p + 8);
    return;
  }
  alignas(32) float t[kHalf] = {};
  for (int j = 0; j < n; ++j) t[j] = p[j];
  lo = _mm256_load_ps(t);
  hi = _mm256_load_ps(t + 8);
}

OCCWM_AVX2 inline void store16(float* p, int n, __m256 lo, __m256 hi) {
  if (n == kHalf) {
    _mm256_storeu_ps(p, lo);
    _mm256_storeu_ps(p + 8, hi);
    return;
  }
  alignas(32) float t[kHalf];
  _mm256_store_ps(t, lo);
  _mm256_store_ps(t + 8, hi);
  for (int j = 0; j < n; ++j) p[j] = t[j];
}

template <int MR>
OCCWM_AVX2 void tile_half(const GemmCall& c, int m0, int p, int half, int s0, int s1, bool first,
                          bool last) {
  const int col0 = p * kPanel + half * kHalf;
  const int ncols = std::min(kHalf, c.b->n - col0);
  if (ncols <= 0) return;
  __m256 acc[MR][2];
  float* orow[MR];
  for (int i = 0; i < MR; ++i) orow[i] = c.out + c.o.offset(m0 + i) + col0;
  if (first) {
    __m256 b0 = _mm256_setzero_ps(), b1 = _mm256_setzero_ps();
    if (c.b->bias) {
      b0 = _mm256_loadu_ps(c.b->bias + col0);
      b1 = _mm256_loadu_ps(c.b->bias + col0 + 8);
    }
    for (int i = 0; i < MR; ++i) {
      acc[i][0] = b0;
      acc[i][1] = b1;
      if (c.res) {
        __m256 r0, r1;
        load16(c.res + c.r.offset(m0 + i) + col0, ncols, r0, r1);
        acc[i][0] = _mm256_add_ps(acc[i][0], r0);
        acc[i][1] = _mm256_add_ps(acc[i][1], r1);
      }
    }
  } else {
    for (int i = 0; i < MR; ++i) load16(orow[i], ncols, acc[i][0], acc[i][1]);
  }
  const int len = c.seg_len;
  const float* bp = c.b->data + static_cast<long>(p) * c.b->k * kPanel +
                    static_cast<long>(s0) * len * kPanel + half * kHalf;
  long aoff[MR];
  for (int i = 0; i < MR; ++i) aoff[i] = c.a.offset(m0 + i);
  for (int s = s0; s < s1; ++s) {
    const float* a[MR];
    for (int i = 0; i < MR; ++i) a[i] = c.seg[s] + aoff[i];
    for (int k = 0; k < len; ++k, bp += kPanel) {
      const __m256 w0 = _mm256_loadu_ps(bp);
      const __m256 w1 = _mm256_loadu_ps(bp + 8);
#pragma GCC unroll 8
      for (int i = 0; i < MR; ++i) {
        const __m256 av = _mm256_broadcast_ss(a[i] + k);
        acc[i][0] = _mm256_fmadd_ps(av, w0, acc[i][0]);
        acc[i][1] = _mm256_fmadd_ps(av, w1, acc[i][1]);
      }
    }
  }
  if (last && c.act == Act::kRelu) {
    const __m256 z = _mm256_setzero_ps();
    for (int i = 0; i < MR; ++i) {
      acc[i][0] = _mm256_max_ps(acc[i][0], z);
      acc[i][1] = _mm256_max_ps(acc[i][1], z);
    }
  }
  for (int i = 0; i < MR; ++i) store16(orow[i], ncols, acc[i][0], acc[i][1]);
  if (last && c.act == Act::kSilu)
    for (int i = 0; i < MR; ++i) silu_row(orow[i], ncols, Isa::kAvx2);
}

template <int MR>
void tile(const GemmCall& c, int m0, int p, int s0, int s1, bool first, bool last) {
  tile_half<MR>(c, m0, p, 0, s0, s1, first, last);
  tile_half<MR>(c, m0, p, 1, s0, s1, first, last);
}

}  // namespace

void gemm_avx2(const GemmCall& call, const Exec& exec) noexcept {
  detail::run_gemm<kMr>(
      call, exec,
      [](const GemmCall& c, int m0, auto rows, int p, int s0, int s1, bool first, bool last) {
        tile<decltype(rows)::value>(c, m0, p, s0, s1, first, last);
      });
}

#else

void gemm_avx2(const GemmCall& call, const Exec& exec) noexcept { gemm_portable(call, exec); }

#endif

}  // namespace occwm::kernels
