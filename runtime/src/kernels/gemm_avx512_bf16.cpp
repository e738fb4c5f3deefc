// AVX512_BF16 segmented GEMM: 8 rows x 32 columns per tile (16 zmm fp32 accumulators), each
// vdpbf16ps one K pair of 16 columns. A tile's A rows are rounded to bf16 once per K block
// into a stack buffer (row-major, the pairs adjacent) and reused by every column panel; B
// comes packed at load (PackedMatrix::bf16). Only the functions that use the instructions carry
// the target attribute; selected at run time when the CPU reports avx512bf16.
#include <algorithm>
#include <cstring>

#include "kernels/bf16.h"
#include "kernels/gemm_driver.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

#include "kernels/gemm_avx512_tile.h"
#define OCCWM_HAVE_AVX512_BF16_KERNEL 1
#endif

namespace occwm::kernels {

#if defined(OCCWM_HAVE_AVX512_BF16_KERNEL)

bool avx512_bf16_supported() noexcept {
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bf16");
}

namespace {

constexpr int kBf16Rows = 8;
// The longest K block, in bf16 values per row: kblock_segments() gives at most 512 or one
// segment, and bf16_applies() bounds a segment at kMaxBf16SegLen.
constexpr int kMaxBlock = kMaxBf16SegLen > 512 ? kMaxBf16SegLen : 512;

#define OCCWM_AVX512_BF16 __attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16,fma")))

// Reinterprets 32 bf16 (as loaded or broadcast) for the dot-product instruction.
OCCWM_AVX512_BF16 inline __m512bh as_bf16x32(__m512i v) {
  __m512bh r;
  std::memcpy(&r, &v, sizeof r);
  return r;
}

// len floats at src -> len bf16 at dst (len even), rounded to nearest even.
OCCWM_AVX512_BF16 void to_bf16_row(const float* src, int len, std::uint16_t* dst) {
  int i = 0;
  for (; i + 32 <= len; i += 32) {
    const __m512bh v = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(src + i + 16), _mm512_loadu_ps(src + i));
    std::memcpy(dst + i, &v, sizeof v);
  }
  for (; i < len; i += 16) {
    const int n = std::min(16, len - i);
    const __mmask16 m = static_cast<__mmask16>((1u << n) - 1u);
    const __m256bh v = _mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(m, src + i));
    __m256i bits;
    std::memcpy(&bits, &v, sizeof bits);
    _mm256_mask_storeu_epi16(dst + i, m, bits);
  }
}

// Rows [m0, m0 + MR) over segments [s0, s1). Row i's bf16 A values of segment s: from the
// call's pre-rounded copy (seg16[s] + aoff[i]) when it has one, else from the tile's buffer ap
// (row-major, `astride` per row, the K block's segments one after the other).
template <int MR>
OCCWM_AVX512_BF16 void tile(const GemmCall& c, const std::uint16_t* ap, int astride,
                            const long* aoff, int m0, int p, int s0, int s1, bool first,
                            bool last) {
  avx512_tile::Tile<MR> t;
  avx512_tile::begin(c, m0, p, first, t);
  const int pairs = c.seg_len / 2;
  const std::uint16_t* bp = c.b->bf16 + static_cast<long>(p) * c.b->k * kPanel +
                            static_cast<long>(s0) * c.seg_len * kPanel;
  for (int s = s0; s < s1; ++s) {
    const std::uint16_t* arow[MR];
    for (int i = 0; i < MR; ++i) {
      arow[i] = c.seg16
                    ? c.seg16[s] + aoff[i]
                    : ap + static_cast<long>(i) * astride + static_cast<long>(s - s0) * c.seg_len;
    }
    for (int r = 0; r < pairs; ++r, bp += 2 * kPanel) {
      const __m512bh w0 = as_bf16x32(_mm512_loadu_si512(bp));
      const __m512bh w1 = as_bf16x32(_mm512_loadu_si512(bp + kPanel));
#pragma GCC unroll 8
      for (int i = 0; i < MR; ++i) {
        std::int32_t pair;
        std::memcpy(&pair, arow[i] + 2 * r, sizeof pair);
        const __m512bh av = as_bf16x32(_mm512_set1_epi32(pair));
        t.acc[i][0] = _mm512_dpbf16_ps(t.acc[i][0], av, w0);
        t.acc[i][1] = _mm512_dpbf16_ps(t.acc[i][1], av, w1);
      }
    }
  }
  avx512_tile::end(c, last, t);
}

