#include "kernels/aligned_avx512.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace occwm::kernels::avx512 {
namespace {

using aligned_detail::kLanes;

#define OCCWM_AVX512 __attribute__((target("avx512f")))

// GCC 12 reports -Wmaybe-uninitialized on the "undefined" source operand of the unmasked forms
// of some intrinsics: the masked forms with every lane selected are used instead.
constexpr __mmask8 kAll8 = 0xFF;

OCCWM_AVX512 void votes(const GeoSource* src, int count, const AlignedShape& s, int x, int y,
                        int z0, int lanes, double (*acc)[kLanes], float (*newest)[kLanes]) {
  const int sy = s.nz, sx = s.ny * s.nz;
  const int n[3] = {s.nx, s.ny, s.nz};
  const int outside_code = s.classes + 1;
  const __mmask8 live = static_cast<__mmask8>((1u << lanes) - 1u);
  const double cx = x + 0.5, cy = y + 0.5;
  // z + 0.5 per lane (small integers and halves: exact).
  const __m512d cz = _mm512_add_pd(_mm512_set1_pd(z0 + 0.5), _mm512_set_pd(7, 6, 5, 4, 3, 2, 1, 0));
  const __m512d zero = _mm512_setzero_pd(), one = _mm512_set1_pd(1.0), half = _mm512_set1_pd(0.5);
  const __m512d lo = _mm512_set1_pd(-2.0);
  const __m512i izero = _mm512_setzero_si512(), three = _mm512_set1_epi32(3);
  const __m512i unknown = _mm512_set1_epi32(s.unknown), unknown_code = _mm512_set1_epi32(s.classes);
  const __m512i outside_v = _mm512_set1_epi32(outside_code), byte = _mm512_set1_epi32(0xff);
  const __m512i one64 = _mm512_set1_epi64(1);
  const __m512i lane_index = _mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
  for (int i = 0; i < count; ++i) {
    const GeoWarp& w = src[i].warp;
    const std::uint8_t* labels = src[i].labels;
    __m512d g[3], w1[3];
    // Per axis and corner offset d (0, 1): that corner coordinate inside the grid.
    __mmask8 in_axis[3][2];
    __mmask8 outside = 0;
    for (int a = 0; a < 3; ++a) {
      // q = ((r0 cx + r1 cy) + t) + r2 cz; u = q - 0.5, f = floor(u), w1 = u - f and
      // u0 = grid_index(f) = f > -2 ? (f < n + 1 ? f : n + 1) : -2 (NaN: -2).
      const double base = (w.r[a][0] * cx + w.r[a][1] * cy) + w.t[a];
      const __m512d q =
          _mm512_add_pd(_mm512_set1_pd(base), _mm512_mul_pd(_mm512_set1_pd(w.r[a][2]), cz));
      const __m512d u = _mm512_sub_pd(q, half);
      const __m512d f =
          _mm512_mask_roundscale_pd(zero, kAll8, u, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
      w1[a] = _mm512_sub_pd(u, f);
      const __m512d hi = _mm512_set1_pd(static_cast<double>(n[a]) + 1.0);
      const __mmask8 gt = _mm512_cmp_pd_mask(f, lo, _CMP_GT_OQ);
      const __mmask8 lt = _mm512_cmp_pd_mask(f, hi, _CMP_LT_OQ);
      g[a] = _mm512_mask_blend_pd(gt, lo, _mm512_mask_blend_pd(lt, hi, f));
      const __m512d last = _mm512_set1_pd(static_cast<double>(n[a]) - 1.0);
      in_axis[a][0] =
          _mm512_cmp_pd_mask(g[a], zero, _CMP_GE_OQ) & _mm512_cmp_pd_mask(g[a], last, _CMP_LE_OQ);
      const __m512d g1 = _mm512_add_pd(g[a], one);
      in_axis[a][1] =
          _mm512_cmp_pd_mask(g1, zero, _CMP_GE_OQ) & _mm512_cmp_pd_mask(g1, last, _CMP_LE_OQ);
      outside = static_cast<__mmask8>(outside | ~(in_axis[a][0] | in_axis[a][1]));
    }
    // Every corner outside the grid: the histogram is the outside code's 1 (as the uniform case
    // of add_histogram; the weights of a far or non-finite point are not used).
    outside = static_cast<__mmask8>(outside & live);
    const __mmask8 near = static_cast<__mmask8>(live & ~outside);
    if (near != 0) {
      // The corners' codes (outside corners: the outside code) and weights in (dx, dy, dz)
      // order. A code is a 32-bit gather ending at its byte (flat index - 3, the byte on top),
      // or starting at it for the grid's first three voxels.
      const __m512d flat = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(g[0], _mm512_set1_pd(sx)),
                                                       _mm512_mul_pd(g[1], _mm512_set1_pd(sy))),
                                         g[2]);
      const __m512i base = _mm512_mask_inserti64x4(
          izero, 0xFF, izero, _mm512_mask_cvttpd_epi32(_mm256_setzero_si256(), near, flat), 0);
      // A column that maps to a column (no tilt between the grids, the usual case): every lane
      // inside, corner (0, 0, 0) of lane l at flat index b0 + l, so each corner's codes are
      // eight consecutive bytes instead of a gather.
      alignas(64) std::int32_t base_at[16];
      _mm512_store_si512(base_at, base);
      const int b0 = base_at[0];
      __mmask8 all_in = live;
      for (int a = 0; a < 3; ++a) all_in &= static_cast<__mmask8>(in_axis[a][0] & in_axis[a][1]);
      const bool contiguous =
          near == live && all_in == live &&
          (_mm512_mask_cmpeq_epi32_mask(
               live, base, _mm512_add_epi32(_mm512_set1_epi32(b0), lane_index)) == live);
      std::uint64_t run[8] = {};  // contiguous: corner c's bytes, lane l in byte l
      if (contiguous) {
        const std::uint64_t lane_bytes = lanes == kLanes ? ~0ULL : (1ULL << (8 * lanes)) - 1;
        bool same = true;
        for (int c = 0; c < 8; ++c) {
          const std::uint8_t* at = labels + b0 + (c >> 2) * sx + ((c >> 1) & 1) * sy + (c & 1);
          if (lanes == kLanes)
            std::memcpy(&run[c], at, 8);
          else
            for (int l = 0; l < lanes; ++l) run[c] |= static_cast<std::uint64_t>(at[l]) << (8 * l);
          same = same &&
                 (run[c] & lane_bytes) == ((run[0] & 0xFF) * 0x0101010101010101ULL & lane_bytes);
        }
        if (same) {
          // One code at every corner of every lane (open space, walls, unknown): add_histogram's
          // uniform case, the code's 1.
          const int b = static_cast<int>(run[0] & 0xFF);
          const int k = b == s.unknown ? s.classes : b;
          const __m512d a = _mm512_load_pd(acc[k]);
          _mm512_store_pd(acc[k], _mm512_mask_add_pd(a, live, a, one));
          if (i == 0)
            for (int l = 0; l < lanes; ++l) newest[k][l] = 1.0f;
          continue;
        }
      }
      __m512i code[8];
      __m512d wt[8];
      __m512i present = _mm512_setzero_si512();
      int c = 0;
      for (int dx = 0; dx < 2; ++dx)
        for (int dy = 0; dy < 2; ++dy)
          for (int dz = 0; dz < 2; ++dz, ++c) {
            const __mmask16 in =
                static_cast<__mmask16>(near & in_axis[0][dx] & in_axis[1][dy] & in_axis[2][dz]);
            __m512i v;
            if (contiguous) {
              v = _mm512_mask_cvtepu8_epi32(izero, 0xFFFF,
                                            _mm_cvtsi64_si128(static_cast<long long>(run[c])));
            } else {
              const __m512i idx = _mm512_add_epi32(base, _mm512_set1_epi32(dx * sx + dy * sy + dz));
              const __mmask16 top = _mm512_mask_cmpge_epi32_mask(in, idx, three);
              v = _mm512_mask_srli_epi32(
                  izero, 0xFFFF,
                  _mm512_mask_i32gather_epi32(izero, top, _mm512_sub_epi32(idx, three), labels, 1),
                  24);
              const __mmask16 start = static_cast<__mmask16>(in & ~top);
              if (start != 0)
                v = _mm512_mask_and_epi32(
                    v, start, _mm512_mask_i32gather_epi32(izero, start, idx, labels, 1), byte);
            }
            v = _mm512_mask_mov_epi32(v, _mm512_cmpeq_epi32_mask(v, unknown), unknown_code);
            code[c] = _mm512_mask_mov_epi32(outside_v, in, v);
            const __m512d wx = dx ? w1[0] : _mm512_sub_pd(one, w1[0]);
            const __m512d wy = dy ? w1[1] : _mm512_sub_pd(one, w1[1]);
            const __m512d wz = dz ? w1[2] : _mm512_sub_pd(one, w1[2]);
            wt[c] = _mm512_mul_pd(_mm512_mul_pd(wx, wy), wz);
            // The codes any near lane holds, as bits of 64-bit lanes.
            const __m512i c64 = _mm512_mask_cvtepi32_epi64(
                izero, 0xFF,
                _mm512_mask_extracti64x4_epi64(_mm256_setzero_si256(), 0xF, code[c], 0));
            present = _mm512_mask_or_epi64(present, near, present,
                                           _mm512_mask_sllv_epi64(izero, 0xFF, one64, c64));
          }
      alignas(64) std::uint64_t bits[kLanes];
      _mm512_store_si512(bits, present);
      std::uint64_t codes_present = 0;
      for (int l = 0; l < kLanes; ++l) codes_present |= bits[l];
      while (codes_present != 0) {
        const int k = __builtin_ctzll(codes_present);
        codes_present &= codes_present - 1;
        // hist_k in double over the corners in order, +0 where a lane lacks k; rounded to float.
        const __m512i kv = _mm512_set1_epi32(k);
        __m512d h = zero;
        for (int j = 0; j < 8; ++j)
          h = _mm512_mask_add_pd(
              h, static_cast<__mmask8>(_mm512_cmpeq_epi32_mask(code[j], kv) & near), h, wt[j]);
        const __m256 hf = _mm512_mask_cvtpd_ps(_mm256_setzero_ps(), kAll8, h);
        const __m512d a = _mm512_load_pd(acc[k]);
        _mm512_store_pd(acc[k],
                        _mm512_mask_add_pd(a, near, a, _mm512_mask_cvtps_pd(zero, kAll8, hf)));
        if (i == 0) {
          // newest is zero where this source did not write it; lanes without k get +0.
          alignas(32) float hv[kLanes];
          _mm256_store_ps(hv, hf);
          for (int l = 0; l < lanes; ++l)
            if ((near >> l) & 1u) newest[k][l] = hv[l];
        }
      }
    }
    if (outside != 0) {
      const __m512d a = _mm512_load_pd(acc[outside_code]);
      _mm512_store_pd(acc[outside_code], _mm512_mask_add_pd(a, outside, a, one));
      if (i == 0)
        for (int l = 0; l < lanes; ++l)
          if ((outside >> l) & 1u) newest[outside_code][l] = 1.0f;
    }
  }
}

