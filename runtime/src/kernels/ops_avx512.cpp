#include "kernels/ops_avx512.h"

#include <algorithm>
#include <cmath>

#include "kernels/fast_math.h"
#include "kernels/label_conv.h"
#include "kernels/limits.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

namespace occwm::kernels::avx512 {
namespace {

#define OCCWM_AVX512 __attribute__((target("avx512f")))

// Sixteen voxels starting at `f` (dim floats each, contiguous): labels of the first `count`.
OCCWM_AVX512 inline void classify_block(const float* f, int count, int dim, int classes,
                                        const float* weight, const float* bias,
                                        std::uint8_t* labels) {
  const __mmask16 live = static_cast<__mmask16>((1u << count) - 1u);
  const __m512i lane_offset =
      _mm512_mullo_epi32(_mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0),
                         _mm512_set1_epi32(dim));
  // The features of the block transposed (dimension d of the 16 voxels in one register), in a
  // small stack array: dim is a model parameter, up to what the tokenizer allows per voxel.
  constexpr int kMaxDim = 64;
  __m512 fd[kMaxDim];
  for (int d = 0; d < dim; ++d) {
    fd[d] = _mm512_mask_i32gather_ps(_mm512_setzero_ps(), live, lane_offset, f + d, 4);
  }
  __m512 best = _mm512_setzero_ps();
  __m512i best_k = _mm512_setzero_si512();
  for (int k = 0; k < classes; ++k) {
    const float* w = weight + k * dim;
    // bias + w0 f0 + w1 f1 + ..., each product rounded, then each sum: the portable order.
    __m512 s = _mm512_set1_ps(bias[k]);
    for (int d = 0; d < dim; ++d) s = _mm512_add_ps(s, _mm512_mul_ps(_mm512_set1_ps(w[d]), fd[d]));
    if (k == 0) {
      best = s;
      continue;
    }
    // Strictly greater (ordered): the lowest class wins a tie, NaN never wins, as in the loop.
    const __mmask16 up = _mm512_cmp_ps_mask(s, best, _CMP_GT_OQ);
    best = _mm512_mask_mov_ps(best, up, s);
    best_k = _mm512_mask_mov_epi32(best_k, up, _mm512_set1_epi32(k));
  }
  _mm512_mask_cvtepi32_storeu_epi8(labels, live, best_k);
}

}  // namespace

OCCWM_AVX512 bool classify_labels(int c0, int c1, int depth, int dim, int classes,
                                  const float* features, long stride, const float* weight,
                                  const float* bias, std::uint8_t* labels) noexcept {
  if (stride != static_cast<long>(depth) * dim || dim < 1 || dim > 64 || classes < 1 ||
      classes > kMaxClasses) {
    return false;
  }
  const long v0 = static_cast<long>(c0) * depth, v1 = static_cast<long>(c1) * depth;
  for (long v = v0; v < v1; v += 16) {
    const int count = static_cast<int>(std::min<long>(16, v1 - v));
    classify_block(features + v * dim, count, dim, classes, weight, bias, labels + v);
  }
  return true;
}

// The 16 lane sums of p[0..16) as one vector (lane l = the sum of p[l]): pairs of rows combined
// by 32-bit, then 64-bit unpacks, then 128-bit lane shuffles, 15 adds in all instead of 16
// horizontal reductions. The masked forms: GCC 12 reports -Wmaybe-uninitialized on the
// "undefined" source operand of the plain unpacks and _mm512_shuffle_f32x4.
OCCWM_AVX512 inline __m512 lane_sums16(const __m512* p) {
  __m512 u[8], w[4], y[2];
  for (int i = 0; i < 8; ++i)
    u[i] = _mm512_add_ps(_mm512_mask_unpacklo_ps(p[2 * i], 0xFFFF, p[2 * i], p[2 * i + 1]),
                         _mm512_mask_unpackhi_ps(p[2 * i], 0xFFFF, p[2 * i], p[2 * i + 1]));
  for (int i = 0; i < 4; ++i) {
    const __m512d a = _mm512_castps_pd(u[2 * i]), b = _mm512_castps_pd(u[2 * i + 1]);
    w[i] = _mm512_add_ps(_mm512_castpd_ps(_mm512_mask_unpacklo_pd(a, 0xFF, a, b)),
                         _mm512_castpd_ps(_mm512_mask_unpackhi_pd(a, 0xFF, a, b)));
  }
  // w[i]: rows 4i..4i+3 in every 128-bit lane, each lane a quarter of the sum
  for (int i = 0; i < 2; ++i)
    y[i] = _mm512_add_ps(_mm512_mask_shuffle_f32x4(w[2 * i], 0xFFFF, w[2 * i], w[2 * i + 1], 0x88),
                         _mm512_mask_shuffle_f32x4(w[2 * i], 0xFFFF, w[2 * i], w[2 * i + 1], 0xDD));
  return _mm512_add_ps(_mm512_mask_shuffle_f32x4(y[0], 0xFFFF, y[0], y[1], 0x88),
                       _mm512_mask_shuffle_f32x4(y[0], 0xFFFF, y[0], y[1], 0xDD));
}