// Row blocks [b0, b1) of the call (one thread's share): per K block, a tile's A rows are
// rounded into the stack buffer (inlined here, in the target's code) unless the call brings
// them rounded (seg16), then every panel's tile.
OCCWM_AVX512_BF16 void row_blocks(const GemmCall& c, int b0, int b1) {
  alignas(64) std::uint16_t ap[kBf16Rows * kMaxBlock];
  const int kb = detail::kblock_segments(c.seg_len);
  for (int s0 = 0; s0 < c.nseg; s0 += kb) {
    const int s1 = std::min(c.nseg, s0 + kb);
    const int astride = (s1 - s0) * c.seg_len;
    const bool first = s0 == 0, last = s1 == c.nseg;
    for (int mb = b0; mb < b1; ++mb) {
      const int m0 = mb * kBf16Rows;
      const int rows = std::min(kBf16Rows, c.m - m0);
      long aoff[kBf16Rows] = {};
      for (int i = 0; i < rows; ++i) {
        aoff[i] = c.a.offset(m0 + i);
        if (c.seg16) continue;
        std::uint16_t* dst = ap + static_cast<long>(i) * astride;
        for (int s = s0; s < s1; ++s, dst += c.seg_len)
          to_bf16_row(c.seg[s] + aoff[i], c.seg_len, dst);
      }
      if (rows == kBf16Rows) {
        for (int p = 0; p < c.b->panels; ++p)
          tile<kBf16Rows>(c, ap, astride, aoff, m0, p, s0, s1, first, last);
      } else {
        detail::with_rows<kBf16Rows - 1>(rows, [&](auto r) {
          for (int p = 0; p < c.b->panels; ++p)
            tile<decltype(r)::value>(c, ap, astride, aoff, m0, p, s0, s1, first, last);
        });
      }
    }
  }
}

OCCWM_AVX512_BF16 void round_rows(const float* src, long n, std::uint16_t* dst) {
  long i = 0;
  for (; i + 32 <= n; i += 32) {
    const __m512bh v = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(src + i + 16), _mm512_loadu_ps(src + i));
    std::memcpy(dst + i, &v, sizeof v);
  }
  for (; i < n; ++i) dst[i] = to_bf16(src[i]);
}

}  // namespace

void gemm_avx512_bf16(const GemmCall& c, const Exec& e) noexcept {
  if (!avx512_bf16_supported()) {
    gemm_bf16_portable(c, e);
    return;
  }
  if (c.m <= 0 || c.b == nullptr || c.b->panels <= 0) return;
  const int mblocks = (c.m + kBf16Rows - 1) / kBf16Rows;
  parallel_ranges(mblocks, e.threads, [&](int b0, int b1) { row_blocks(c, b0, b1); });
}

#else

bool avx512_bf16_supported() noexcept { return false; }
void gemm_avx512_bf16(const GemmCall& call, const Exec& exec) noexcept {
  gemm_bf16_portable(call, exec);
}

#endif

// One definition for every build: the AVX512_BF16 body where this file has it and the CPU runs
// it, bf16.h's to_bf16 (the same bits) otherwise.
void round_to_bf16(const float* src, long n, std::uint16_t* dst, const Exec& e) noexcept {
  constexpr long kChunk = 8192;
  [[maybe_unused]] const bool fast = e.isa == Isa::kAvx512 && avx512_bf16_supported();
  const int chunks = static_cast<int>((n + kChunk - 1) / kChunk);
  parallel_ranges(
      chunks, e.threads,
      [&](int c0, int c1) {
        const long i0 = c0 * kChunk, i1 = std::min(n, c1 * kChunk);
#if defined(OCCWM_HAVE_AVX512_BF16_KERNEL)
        if (fast) {
          round_rows(src + i0, i1 - i0, dst + i0);
          return;
        }
#endif
        for (long i = i0; i < i1; ++i) dst[i] = to_bf16(src[i]);
      },
      n);
}

}  // namespace occwm::kernels