OCCWM_AVX512 void finish_lanes(const double (*acc)[kLanes], const float (*newest)[kLanes],
                               int count, const AlignedShape& s, const AlignedPrior& rule,
                               float log_eps, int z0, int lanes, float* feat, float* prior,
                               float* known) {
  const int K = s.classes, codes = s.codes(), nz = s.nz;
  const __mmask16 live = static_cast<__mmask16>((1u << lanes) - 1u);
  const __m512d n = _mm512_set1_pd(static_cast<double>(count));
  const __m512 fzero = _mm512_setzero_ps();
  alignas(64) float vote[kAlignedMaxCodes][16];
  __m512 mass = fzero;
  for (int k = 0; k < codes; ++k) {
    // vote = float(acc / count) (0 / count = 0, as finish_voxel's shortcut), the cell features
    // summed in the voxels' order, the class mass in class order.
    const __m256 v8 =
        _mm512_mask_cvtpd_ps(_mm256_setzero_ps(), 0xFF, _mm512_div_pd(_mm512_load_pd(acc[k]), n));
    const __m512d dzero = _mm512_setzero_pd();
    const __m512 v =
        _mm512_castpd_ps(_mm512_mask_insertf64x4(dzero, 0xFF, dzero, _mm256_castps_pd(v8), 0));
    _mm512_store_ps(vote[k], v);
    float* fv = feat + k * nz + z0;
    _mm512_mask_storeu_ps(fv, live, _mm512_add_ps(_mm512_maskz_loadu_ps(live, fv), v));
    float* fn = feat + (codes + k) * nz + z0;
    _mm512_mask_storeu_ps(
        fn, live,
        _mm512_add_ps(_mm512_maskz_loadu_ps(live, fn), _mm512_maskz_loadu_ps(live, newest[k])));
    if (k < K) mass = _mm512_add_ps(mass, v);
  }
  const __m512 div = rule.known ? _mm512_mask_blend_ps(_mm512_cmp_ps_mask(mass, fzero, _CMP_GT_OQ),
                                                       _mm512_set1_ps(1.0f), mass)
                                : _mm512_set1_ps(1.0f);
  const __m512 eps = _mm512_set1_ps(rule.eps);
  for (int k = 0; k < K; ++k) {
    const __m512 v = _mm512_load_ps(vote[k]);
    const __m512 pk = k == 0 ? _mm512_mul_ps(v, _mm512_set1_ps(rule.empty_scale)) : v;
    alignas(64) float arg[16];
    _mm512_store_ps(arg, _mm512_add_ps(rule.known ? _mm512_div_ps(pk, div) : pk, eps));
    for (int l = 0; l < lanes; ++l)
      prior[static_cast<long>(l) * K + k] = vote[k][l] == 0.0f ? log_eps : std::log(arg[l]);
  }
  if (known != nullptr) _mm512_mask_storeu_ps(known, live, mass);
}