// exp_fast (fast_math.h) on 16 lanes: the scalar function in a loop the compiler vectorises
// (the same operations, this file is built without FMA contraction).
OCCWM_AVX512 inline __m512 exp_fast16(__m512 x) {
  alignas(64) float v[16];
  _mm512_store_ps(v, x);
  for (float& e : v) e = exp_fast(e);
  return _mm512_load_ps(v);
}

// K and V rows come from the window's ring slots, mostly not in cache: software prefetch 4 KB
// ahead in the same run (a microbenchmark over 8 layers of caches: 0.30 -> 0.19 ms per call for
// 900 cells x 2 heads x 16 frames; 2 KB and 16 KB ahead were slower). An address past the end of
// the run is only a hint (prefetches never fault); it is formed as an integer.
OCCWM_AVX512 inline void prefetch_ahead(const float* p) {
  constexpr std::uintptr_t kAhead = 4096;
  _mm_prefetch(reinterpret_cast<const char*>(reinterpret_cast<std::uintptr_t>(p) + kAhead),
               _MM_HINT_T0);
}

// The (cell, head) pairs of [c0, c1) in blocks, frame-major: each frame's K (then V) rows of the
// block are read once, one contiguous run (the caches of a window outgrow the L2; per-cell
// streams over the frames left the kernel waiting on memory). Scores of 16 pairs at a time
// (lane_sums16), kept [frame][pair] so that the softmax over the frames runs down the columns
// with the pairs in the lanes; the sums over the frames keep their order.
OCCWM_AVX512 bool cell_attention(int c0, int c1, int heads, int head_dim, const float* q,
                                 const float* const* keys, const float* const* values, int n,
                                 const float* slopes, float* out) noexcept {
  constexpr int kMaxChunks = 16;      // head_dim <= 256
  constexpr int kScoreFloats = 4096;  // the block's scores, [frame][pair], 16 KB of stack
  if (head_dim % 16 != 0 || head_dim > 16 * kMaxChunks || n < 1 || n > kMaxAttentionKeys ||
      16 * n > kScoreFloats) {
    return false;
  }
  const int chunks = head_dim / 16;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(head_dim)));
  const int block = kScoreFloats / n / 16 * 16;  // pairs per block, a multiple of 16
  const long p0 = static_cast<long>(c0) * heads, p1 = static_cast<long>(c1) * heads;
  alignas(64) float sc[kScoreFloats];
  alignas(64) float slope[kScoreFloats];  // per pair of the block
  for (long b0 = p0; b0 < p1; b0 += block) {
    const long b1 = std::min(p1, b0 + block);
    // Scores, frame by frame, 16 pairs at a time; lanes past b1 hold zeros.
    for (long pr = b0; pr < b0 + (b1 - b0 + 15) / 16 * 16; ++pr)
      slope[pr - b0] = pr < b1 ? slopes[pr % heads] : 0.0f;
    for (int j = 0; j < n; ++j) {
      const float* kj = keys[j];
      const __m512 dist = _mm512_set1_ps(static_cast<float>(n - 1 - j));
      for (long g = b0; g < b1; g += 16) {
        const int live = static_cast<int>(std::min<long>(16, b1 - g));
        __m512 prod[16];
        for (int l = 0; l < 16; ++l) {
          if (l >= live) {
            prod[l] = _mm512_setzero_ps();
            continue;
          }
          const long off = (g + l) * head_dim;
          for (int c = 0; c < chunks; ++c) prefetch_ahead(kj + off + 16 * c);
          __m512 acc = _mm512_mul_ps(_mm512_loadu_ps(q + off), _mm512_loadu_ps(kj + off));
          for (int c = 1; c < chunks; ++c) {
            acc = _mm512_fmadd_ps(_mm512_loadu_ps(q + off + 16 * c),
                                  _mm512_loadu_ps(kj + off + 16 * c), acc);
          }
          prod[l] = acc;
        }
        const __m512 sl = _mm512_load_ps(slope + (g - b0));
        _mm512_store_ps(sc + j * block + (g - b0),
                        _mm512_sub_ps(_mm512_mul_ps(lane_sums16(prod), _mm512_set1_ps(scale)),
                                      _mm512_mul_ps(sl, dist)));
      }
    }
    // Softmax over the frames, the pairs in the lanes: the weights replace the scores.
    for (long g = b0; g < b1; g += 16) {
      float* col = sc + (g - b0);
      __m512 mx = _mm512_set1_ps(-INFINITY);
      for (int j = 0; j < n; ++j)
        mx = _mm512_mask_max_ps(mx, 0xFFFF, mx, _mm512_load_ps(col + j * block));
      __m512 sum = _mm512_setzero_ps();
      for (int j = 0; j < n; ++j) {
        const __m512 e = exp_fast16(_mm512_sub_ps(_mm512_load_ps(col + j * block), mx));
        _mm512_store_ps(col + j * block, e);
        sum = _mm512_add_ps(sum, e);
      }
      const __m512 inv = _mm512_div_ps(_mm512_set1_ps(1.0f), sum);
      for (int j = 0; j < n; ++j)
        _mm512_store_ps(col + j * block, _mm512_mul_ps(_mm512_load_ps(col + j * block), inv));
    }
    // out = sum_j w_j v_j, frame by frame.
    for (long o = b0 * head_dim; o < b1 * head_dim; o += 16)
      _mm512_storeu_ps(out + o, _mm512_setzero_ps());
    for (int j = 0; j < n; ++j) {
      const float* vj = values[j];
      const float* wj = sc + j * block;
      for (long pr = b0; pr < b1; ++pr) {
        const long off = pr * head_dim;
        for (int c = 0; c < chunks; ++c) prefetch_ahead(vj + off + 16 * c);
        const __m512 w = _mm512_set1_ps(wj[pr - b0]);
        for (int c = 0; c < chunks; ++c) {
          float* o = out + off + 16 * c;
          _mm512_storeu_ps(
              o, _mm512_fmadd_ps(w, _mm512_loadu_ps(vj + off + 16 * c), _mm512_loadu_ps(o)));
        }
      }
    }
  }
  return true;
}

