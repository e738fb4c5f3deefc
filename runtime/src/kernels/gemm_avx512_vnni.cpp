// AVX-512 VNNI int8 GEMM (gemm_int8.h): 8 rows x 32 columns per tile, 16 zmm int32
// accumulators over the whole K (exact, so no K blocking is needed for the result; the int8
// panel of a 7x7x3 conv's K = 4704 is 150 KB and stays in L2 while a thread walks its rows),
// each vpdpbusd four uint8 x int8 products of 16 columns; then the fp32 expression of the
// portable loop, lane for lane. Only the functions that use the instructions carry the target
// attribute; selected at run time when the CPU reports avx512vnni.
#include <algorithm>
#include <cstring>

#include "kernels/activation.h"
#include "kernels/gemm_driver.h"
#include "kernels/gemm_int8.h"
#include "kernels/parallel.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define OCCWM_HAVE_VNNI_KERNEL 1
#endif

namespace occwm::kernels {

namespace int8_detail {
bool quantize_avx512(const float* src, long n, float inv_scale, int zero, std::uint8_t* dst);
}

#if defined(OCCWM_HAVE_VNNI_KERNEL)

bool avx512_vnni_supported() noexcept {
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512vnni");
}

namespace {

constexpr int kVnniRows = 8;
// GCC 12 reports -Wmaybe-uninitialized on the "undefined" source operand of the unmasked forms
// of some intrinsics: the masked forms with every lane selected are used instead.

#define OCCWM_AVX512_VNNI __attribute__((target("avx512f,avx512bw,avx512vl,avx512vnni")))

template <int MR>
OCCWM_AVX512_VNNI void tile(const Int8GemmCall& c, int m0, int p) {
  const int col0 = p * kPanel;
  const int ncols = std::min(kPanel, c.b->n - col0);
  const __mmask16 k0 = ncols >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << ncols) - 1u);
  const __mmask16 k1 = ncols >= 32  ? __mmask16(0xFFFF)
                       : ncols > 16 ? __mmask16((1u << (ncols - 16)) - 1u)
                                    : __mmask16(0);
  __m512i acc[MR][2];
  for (int i = 0; i < MR; ++i) acc[i][0] = acc[i][1] = _mm512_setzero_si512();
  long aoff[MR];
  for (int i = 0; i < MR; ++i) aoff[i] = c.a.offset(m0 + i);
  const int quads = c.seg_len / 4;
  const std::int8_t* bp = c.b->data.data() + static_cast<long>(p) * c.b->k * kPanel;
  for (int s = 0; s < c.nseg; ++s) {
    const std::uint8_t* arow[MR];
    for (int i = 0; i < MR; ++i) arow[i] = c.seg[s] + aoff[i];
    for (int q = 0; q < quads; ++q, bp += 4 * kPanel) {
      const __m512i w0 = _mm512_loadu_si512(bp);
      const __m512i w1 = _mm512_loadu_si512(bp + 4 * 16);
#pragma GCC unroll 8
      for (int i = 0; i < MR; ++i) {
        std::int32_t quad;
        std::memcpy(&quad, arow[i] + 4 * q, sizeof quad);
        const __m512i av = _mm512_set1_epi32(quad);
        acc[i][0] = _mm512_dpbusd_epi32(acc[i][0], av, w0);
        acc[i][1] = _mm512_dpbusd_epi32(acc[i][1], av, w1);
      }
    }
  }
  // (sa sb) per column, za colsum, the bias: lanes of the two halves.
  const __m512 sa = _mm512_set1_ps(c.a_scale);
  const __m512i za = _mm512_set1_epi32(c.a_zero);
  __m512 scale[2], bias[2];
  __m512i zc[2];
  for (int h = 0; h < 2; ++h) {
    const int at = col0 + 16 * h;
    scale[h] = _mm512_mul_ps(sa, _mm512_loadu_ps(c.b->scale.data() + at));
    zc[h] = _mm512_mullo_epi32(za, _mm512_loadu_si512(c.b->colsum.data() + at));
    bias[h] = c.b->bias.empty() ? _mm512_setzero_ps() : _mm512_loadu_ps(c.b->bias.data() + at);
  }
  const __m512 zero = _mm512_setzero_ps();
  for (int i = 0; i < MR; ++i) {
    float* o = c.out + c.o.offset(m0 + i) + col0;
    const float* r = c.res ? c.res + c.r.offset(m0 + i) + col0 : nullptr;
    for (int h = 0; h < 2; ++h) {
      const __mmask16 live = h == 0 ? k0 : k1;
      if (live == 0) continue;
      const __m512 v = _mm512_mul_ps(
          scale[h],
          _mm512_maskz_cvtepi32_ps(__mmask16(0xFFFF), _mm512_sub_epi32(acc[i][h], zc[h])));
      __m512 t = bias[h];
      if (r != nullptr) t = _mm512_add_ps(t, _mm512_maskz_loadu_ps(live, r + 16 * h));
      __m512 y = _mm512_add_ps(t, v);
      if (c.act == Act::kRelu) y = _mm512_maskz_max_ps(__mmask16(0xFFFF), y, zero);
      _mm512_mask_storeu_ps(o + 16 * h, live, y);
    }
    if (c.act == Act::kSilu) silu_row(o, ncols, Isa::kAvx512);
  }
}