// The fusion MLP's weights by column, in registers: win[c] = w_in[.][c] over the hidden units,
// wout[j] = w_out[.][j] over the classes.
struct FusionRegs {
  __m512 win[2 * kAlignedMaxClasses + 1], wout[16], b_in, b_out;
  int K = 0, H = 0;
  bool known_input = false;
};

OCCWM_AVX512 void load_fusion(const AlignedFusion& f, int K, FusionRegs& r) {
  const int in = f.inputs(K), H = f.hidden;
  r.K = K;
  r.H = H;
  r.known_input = f.known_input;
  for (int c = 0; c < in; ++c) {
    alignas(64) float col[16] = {};
    for (int j = 0; j < H; ++j) col[j] = f.w_in[static_cast<long>(j) * in + c];
    r.win[c] = _mm512_load_ps(col);
  }
  for (int j = 0; j < H; ++j) {
    alignas(64) float col[16] = {};
    for (int c = 0; c < K; ++c) col[c] = f.w_out[static_cast<long>(c) * H + j];
    r.wout[j] = _mm512_load_ps(col);
  }
  r.b_in = _mm512_maskz_loadu_ps(static_cast<__mmask16>((1u << H) - 1u), f.b_in);
  r.b_out = _mm512_maskz_loadu_ps(static_cast<__mmask16>((1u << K) - 1u), f.b_out);
}