OCCWM_AVX512 bool best_in_rows(int r0, int r1, int n, const float* scores, bool max,
                               std::int32_t* out, int* nan_rows) noexcept {
  if (n < 16 || n % 16 != 0) return false;
  const __m512i lanes = _mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
  int nans = 0;
  for (int r = r0; r < r1; ++r) {
    const float* s = scores + static_cast<long>(r) * n;
    __m512 best = _mm512_loadu_ps(s);
    __m512i at = lanes;
    __mmask16 nan = _mm512_cmp_ps_mask(best, best, _CMP_UNORD_Q);
    for (int j = 16; j < n; j += 16) {
      const __m512 v = _mm512_loadu_ps(s + j);
      // The comparison predicate must be an immediate: one branch per direction.
      const __mmask16 up =
          max ? _mm512_cmp_ps_mask(v, best, _CMP_GT_OQ) : _mm512_cmp_ps_mask(v, best, _CMP_LT_OQ);
      best = _mm512_mask_mov_ps(best, up, v);
      at = _mm512_mask_mov_epi32(at, up, _mm512_add_epi32(lanes, _mm512_set1_epi32(j)));
      nan = static_cast<__mmask16>(nan | _mm512_cmp_ps_mask(v, v, _CMP_UNORD_Q));
    }
    if (nan) {
      out[r] = -1;
      ++nans;
      continue;
    }
    alignas(64) float bv[16];
    alignas(64) std::int32_t bi[16];
    _mm512_store_ps(bv, best);
    _mm512_store_si512(bi, at);
    int k = 0;
    for (int l = 1; l < 16; ++l) {
      const bool better = max ? bv[l] > bv[k] : bv[l] < bv[k];
      if (better || (bv[l] == bv[k] && bi[l] < bi[k])) k = l;
    }
    out[r] = bi[k];
  }
  *nan_rows = nans;
  return true;
}

