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

// The sum of the 16 lanes. The masked forms: GCC 12 reports -Wmaybe-uninitialized on the
// "undefined" source operand of _mm512_reduce_add_ps, _mm512_shuffle_f32x4 and
// _mm512_castps512_ps128.
OCCWM_AVX512 inline float lane_sum(__m512 v) {
  v = _mm512_add_ps(v, _mm512_mask_shuffle_f32x4(v, 0xFFFF, v, v, _MM_SHUFFLE(1, 0, 3, 2)));
  v = _mm512_add_ps(v, _mm512_mask_shuffle_f32x4(v, 0xFFFF, v, v, _MM_SHUFFLE(2, 3, 0, 1)));
  __m128 x = _mm512_mask_extractf32x4_ps(_mm_setzero_ps(), 0xF, v, 0);
  x = _mm_add_ps(x, _mm_movehl_ps(x, x));
  x = _mm_add_ss(x, _mm_shuffle_ps(x, x, 1));
  return _mm_cvtss_f32(x);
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

// Frame-major over a block of cells: the K (then V) rows of the block are read frame after frame,
// one contiguous run each, instead of 2n interleaved streams per cell (the caches of a window
// outgrow the L2 and those streams left the kernel waiting on memory). The sums over the frames
// keep their order, so the result is the cell-major loop's.
OCCWM_AVX512 bool cell_attention(int c0, int c1, int heads, int head_dim, const float* q,
                                 const float* const* keys, const float* const* values, int n,
                                 const float* slopes, float* out) noexcept {
  constexpr int kMaxChunks = 16;      // head_dim <= 256
  constexpr int kScoreFloats = 4096;  // the block's scores, [cell][head][frame], 16 KB of stack
  const int per_cell = heads * n;
  if (head_dim % 16 != 0 || head_dim > 16 * kMaxChunks || n < 1 || n > kMaxAttentionKeys ||
      per_cell > kScoreFloats) {
    return false;
  }
  const int dim = heads * head_dim, chunks = head_dim / 16;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(head_dim)));
  const int block = kScoreFloats / per_cell;
  alignas(64) float sc[kScoreFloats];
  for (int b0 = c0; b0 < c1; b0 += block) {
    const int b1 = std::min(c1, b0 + block);
    // Scores, frame by frame.
    for (int j = 0; j < n; ++j) {
      const float* kj = keys[j];
      for (int cell = b0; cell < b1; ++cell) {
        for (int h = 0; h < heads; ++h) {
          const long off = static_cast<long>(cell) * dim + static_cast<long>(h) * head_dim;
          __m512 acc = _mm512_mul_ps(_mm512_loadu_ps(q + off), _mm512_loadu_ps(kj + off));
          for (int c = 1; c < chunks; ++c) {
            acc = _mm512_fmadd_ps(_mm512_loadu_ps(q + off + 16 * c),
                                  _mm512_loadu_ps(kj + off + 16 * c), acc);
          }
          sc[(cell - b0) * per_cell + h * n + j] =
              lane_sum(acc) * scale - slopes[h] * static_cast<float>(n - 1 - j);
        }
      }
    }
    // Softmax over the frames of each (cell, head): the weights replace the scores.
    for (int r = 0; r < (b1 - b0) * heads; ++r) {
      float* p = sc + r * n;
      float mx = -INFINITY;
      for (int j = 0; j < n; ++j) mx = std::max(mx, p[j]);
      for (int j = 0; j < n; ++j) p[j] = exp_fast(p[j] - mx);
      float sum = 0.0f;
      for (int j = 0; j < n; ++j) sum += p[j];
      const float inv = 1.0f / sum;
      for (int j = 0; j < n; ++j) p[j] *= inv;
    }
    // out = sum_j w_j v_j, frame by frame.
    const long o0 = static_cast<long>(b0) * dim, o1 = static_cast<long>(b1) * dim;
    for (long o = o0; o < o1; o += 16) _mm512_storeu_ps(out + o, _mm512_setzero_ps());
    for (int j = 0; j < n; ++j) {
      const float* vj = values[j];
      for (int cell = b0; cell < b1; ++cell) {
        for (int h = 0; h < heads; ++h) {
          const long off = static_cast<long>(cell) * dim + static_cast<long>(h) * head_dim;
          const __m512 w = _mm512_set1_ps(sc[(cell - b0) * per_cell + h * n + j]);
          for (int c = 0; c < chunks; ++c) {
            float* o = out + off + 16 * c;
            _mm512_storeu_ps(
                o, _mm512_fmadd_ps(w, _mm512_loadu_ps(vj + off + 16 * c), _mm512_loadu_ps(o)));
          }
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