// One voxel's MLP output w_out ReLU(w_in [d, p, m] + b_in) + b_out, the classes in the lanes:
// each sum in aligned_detail's order, separate multiplies and adds.
OCCWM_AVX512 inline __m512 fusion_voxel(const FusionRegs& r, const float* d, const float* pr,
                                        float m) {
  const int K = r.K;
  __m512 h = r.b_in;
  for (int c = 0; c < K; ++c) h = _mm512_add_ps(h, _mm512_mul_ps(r.win[c], _mm512_set1_ps(d[c])));
  for (int c = 0; c < K; ++c)
    h = _mm512_add_ps(h, _mm512_mul_ps(r.win[K + c], _mm512_set1_ps(pr[c])));
  if (r.known_input) h = _mm512_add_ps(h, _mm512_mul_ps(r.win[2 * K], _mm512_set1_ps(m)));
  const __m512 zero = _mm512_setzero_ps();
  h = _mm512_mask_max_ps(zero, 0xFFFF, h, zero);  // ReLU (h > 0 ? h : 0; NaN -> 0)
  alignas(64) float hv[16];
  _mm512_store_ps(hv, h);
  __m512 o = r.b_out;
  for (int j = 0; j < r.H; ++j)
    o = _mm512_add_ps(o, _mm512_mul_ps(r.wout[j], _mm512_set1_ps(hv[j])));
  return o;
}

