#include "kernels/geo.h"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#endif

#include "kernels/dispatch.h"
#include "kernels/geo_grid.h"
#include "kernels/parallel.h"

namespace occwm::kernels {
namespace {

using geo_detail::code_at;
using geo_detail::grid_index;

constexpr int kMaxGeoChannels = 256;

// One loop body per kernel; the target attributes only change the vector width it compiles to.
#define OCCWM_GEO_EMBED_BODY                                                                \
  const int C = tab.channels;                                                               \
  for (int x = x0; x < x1; ++x) {                                                           \
    for (int y = 0; y < ny; ++y) {                                                          \
      const double cx = x + 0.5, cy = y + 0.5;                                              \
      double row[3];                                                                        \
      for (int a = 0; a < 3; ++a) row[a] = (w.r[a][0] * cx + w.r[a][1] * cy) + w.t[a];      \
      for (int z = 0; z < nz; ++z) {                                                        \
        const long v = (static_cast<long>(x) * ny + y) * nz + z;                            \
        const double cz = z + 0.5;                                                          \
        double q[3], f[3];                                                                  \
        for (int a = 0; a < 3; ++a) {                                                       \
          q[a] = row[a] + w.r[a][2] * cz;                                                   \
          f[a] = std::floor(q[a]);                                                          \
        }                                                                                   \
        const std::uint8_t c0 = code_at(labels, nx, ny, nz, unknown, grid_index(f[0], nx),  \
                                        grid_index(f[1], ny), grid_index(f[2], nz));        \
        code[v] = c0;                                                                       \
        float acc[kMaxGeoChannels];                                                         \
        const float* ct = tab.code_tab + c0 * C;                                            \
        for (int c = 0; c < C; ++c) acc[c] = ct[c];                                         \
        if (tab.tok_tab != nullptr) {                                                       \
          const float* tt = tab.tok_tab + token_class[v] * C;                               \
          for (int c = 0; c < C; ++c) acc[c] += tt[c];                                      \
        }                                                                                   \
        for (int a = 0; a < 3; ++a) {                                                       \
          const float o = static_cast<float>(q[a] - f[a] - 0.5);                            \
          const float* ow = tab.off_w + a * C;                                              \
          for (int c = 0; c < C; ++c) acc[c] += o * ow[c];                                  \
        }                                                                                   \
        double u0[3], w1[3];                                                                \
        for (int a = 0; a < 3; ++a) {                                                       \
          const double u = q[a] - 0.5;                                                      \
          u0[a] = std::floor(u);                                                            \
          w1[a] = u - u0[a];                                                                \
        }                                                                                   \
        for (int dx = 0; dx < 2; ++dx)                                                      \
          for (int dy = 0; dy < 2; ++dy)                                                    \
            for (int dz = 0; dz < 2; ++dz) {                                                \
              const double wt = ((dx ? w1[0] : 1.0 - w1[0]) * (dy ? w1[1] : 1.0 - w1[1])) * \
                                (dz ? w1[2] : 1.0 - w1[2]);                                 \
              const std::uint8_t cc =                                                       \
                  code_at(labels, nx, ny, nz, unknown, grid_index(u0[0], nx) + dx,          \
                          grid_index(u0[1], ny) + dy, grid_index(u0[2], nz) + dz);          \
              const float wf = static_cast<float>(wt);                                      \
              const float* ht = tab.hist_tab + cc * C;                                      \
              for (int c = 0; c < C; ++c) acc[c] += wf * ht[c];                             \
            }                                                                               \
        float* o = h + v * C;                                                               \
        for (int c = 0; c < C; ++c) o[c] = acc[c] > 0.0f ? acc[c] : 0.0f;                   \
      }                                                                                     \
    }                                                                                       \
  }

#define OCCWM_GEO_EMBED_SIGNATURE                                                   \
  (int x0, int x1, const std::uint8_t* labels, int nx, int ny, int nz, int unknown, \
   const GeoWarp& w, const GeoEmbedTables& tab, const std::uint8_t* token_class,    \
   std::uint8_t* code, float* h)

// KC > 0: the channel count known at compile time (16, the trained heads'), so the per-voxel
// accumulation compiles to whole vector registers.
template <int KC>
void embed_portable OCCWM_GEO_EMBED_SIGNATURE {
  OCCWM_GEO_EMBED_BODY
}

#define OCCWM_DW_BODY                                                            \
  const int r = k / 2;                                                           \
  for (int x = x0; x < x1; ++x) {                                                \
    for (int y = 0; y < ny; ++y) {                                               \
      for (int z = 0; z < nz; ++z) {                                             \
        float acc[kMaxGeoChannels];                                              \
        for (int c = 0; c < C; ++c) acc[c] = 0.0f;                               \
        for (int i = 0; i < k; ++i) {                                            \
          const int xx = x + (i - r) * d;                                        \
          if (xx < 0 || xx >= nx) continue;                                      \
          for (int j = 0; j < k; ++j) {                                          \
            const int yy = y + (j - r) * d;                                      \
            if (yy < 0 || yy >= ny) continue;                                    \
            const float* base = in + (static_cast<long>(xx) * ny + yy) * nz * C; \
            const float* wr = w + static_cast<long>((i * k + j) * k) * C;        \
            for (int l = 0; l < k; ++l) {                                        \
              const int zz = z + (l - r) * d;                                    \
              if (zz < 0 || zz >= nz) continue;                                  \
              const float* s = base + static_cast<long>(zz) * C;                 \
              const float* wt = wr + static_cast<long>(l) * C;                   \
              for (int c = 0; c < C; ++c) acc[c] += wt[c] * s[c];                \
            }                                                                    \
          }                                                                      \
        }                                                                        \
        float* o = out + ((static_cast<long>(x) * ny + y) * nz + z) * C;         \
        for (int c = 0; c < C; ++c) o[c] = acc[c];                               \
      }                                                                          \
    }                                                                            \
  }

#define OCCWM_DW_SIGNATURE                                                                       \
  (int x0, int x1, const float* in, int nx, int ny, int nz, int C, const float* w, int k, int d, \
   float* out)

void dw_portable OCCWM_DW_SIGNATURE { OCCWM_DW_BODY }

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define OCCWM_HAVE_GEO_X86 1
// 16 channels = one zmm: the 27 tap weights stay in registers, interior voxels skip the bounds
// checks. The taps are summed in the same order as the generic loop.
// The AVX2 twin: 16 channels = two ymm, 4 voxels along z at a time (8 accumulators).
__attribute__((target("avx2,fma"))) void dw16_edge_avx2(const float* w, const float* in, int nx,
                                                        int ny, int nz, int d, float* out, int x,
                                                        int y, int z) {
  __m256 lo = _mm256_setzero_ps(), hi = lo;
  int t = 0;
  for (int i = -1; i <= 1; ++i) {
    const int xx = x + i * d;
    for (int j = -1; j <= 1; ++j) {
      const int yy = y + j * d;
      for (int l = -1; l <= 1; ++l, ++t) {
        const int zz = z + l * d;
        if (xx < 0 || xx >= nx || yy < 0 || yy >= ny || zz < 0 || zz >= nz) continue;
        const float* src = in + ((static_cast<long>(xx) * ny + yy) * nz + zz) * 16;
        lo = _mm256_fmadd_ps(_mm256_loadu_ps(w + t * 16), _mm256_loadu_ps(src), lo);
        hi = _mm256_fmadd_ps(_mm256_loadu_ps(w + t * 16 + 8), _mm256_loadu_ps(src + 8), hi);
      }
    }
  }
  float* o = out + ((static_cast<long>(x) * ny + y) * nz + z) * 16;
  _mm256_storeu_ps(o, lo);
  _mm256_storeu_ps(o + 8, hi);
}

__attribute__((target("avx2,fma"))) void dw16_avx2(int x0, int x1, const float* in, int nx, int ny,
                                                   int nz, const float* w, int d, float* out) {
  const long sx = static_cast<long>(ny) * nz * 16, sy = static_cast<long>(nz) * 16;
  for (int x = x0; x < x1; ++x) {
    const bool ix = x >= d && x + d < nx;
    for (int y = 0; y < ny; ++y) {
      if (!ix || y < d || y + d >= ny) {
        for (int z = 0; z < nz; ++z) dw16_edge_avx2(w, in, nx, ny, nz, d, out, x, y, z);
        continue;
      }
      int z = 0;
      for (; z < d; ++z) dw16_edge_avx2(w, in, nx, ny, nz, d, out, x, y, z);
      for (; z + 3 + d < nz; z += 4) {
        const long v = (static_cast<long>(x) * ny + y) * nz + z;
        __m256 a[8];
        for (auto& r : a) r = _mm256_setzero_ps();
        int t = 0;
        for (int i = -1; i <= 1; ++i)
          for (int j = -1; j <= 1; ++j) {
            const float* col = in + v * 16 + d * (i * sx + j * sy);
            for (int l = -1; l <= 1; ++l, ++t) {
              const __m256 w0 = _mm256_loadu_ps(w + t * 16), w1 = _mm256_loadu_ps(w + t * 16 + 8);
              const float* src = col + l * d * 16;
              for (int q = 0; q < 4; ++q) {
                a[2 * q] = _mm256_fmadd_ps(w0, _mm256_loadu_ps(src + 16 * q), a[2 * q]);
                a[2 * q + 1] = _mm256_fmadd_ps(w1, _mm256_loadu_ps(src + 16 * q + 8), a[2 * q + 1]);
              }
            }
          }
        float* o = out + v * 16;
        for (int q = 0; q < 8; ++q) _mm256_storeu_ps(o + 8 * q, a[q]);
      }
      for (; z < nz; ++z) dw16_edge_avx2(w, in, nx, ny, nz, d, out, x, y, z);
    }
  }
}

// One voxel with bounds checks (the grid's border).
__attribute__((target("avx512f,fma"))) void dw16_edge(const __m512* wt, const float* in, int nx,
                                                      int ny, int nz, int d, float* out, int x,
                                                      int y, int z) {
  __m512 acc = _mm512_setzero_ps();
  int t = 0;
  for (int i = -1; i <= 1; ++i) {
    const int xx = x + i * d;
    for (int j = -1; j <= 1; ++j) {
      const int yy = y + j * d;
      for (int l = -1; l <= 1; ++l, ++t) {
        const int zz = z + l * d;
        if (xx < 0 || xx >= nx || yy < 0 || yy >= ny || zz < 0 || zz >= nz) continue;
        const float* src = in + ((static_cast<long>(xx) * ny + yy) * nz + zz) * 16;
        acc = _mm512_fmadd_ps(wt[t], _mm512_loadu_ps(src), acc);
      }
    }
  }
  _mm512_storeu_ps(out + ((static_cast<long>(x) * ny + y) * nz + z) * 16, acc);
}

__attribute__((target("avx512f,fma"))) void dw16_avx512(int x0, int x1, const float* in, int nx,
                                                        int ny, int nz, const float* w, int d,
                                                        float* out) {
  __m512 wt[27];
  for (int t = 0; t < 27; ++t) wt[t] = _mm512_loadu_ps(w + t * 16);
  const long sx = static_cast<long>(ny) * nz * 16, sy = static_cast<long>(nz) * 16;
  for (int x = x0; x < x1; ++x) {
    const bool ix = x >= d && x + d < nx;
    for (int y = 0; y < ny; ++y) {
      if (!ix || y < d || y + d >= ny) {
        for (int z = 0; z < nz; ++z) dw16_edge(wt, in, nx, ny, nz, d, out, x, y, z);
        continue;
      }
      int z = 0;
      for (; z < d; ++z) dw16_edge(wt, in, nx, ny, nz, d, out, x, y, z);
      // Interior: 4 voxels along z at a time, 4 independent accumulators (the FMA latency),
      // each voxel's taps still summed in tap order.
      for (; z + 3 + d < nz; z += 4) {
        const long v = (static_cast<long>(x) * ny + y) * nz + z;
        __m512 a0 = _mm512_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;
        int t = 0;
        for (int i = -1; i <= 1; ++i)
          for (int j = -1; j <= 1; ++j) {
            const float* col = in + v * 16 + d * (i * sx + j * sy);
            for (int l = -1; l <= 1; ++l, ++t) {
              const float* src = col + l * d * 16;
              a0 = _mm512_fmadd_ps(wt[t], _mm512_loadu_ps(src), a0);
              a1 = _mm512_fmadd_ps(wt[t], _mm512_loadu_ps(src + 16), a1);
              a2 = _mm512_fmadd_ps(wt[t], _mm512_loadu_ps(src + 32), a2);
              a3 = _mm512_fmadd_ps(wt[t], _mm512_loadu_ps(src + 48), a3);
            }
          }
        float* o = out + v * 16;
        _mm512_storeu_ps(o, a0);
        _mm512_storeu_ps(o + 16, a1);
        _mm512_storeu_ps(o + 32, a2);
        _mm512_storeu_ps(o + 48, a3);
      }
      for (; z < nz; ++z) dw16_edge(wt, in, nx, ny, nz, d, out, x, y, z);
    }
  }
}

template <int KC>
__attribute__((target("avx2,fma"))) void embed_avx2 OCCWM_GEO_EMBED_SIGNATURE {
  OCCWM_GEO_EMBED_BODY
}
template <int KC>
__attribute__((target("avx512f,fma"))) void embed_avx512 OCCWM_GEO_EMBED_SIGNATURE {
  OCCWM_GEO_EMBED_BODY
}
__attribute__((target("avx2,fma"))) void dw_avx2 OCCWM_DW_SIGNATURE { OCCWM_DW_BODY }
__attribute__((target("avx512f,fma"))) void dw_avx512 OCCWM_DW_SIGNATURE { OCCWM_DW_BODY }
#endif

#undef OCCWM_GEO_EMBED_BODY
#undef OCCWM_GEO_EMBED_SIGNATURE
#undef OCCWM_DW_BODY
#undef OCCWM_DW_SIGNATURE

using EmbedRows = void(int, int, const std::uint8_t*, int, int, int, int, const GeoWarp&,
                       const GeoEmbedTables&, const std::uint8_t*, std::uint8_t*, float*);
template <EmbedRows* K16, EmbedRows* Any>
bool embed_entry(int x0, int x1, const GeoEmbedArgs& a) {
  (a.tab->channels == 16 ? K16 : Any)(x0, x1, a.labels, a.nx, a.ny, a.nz, a.unknown, *a.warp,
                                      *a.tab, a.token_class, a.code, a.h);
  return true;
}

using DwRows = void(int, int, const float*, int, int, int, int, const float*, int, int, float*);
template <DwRows* K>
bool dw_entry(int x0, int x1, const DepthwiseArgs& a) {
  K(x0, x1, a.in, a.nx, a.ny, a.nz, a.channels, a.w, a.k, a.dilation, a.out);
  return true;
}

#if defined(OCCWM_HAVE_GEO_X86)
// 16 channels, 3x3x3 taps only.
template <void (*K)(int, int, const float*, int, int, int, const float*, int, float*)>
bool dw16_entry(int x0, int x1, const DepthwiseArgs& a) {
  if (a.channels != 16 || a.k != 3) return false;
  K(x0, x1, a.in, a.nx, a.ny, a.nz, a.w, a.dilation, a.out);
  return true;
}
#endif

constexpr Impl<GeoEmbedFn> kGeoEmbed[] = {
#if defined(OCCWM_HAVE_GEO_X86)
    {Isa::kAvx512, Precision::kFp32, "avx512", embed_entry<embed_avx512<16>, embed_avx512<0>>},
    {Isa::kAvx2, Precision::kFp32, "avx2", embed_entry<embed_avx2<16>, embed_avx2<0>>},
#endif
    {Isa::kPortable, Precision::kFp32, "portable",
     embed_entry<embed_portable<16>, embed_portable<0>>},
};

constexpr Impl<DepthwiseFn> kDepthwise[] = {
#if defined(OCCWM_HAVE_GEO_X86)
    {Isa::kAvx512, Precision::kFp32, "avx512_c16k3", dw16_entry<dw16_avx512>},
    {Isa::kAvx512, Precision::kFp32, "avx512", dw_entry<dw_avx512>},
    {Isa::kAvx2, Precision::kFp32, "avx2_c16k3", dw16_entry<dw16_avx2>},
    {Isa::kAvx2, Precision::kFp32, "avx2", dw_entry<dw_avx2>},
#endif
    {Isa::kPortable, Precision::kFp32, "portable", dw_entry<dw_portable>},
};

}  // namespace

std::span<const Impl<GeoEmbedFn>> geo_embed_table() noexcept { return kGeoEmbed; }
std::span<const Impl<DepthwiseFn>> depthwise_table() noexcept { return kDepthwise; }

void geo_embed(const std::uint8_t* labels, int nx, int ny, int nz, int unknown_label,
               const GeoWarp& warp, const GeoEmbedTables& tab, const std::uint8_t* token_class,
               std::uint8_t* code, float* h, const Exec& exec) noexcept {
  if (tab.channels <= 0 || tab.channels > kMaxGeoChannels) return;  // prepare() refuses these
  const GeoEmbedArgs args{labels, nx, ny, nz, unknown_label, &warp, &tab, token_class, code, h};
  parallel_ranges(
      nx, exec.threads,
      [&](int x0, int x1) {
        run_first(geo_embed_table(), exec.isa, Precision::kFp32, x0, x1, args);
      },
      static_cast<long>(nx) * ny * nz * tab.channels * 12);
}

void depthwise3d(const float* in, int nx, int ny, int nz, int channels, const float* w, int k,
                 int dilation, float* out, const Exec& exec) noexcept {
  if (channels <= 0 || channels > kMaxGeoChannels) return;  // prepare() refuses these
  const DepthwiseArgs args{in, nx, ny, nz, channels, w, k, dilation, out};
  parallel_ranges(
      nx, exec.threads,
      [&](int x0, int x1) {
        run_first(depthwise_table(), exec.isa, Precision::kFp32, x0, x1, args);
      },
      static_cast<long>(nx) * ny * nz * channels * k * k * k);
}

void geo_finish(int voxels, int classes, const std::uint8_t* code, float prior_scale, float* logits,
                std::uint8_t* labels, const Exec& exec) noexcept {
  parallel_ranges(
      voxels, exec.threads,
      [&](int v0, int v1) {
        for (int v = v0; v < v1; ++v) {
          float* l = logits + static_cast<long>(v) * classes;
          const int p = code[v] >= classes ? 0 : code[v];
          l[p] += prior_scale;
          if (labels != nullptr) labels[v] = geo_detail::argmax_lowest(l, classes);
        }
      },
      static_cast<long>(voxels) * classes * 4);
}

}  // namespace occwm::kernels