namespace {

// One output pixel per iteration: NV registers of 16 output channels.
template <int NV>
OCCWM_AVX512 void label_conv_pixels(const LabelConv& c, int x0, int x1, const std::uint16_t* runs,
                                    const std::uint16_t* counts, const FeatureMap& out) {
  constexpr int kCout = NV * 16;
  const int half = c.k / 2;
  const long tap_floats = static_cast<long>(c.rows) * (c.depth + 1) * kCout;
  __m512 bias[NV];
  for (int v = 0; v < NV; ++v) bias[v] = _mm512_loadu_ps(c.bias.data() + 16 * v);
  for (int x = x0; x < x1; ++x) {
    for (int y = 0; y < out.w; ++y) {
      __m512 acc[NV];
      for (int v = 0; v < NV; ++v) acc[v] = bias[v];
      for (int i = 0; i < c.k; ++i) {
        const int sx = x + i - half;
        if (sx < 0 || sx >= out.h) continue;
        for (int l = 0; l < c.k; ++l) {
          const int sy = y + l - half;
          if (sy < 0 || sy >= out.w) continue;
          const long pixel = static_cast<long>(sx) * out.w + sy;
          const float* tab = c.prefix.data() + (i * c.k + l) * tap_floats;
          const std::uint16_t* run = runs + pixel * c.depth * 2;
          const int n = counts[pixel];
          for (int q = 0; q < n; ++q) {
            const float* end = tab + static_cast<long>(run[2 * q]) * kCout;
            for (int v = 0; v < NV; ++v)
              acc[v] = _mm512_add_ps(acc[v], _mm512_loadu_ps(end + 16 * v));
            if (run[2 * q + 1] == kLabelConvNoStart) continue;
            const float* start = tab + static_cast<long>(run[2 * q + 1]) * kCout;
            for (int v = 0; v < NV; ++v)
              acc[v] = _mm512_sub_ps(acc[v], _mm512_loadu_ps(start + 16 * v));
          }
        }
      }
      float* o = out.at(x, y);
      for (int v = 0; v < NV; ++v) _mm512_storeu_ps(o + 16 * v, acc[v]);
    }
  }
}

}  // namespace

bool label_conv_rows(const LabelConv& c, int x0, int x1, const std::uint16_t* runs,
                     const std::uint16_t* counts, const FeatureMap& out) noexcept {
  if (c.cout % 16 != 0) return false;
  switch (c.cout / 16) {
    case 1:
      label_conv_pixels<1>(c, x0, x1, runs, counts, out);
      return true;
    case 2:
      label_conv_pixels<2>(c, x0, x1, runs, counts, out);
      return true;
    case 3:
      label_conv_pixels<3>(c, x0, x1, runs, counts, out);
      return true;
    case 4:
      label_conv_pixels<4>(c, x0, x1, runs, counts, out);
      return true;
    case 6:
      label_conv_pixels<6>(c, x0, x1, runs, counts, out);
      return true;
    case 8:
      label_conv_pixels<8>(c, x0, x1, runs, counts, out);
      return true;
    default:
      return false;
  }
}

#undef OCCWM_AVX512

}  // namespace occwm::kernels::avx512

#else

namespace occwm::kernels::avx512 {

bool classify_labels(int, int, int, int, int, const float*, long, const float*, const float*,
                     std::uint8_t*) noexcept {
  return false;
}

bool cell_attention(int, int, int, int, const float*, const float* const*, const float* const*, int,
                    const float*, float*) noexcept {
  return false;
}

bool best_in_rows(int, int, int, const float*, bool, std::int32_t*, int*) noexcept { return false; }

bool label_conv_rows(const LabelConv&, int, int, const std::uint16_t*, const std::uint16_t*,
                     const FeatureMap&) noexcept {
  return false;
}

}  // namespace occwm::kernels::avx512

#endif