// argmax over the lanes of `live` (the first n), lowest index on ties, as argmax_lowest.
OCCWM_AVX512 inline std::uint8_t argmax_lanes(__m512 l, __mmask16 live, int n) {
  if (_mm512_mask_cmp_ps_mask(live, l, l, _CMP_UNORD_Q) != 0) {  // NaN: the scalar rule
    alignas(64) float t[16];
    _mm512_store_ps(t, l);
    int best = 0;
    for (int c = 1; c < n; ++c)
      if (t[c] > t[best]) best = c;
    return static_cast<std::uint8_t>(best);
  }
  // The largest value in every lane (inactive lanes -inf): halves, quarters, pairs, neighbours.
  constexpr __mmask16 kAll = 0xFFFF;
  __m512 m = _mm512_mask_mov_ps(_mm512_set1_ps(-std::numeric_limits<float>::infinity()), live, l);
  m = _mm512_mask_max_ps(m, kAll, m, _mm512_mask_shuffle_f32x4(m, kAll, m, m, 0x4E));
  m = _mm512_mask_max_ps(m, kAll, m, _mm512_mask_shuffle_f32x4(m, kAll, m, m, 0xB1));
  m = _mm512_mask_max_ps(m, kAll, m, _mm512_mask_permute_ps(m, kAll, m, 0x4E));
  m = _mm512_mask_max_ps(m, kAll, m, _mm512_mask_permute_ps(m, kAll, m, 0xB1));
  const auto eq = static_cast<unsigned>(_mm512_mask_cmp_ps_mask(live, l, m, _CMP_EQ_OQ));
  return static_cast<std::uint8_t>(__builtin_ctz(eq));
}

