// The history warp of format 1.2 geometry heads (kernels/geo.h: geo_embed_history) and their
// finish. One portable body: per voxel the work is gathers and scalar double arithmetic (the
// sources' trilinear histograms), which vector registers would not speed up.
#include <cmath>

#include "kernels/geo.h"
#include "kernels/geo_grid.h"
#include "kernels/parallel.h"

namespace occwm::kernels {
namespace {

constexpr int kMaxChannels = 256;
using geo_detail::code_at;
using geo_detail::grid_index;

inline void source_point(const GeoWarp& w, double cx, double cy, double cz, double q[3]) {
  for (int a = 0; a < 3; ++a) q[a] = ((w.r[a][0] * cx + w.r[a][1] * cy) + w.t[a]) + w.r[a][2] * cz;
}

// acc[k] += float(trilinear histogram of one source at q)[k], the corners summed in (dx, dy, dz)
// order in double as the reference does; only the (at most 8) codes the corners hit are touched.
inline void add_histogram(const std::uint8_t* labels, int nx, int ny, int nz, int unknown,
                          const double q[3], double acc[kGeoCodes]) {
  long u0[3];
  double w1[3];
  const int n[3] = {nx, ny, nz};
  for (int a = 0; a < 3; ++a) {
    const double u = q[a] - 0.5;
    const double f = std::floor(u);
    u0[a] = grid_index(f, n[a]);
    w1[a] = u - f;
  }
  const bool inside =
      u0[0] >= 0 && u0[1] >= 0 && u0[2] >= 0 && u0[0] + 1 < nx && u0[1] + 1 < ny && u0[2] + 1 < nz;
  const bool outside =
      u0[0] + 1 < 0 || u0[1] + 1 < 0 || u0[2] + 1 < 0 || u0[0] >= nx || u0[1] >= ny || u0[2] >= nz;
  if (outside) {  // every corner outside: the weights, summed in the same order, in one bin
    double s = 0.0;
    for (int dx = 0; dx < 2; ++dx)
      for (int dy = 0; dy < 2; ++dy)
        for (int dz = 0; dz < 2; ++dz)
          s += ((dx ? w1[0] : 1.0 - w1[0]) * (dy ? w1[1] : 1.0 - w1[1])) *
               (dz ? w1[2] : 1.0 - w1[2]);
    acc[kGeoOutsideCode] += static_cast<double>(static_cast<float>(s));
    return;
  }
  double hist[kGeoCodes];
  int codes[8];
  int c = 0;
  for (int dx = 0; dx < 2; ++dx)
    for (int dy = 0; dy < 2; ++dy)
      for (int dz = 0; dz < 2; ++dz, ++c) {
        const double wt =
            ((dx ? w1[0] : 1.0 - w1[0]) * (dy ? w1[1] : 1.0 - w1[1])) * (dz ? w1[2] : 1.0 - w1[2]);
        int k;
        if (inside) {
          const int v = labels[((u0[0] + dx) * ny + (u0[1] + dy)) * nz + (u0[2] + dz)];
          k = v == unknown ? kGeoUnknownCode : v;
        } else {
          k = code_at(labels, nx, ny, nz, unknown, u0[0] + dx, u0[1] + dy, u0[2] + dz);
        }
        bool seen = false;
        for (int i = 0; i < c; ++i) seen = seen || codes[i] == k;
        if (seen) {
          hist[k] += wt;
        } else {
          hist[k] = wt;  // 0 + wt, exactly
        }
        codes[c] = k;
      }
  for (int i = 0; i < 8; ++i) {
    const int k = codes[i];
    bool first = true;
    for (int j = 0; j < i; ++j) first = first && codes[j] != k;
    if (first) acc[k] += static_cast<double>(static_cast<float>(hist[k]));
  }
}

template <int KC>
void embed_rows(int x0, int x1, const GeoSource* src, int count, int nx, int ny, int nz,
                int unknown, const GeoEmbedTables& tab, const std::uint8_t* token_class,
                int classes, float empty_scale, std::uint8_t* code, float* prior, float* h) {
  const int C = KC > 0 ? KC : tab.channels;
  for (int x = x0; x < x1; ++x)
    for (int y = 0; y < ny; ++y)
      for (int z = 0; z < nz; ++z) {
        const long v = (static_cast<long>(x) * ny + y) * nz + z;
        const double cx = x + 0.5, cy = y + 0.5, cz = z + 0.5;
        double acc[kGeoCodes] = {};
        double q0[3];
        for (int s = 0; s < count; ++s) {
          double q[3];
          source_point(src[s].warp, cx, cy, cz, q);
          if (s == 0)
            for (int a = 0; a < 3; ++a) q0[a] = q[a];
          add_histogram(src[s].labels, nx, ny, nz, unknown, q, acc);
        }
        // The mean as the reference writes it: one source keeps its histogram as it is.
        float hist[kGeoCodes];
        for (int k = 0; k < kGeoCodes; ++k)
          hist[k] = static_cast<float>(count == 1 ? acc[k] : acc[k] / count);
        double f[3];
        for (int a = 0; a < 3; ++a) f[a] = std::floor(q0[a]);
        const int c0 = code_at(src[0].labels, nx, ny, nz, unknown, grid_index(f[0], nx),
                               grid_index(f[1], ny), grid_index(f[2], nz));
        code[v] = static_cast<std::uint8_t>(c0);
        float a[kMaxChannels];
        const float* ct = tab.code_tab + c0 * C;
        for (int c = 0; c < C; ++c) a[c] = ct[c];
        if (tab.tok_tab != nullptr) {
          const float* tt = tab.tok_tab + token_class[v] * C;
          for (int c = 0; c < C; ++c) a[c] += tt[c];
        }
        for (int k = 0; k < kGeoCodes; ++k) {
          if (hist[k] == 0.0f) continue;
          const float* ht = tab.hist_tab + k * C;
          for (int c = 0; c < C; ++c) a[c] += hist[k] * ht[c];
        }
        for (int d = 0; d < 3; ++d) {
          const float o = static_cast<float>(q0[d] - f[d] - 0.5);
          const float* ow = tab.off_w + d * C;
          for (int c = 0; c < C; ++c) a[c] += o * ow[c];
        }
        float* out = h + v * C;
        for (int c = 0; c < C; ++c) out[c] = a[c] > 0.0f ? a[c] : 0.0f;
        if (prior != nullptr) {
          float* p = prior + v * classes;
          for (int c = 0; c < classes; ++c) p[c] = hist[c];
          p[0] = hist[0] * empty_scale;
        }
      }
}

}  // namespace

void geo_embed_history(const GeoSource* sources, int count, int nx, int ny, int nz,
                       int unknown_label, const GeoEmbedTables& tab,
                       const std::uint8_t* token_class, int classes, float empty_scale,
                       std::uint8_t* code, float* prior, float* h, const Exec& exec) noexcept {
  // prepare() refuses these; a session always has at least one source.
  if (tab.channels <= 0 || tab.channels > kMaxChannels || count < 1 || classes > kGeoCodes) return;
  parallel_ranges(
      nx, exec.threads,
      [&](int x0, int x1) {
        (tab.channels == 16 ? embed_rows<16> : embed_rows<0>)(x0, x1, sources, count, nx, ny, nz,
                                                              unknown_label, tab, token_class,
                                                              classes, empty_scale, code, prior, h);
      },
      static_cast<long>(nx) * ny * nz * (tab.channels + 40L * count));
}

void geo_finish_history(int voxels, int classes, const std::uint8_t* code, const float* prior,
                        bool soft, bool unknown_only, float prior_scale, float* logits,
                        std::uint8_t* labels, const Exec& exec) noexcept {
  parallel_ranges(
      voxels, exec.threads,
      [&](int v0, int v1) {
        for (int v = v0; v < v1; ++v) {
          float* l = logits + static_cast<long>(v) * classes;
          const float* p = prior + static_cast<long>(v) * classes;
          bool known = false;
          for (int c = 0; c < classes; ++c) known = known || p[c] > 0.0f;
          const int nearest = code[v] >= classes ? 0 : code[v];
          const bool replace = unknown_only && known;
          for (int c = 0; c < classes; ++c) {
            const float pc = soft ? p[c] : (c == nearest ? 1.0f : 0.0f);
            l[c] = replace ? prior_scale * pc : l[c] + prior_scale * pc;
          }
          if (labels != nullptr) labels[v] = geo_detail::argmax_lowest(l, classes);
        }
      },
      static_cast<long>(voxels) * classes * 4);
}

}  // namespace occwm::kernels
