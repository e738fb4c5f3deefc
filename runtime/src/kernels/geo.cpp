#include "kernels/geo.h"

#include <algorithm>
#include <cmath>

#include "kernels/parallel.h"

namespace occwm::kernels {
namespace {

constexpr int kMaxGeoChannels = 256;

inline std::uint8_t code_at(const std::uint8_t* labels, int nx, int ny, int nz, int unknown,
                            long ix, long iy, long iz) {
  if (ix < 0 || iy < 0 || iz < 0 || ix >= nx || iy >= ny || iz >= nz) return kGeoOutsideCode;
  const std::uint8_t v = labels[(ix * ny + iy) * nz + iz];
  return v == unknown ? static_cast<std::uint8_t>(kGeoUnknownCode) : v;
}

// One loop body per kernel; the target attributes only change the vector width it compiles to.
#define OCCWM_GEO_EMBED_BODY                                                                  \
  const int C = tab.channels;                                                                 \
  for (int x = x0; x < x1; ++x) {                                                             \
    for (int y = 0; y < ny; ++y) {                                                            \
      const double cx = x + 0.5, cy = y + 0.5;                                                \
      double row[3];                                                                          \
      for (int a = 0; a < 3; ++a) row[a] = (w.r[a][0] * cx + w.r[a][1] * cy) + w.t[a];        \
      for (int z = 0; z < nz; ++z) {                                                          \
        const long v = (static_cast<long>(x) * ny + y) * nz + z;                              \
        const double cz = z + 0.5;                                                            \
        double q[3], f[3];                                                                    \
        for (int a = 0; a < 3; ++a) {                                                         \
          q[a] = row[a] + w.r[a][2] * cz;                                                     \
          f[a] = std::floor(q[a]);                                                            \
        }                                                                                     \
        const std::uint8_t c0 = code_at(labels, nx, ny, nz, unknown, static_cast<long>(f[0]), \
                                        static_cast<long>(f[1]), static_cast<long>(f[2]));    \
        code[v] = c0;                                                                         \
        float acc[kMaxGeoChannels];                                                           \
        const float* ct = tab.code_tab + c0 * C;                                              \
        for (int c = 0; c < C; ++c) acc[c] = ct[c];                                           \
        if (tab.tok_tab != nullptr) {                                                         \
          const float* tt = tab.tok_tab + token_class[v] * C;                                 \
          for (int c = 0; c < C; ++c) acc[c] += tt[c];                                        \
        }                                                                                     \
        for (int a = 0; a < 3; ++a) {                                                         \
          const float o = static_cast<float>(q[a] - f[a] - 0.5);                              \
          const float* ow = tab.off_w + a * C;                                                \
          for (int c = 0; c < C; ++c) acc[c] += o * ow[c];                                    \
        }                                                                                     \
        double u0[3], w1[3];                                                                  \
        for (int a = 0; a < 3; ++a) {                                                         \
          const double u = q[a] - 0.5;                                                        \
          u0[a] = std::floor(u);                                                              \
          w1[a] = u - u0[a];                                                                  \
        }                                                                                     \
        for (int dx = 0; dx < 2; ++dx)                                                        \
          for (int dy = 0; dy < 2; ++dy)                                                      \
            for (int dz = 0; dz < 2; ++dz) {                                                  \
              const double wt = ((dx ? w1[0] : 1.0 - w1[0]) * (dy ? w1[1] : 1.0 - w1[1])) *   \
                                (dz ? w1[2] : 1.0 - w1[2]);                                   \
              const std::uint8_t cc =                                                         \
                  code_at(labels, nx, ny, nz, unknown, static_cast<long>(u0[0]) + dx,         \
                          static_cast<long>(u0[1]) + dy, static_cast<long>(u0[2]) + dz);      \
              const float wf = static_cast<float>(wt);                                        \
              const float* ht = tab.hist_tab + cc * C;                                        \
              for (int c = 0; c < C; ++c) acc[c] += wf * ht[c];                               \
            }                                                                                 \
        float* o = h + v * C;                                                                 \
        for (int c = 0; c < C; ++c) o[c] = acc[c] > 0.0f ? acc[c] : 0.0f;                     \
      }                                                                                       \
    }                                                                                         \
  }

#define OCCWM_GEO_EMBED_SIGNATURE                                                   \
  (int x0, int x1, const std::uint8_t* labels, int nx, int ny, int nz, int unknown, \
   const GeoWarp& w, const GeoEmbedTables& tab, const std::uint8_t* token_class,    \
   std::uint8_t* code, float* h)

void embed_portable OCCWM_GEO_EMBED_SIGNATURE { OCCWM_GEO_EMBED_BODY }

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
__attribute__((target("avx2,fma"))) void embed_avx2 OCCWM_GEO_EMBED_SIGNATURE {
  OCCWM_GEO_EMBED_BODY
}
__attribute__((target("avx512f,fma"))) void embed_avx512 OCCWM_GEO_EMBED_SIGNATURE {
  OCCWM_GEO_EMBED_BODY
}
__attribute__((target("avx2,fma"))) void dw_avx2 OCCWM_DW_SIGNATURE { OCCWM_DW_BODY }
__attribute__((target("avx512f,fma"))) void dw_avx512 OCCWM_DW_SIGNATURE { OCCWM_DW_BODY }
#else
void embed_avx2 OCCWM_GEO_EMBED_SIGNATURE {
  embed_portable(x0, x1, labels, nx, ny, nz, unknown, w, tab, token_class, code, h);
}
void embed_avx512 OCCWM_GEO_EMBED_SIGNATURE {
  embed_portable(x0, x1, labels, nx, ny, nz, unknown, w, tab, token_class, code, h);
}
void dw_avx2 OCCWM_DW_SIGNATURE { dw_portable(x0, x1, in, nx, ny, nz, C, w, k, d, out); }
void dw_avx512 OCCWM_DW_SIGNATURE { dw_portable(x0, x1, in, nx, ny, nz, C, w, k, d, out); }
#endif

#undef OCCWM_GEO_EMBED_BODY
#undef OCCWM_GEO_EMBED_SIGNATURE
#undef OCCWM_DW_BODY
#undef OCCWM_DW_SIGNATURE

}  // namespace

void geo_embed(const std::uint8_t* labels, int nx, int ny, int nz, int unknown_label,
               const GeoWarp& warp, const GeoEmbedTables& tab, const std::uint8_t* token_class,
               std::uint8_t* code, float* h, const Exec& exec) noexcept {
  if (tab.channels <= 0 || tab.channels > kMaxGeoChannels) return;  // prepare() refuses these
  parallel_ranges(
      nx, exec.threads,
      [&](int x0, int x1) {
        switch (exec.isa) {
          case Isa::kAvx512:
            embed_avx512(x0, x1, labels, nx, ny, nz, unknown_label, warp, tab, token_class, code,
                         h);
            return;
          case Isa::kAvx2:
            embed_avx2(x0, x1, labels, nx, ny, nz, unknown_label, warp, tab, token_class, code, h);
            return;
          case Isa::kPortable:
            break;
        }
        embed_portable(x0, x1, labels, nx, ny, nz, unknown_label, warp, tab, token_class, code, h);
      },
      static_cast<long>(nx) * ny * nz * tab.channels * 12);
}

void depthwise3d(const float* in, int nx, int ny, int nz, int channels, const float* w, int k,
                 int dilation, float* out, const Exec& exec) noexcept {
  if (channels <= 0 || channels > kMaxGeoChannels) return;  // prepare() refuses these
  parallel_ranges(
      nx, exec.threads,
      [&](int x0, int x1) {
        switch (exec.isa) {
          case Isa::kAvx512:
            dw_avx512(x0, x1, in, nx, ny, nz, channels, w, k, dilation, out);
            return;
          case Isa::kAvx2:
            dw_avx2(x0, x1, in, nx, ny, nz, channels, w, k, dilation, out);
            return;
          case Isa::kPortable:
            break;
        }
        dw_portable(x0, x1, in, nx, ny, nz, channels, w, k, dilation, out);
      },
      static_cast<long>(nx) * ny * nz * channels * k * k * k);
}

void geo_finish(int voxels, int classes, const std::uint8_t* code, float prior_scale, float* logits,
                std::uint8_t* labels, float* probs, const Exec& exec) noexcept {
  parallel_ranges(
      voxels, exec.threads,
      [&](int v0, int v1) {
        for (int v = v0; v < v1; ++v) {
          float* l = logits + static_cast<long>(v) * classes;
          const int p = code[v] >= classes ? 0 : code[v];
          l[p] += prior_scale;
          if (labels != nullptr) {
            int best = 0;
            for (int c = 1; c < classes; ++c)
              if (l[c] > l[best]) best = c;
            labels[v] = static_cast<std::uint8_t>(best);
          }
          if (probs != nullptr) {
            float m = l[0];
            for (int c = 1; c < classes; ++c) m = std::max(m, l[c]);
            float* pr = probs + static_cast<long>(v) * classes;
            float sum = 0.0f;
            for (int c = 0; c < classes; ++c) {
              pr[c] = std::exp(l[c] - m);
              sum += pr[c];
            }
            const float inv = 1.0f / sum;
            for (int c = 0; c < classes; ++c) pr[c] *= inv;
          }
        }
      },
      static_cast<long>(voxels) * classes * 4);
}

}  // namespace occwm::kernels
