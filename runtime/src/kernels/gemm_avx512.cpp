// AVX-512F segmented GEMM: 8 rows x 32 columns per tile (16 zmm accumulators), masked loads and
// stores for a partial last panel. Only the tile carries the target attribute (see
// gemm_avx2.cpp); selected at run time when the CPU reports avx512f.
#include <algorithm>

#include "kernels/gemm_driver.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

#include "kernels/gemm_avx512_tile.h"
#define OCCWM_HAVE_AVX512_KERNEL 1
#endif

namespace occwm::kernels {

#if defined(OCCWM_HAVE_AVX512_KERNEL)
namespace {

constexpr int kMr = 8;

#define OCCWM_AVX512 __attribute__((target("avx512f,fma")))

template <int MR>
OCCWM_AVX512 void tile(const GemmCall& c, int m0, int p, int s0, int s1, bool first, bool last) {
  avx512_tile::Tile<MR> t;
  avx512_tile::begin(c, m0, p, first, t);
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
        t.acc[i][0] = _mm512_fmadd_ps(av, w0, t.acc[i][0]);
        t.acc[i][1] = _mm512_fmadd_ps(av, w1, t.acc[i][1]);
      }
    }
  }
  avx512_tile::end(c, last, t);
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