OCCWM_AVX512_VNNI void row_blocks(const Int8GemmCall& c, int b0, int b1) {
  for (int mb = b0; mb < b1; ++mb) {
    const int m0 = mb * kVnniRows, rows = std::min(kVnniRows, c.m - m0);
    detail::with_rows<kVnniRows>(rows, [&](auto r) {
      for (int p = 0; p < c.b->panels; ++p) tile<decltype(r)::value>(c, m0, p);
    });
  }
}

#define OCCWM_AVX512_BW __attribute__((target("avx512f,avx512bw,avx512vl")))

OCCWM_AVX512_BW void quantize_rows(const float* src, long n, float inv_scale, int zero,
                                   std::uint8_t* dst) {
  const __m512 inv = _mm512_set1_ps(inv_scale);
  const __m512 lo = _mm512_set1_ps(static_cast<float>(-zero));
  const __m512 hi = _mm512_set1_ps(static_cast<float>(255 - zero));
  const __m512i z = _mm512_set1_epi32(zero);
  for (long i = 0; i < n; i += 16) {
    const int left = static_cast<int>(std::min<long>(16, n - i));
    const __mmask16 m = left == 16 ? __mmask16(0xFFFF) : __mmask16((1u << left) - 1u);
    __m512 v = _mm512_mul_ps(_mm512_maskz_loadu_ps(m, src + i), inv);
    v = _mm512_maskz_max_ps(__mmask16(0xFFFF), v, lo);  // (v > lo) ? v : lo, lo for a NaN
    v = _mm512_maskz_min_ps(__mmask16(0xFFFF), v, hi);
    // Round to nearest even (the default MXCSR mode, as std::nearbyint), then + zero.
    const __m512i q = _mm512_add_epi32(_mm512_maskz_cvtps_epi32(__mmask16(0xFFFF), v), z);
    _mm_mask_storeu_epi8(dst + i, m, _mm512_maskz_cvtusepi32_epi8(__mmask16(0xFFFF), q));
  }
}

}  // namespace

void gemm_int8_avx512(const Int8GemmCall& c, const Exec& e) noexcept {
  if (!avx512_vnni_supported()) {
    gemm_int8_portable(c, e);
    return;
  }
  if (!int8_applies(c)) return;
  const int mblocks = (c.m + kVnniRows - 1) / kVnniRows;
  parallel_ranges(
      mblocks, e.threads, [&](int b0, int b1) { row_blocks(c, b0, b1); },
      static_cast<long>(c.m) * c.b->k * c.b->panels * kPanel);
}

bool int8_detail::quantize_avx512(const float* src, long n, float inv_scale, int zero,
                                  std::uint8_t* dst) {
  if (!__builtin_cpu_supports("avx512f") || !__builtin_cpu_supports("avx512bw") ||
      !__builtin_cpu_supports("avx512vl"))
    return false;
  quantize_rows(src, n, inv_scale, zero, dst);
  return true;
}

#else

bool avx512_vnni_supported() noexcept { return false; }
void gemm_int8_avx512(const Int8GemmCall& call, const Exec& exec) noexcept {
  gemm_int8_portable(call, exec);
}
bool int8_detail::quantize_avx512(const float*, long, float, int, std::uint8_t*) { return false; }

#endif

}  // namespace occwm::kernels