// aligned_finish of x rows [x0, x1), the classes of a voxel in the lanes; the fusion MLP (when
// its output is not precomputed) computed in the same pass.
OCCWM_AVX512 void finish_rows(int x0, int x1, const float* decoded, const float* prior,
                              const float* known, const AlignedShape& s, float prior_scale,
                              float gate_power, const AlignedFusion* f, int n, float* logits,
                              std::uint8_t* labels) {
  const int K = s.classes, nz = s.nz, p = s.pool;
  const long per_cell = static_cast<long>(p) * p * nz * K;
  const bool gated = gate_power > 0.0f && decoded != nullptr;
  const bool mlp = f != nullptr && f->output == nullptr;
  const __mmask16 km = static_cast<__mmask16>((1u << K) - 1u),
                  nm = static_cast<__mmask16>((1u << n) - 1u);
  const __m512 sc = _mm512_set1_ps(prior_scale);
  FusionRegs r{};
  if (mlp) load_fusion(*f, K, r);
  for (int x = x0; x < x1; ++x)
    for (int y = 0; y < s.ny; ++y) {
      const long cell = (static_cast<long>(x / p) * s.cells_y() + y / p) * per_cell;
      for (int z = 0; z < nz; ++z) {
        const long v = (static_cast<long>(x) * s.ny + y) * nz + z;
        const float* pr = prior + v * K;
        const __m512 pv = _mm512_maskz_loadu_ps(km, pr);
        __m512 l;
        if (decoded == nullptr) {
          l = _mm512_mul_ps(sc, pv);
        } else {
          const float* d = decoded + cell + (static_cast<long>((x % p) * p + (y % p)) * nz + z) * K;
          const __m512 dv = _mm512_maskz_loadu_ps(km, d);
          l = gated ? dv : _mm512_add_ps(dv, _mm512_mul_ps(sc, pv));
          if (mlp)
            l = _mm512_add_ps(l, fusion_voxel(r, d, pr, f->known_input ? known[v] : 0.0f));
          else if (f != nullptr)
            l = _mm512_add_ps(l, _mm512_maskz_loadu_ps(km, f->output + v * K));
          if (gated) {
            const float g = std::pow(1.0f - std::clamp(known[v], 0.0f, 1.0f), gate_power);
            l = _mm512_add_ps(_mm512_mul_ps(sc, pv), _mm512_mul_ps(_mm512_set1_ps(g), l));
          }
        }
        if (logits != nullptr) _mm512_mask_storeu_ps(logits + v * K, km, l);
        if (labels != nullptr) labels[v] = argmax_lanes(l, nm, n);
      }
    }
}

#undef OCCWM_AVX512

}  // namespace

bool aligned_finish_lanes(const double (*acc)[kLanes], const float (*newest)[kLanes], int count,
                          const AlignedShape& s, const AlignedPrior& rule, float log_eps, int z0,
                          int lanes, float* feat, float* prior, float* known) noexcept {
  if (s.codes() > kAlignedMaxCodes || lanes < 1 || lanes > kLanes || count < 1) return false;
  finish_lanes(acc, newest, count, s, rule, log_eps, z0, lanes, feat, prior, known);
  return true;
}

bool aligned_finish_rows(int x0, int x1, const float* decoded, const float* prior,
                         const float* known, const AlignedShape& s, float prior_scale,
                         float gate_power, const AlignedFusion* fusion, int label_classes,
                         float* logits, std::uint8_t* labels) noexcept {
  if (s.classes < 1 || s.classes > 16 || label_classes < 1 || label_classes > s.classes)
    return false;
  if (fusion != nullptr && fusion->output == nullptr &&
      (fusion->hidden < 1 || fusion->hidden > 16 || (fusion->known_input && known == nullptr)))
    return false;
  finish_rows(x0, x1, decoded, prior, known, s, prior_scale, gate_power, fusion, label_classes,
              logits, labels);
  return true;
}

bool aligned_votes(const GeoSource* src, int count, const AlignedShape& s, int x, int y, int z0,
                   int lanes, double (*acc)[kLanes], float (*newest)[kLanes]) noexcept {
  if (static_cast<long>(s.nx) * s.ny * s.nz >= (1L << 31) || lanes < 1 || lanes > kLanes ||
      s.codes() > 64)
    return false;
  votes(src, count, s, x, y, z0, lanes, acc, newest);
  return true;
}

}  // namespace occwm::kernels::avx512

#else

namespace occwm::kernels::avx512 {
bool aligned_votes(const GeoSource*, int, const AlignedShape&, int, int, int, int,
                   double (*)[aligned_detail::kLanes], float (*)[aligned_detail::kLanes]) noexcept {
  return false;
}
bool aligned_finish_rows(int, int, const float*, const float*, const float*, const AlignedShape&,
                         float, float, const AlignedFusion*, int, float*, std::uint8_t*) noexcept {
  return false;
}
bool aligned_finish_lanes(const double (*)[aligned_detail::kLanes],
                          const float (*)[aligned_detail::kLanes], int, const AlignedShape&,
                          const AlignedPrior&, float, int, int, float*, float*, float*) noexcept {
  return false;
}
}  // namespace occwm::kernels::avx512

#endif
