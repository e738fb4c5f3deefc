// The aligned world model's history warp and voxel finish (kernels/aligned.h). One portable
// body, as geo_history.cpp: per voxel the work is gathers and scalar double arithmetic.
#include "kernels/aligned.h"

#include <cmath>

#include "kernels/geo_grid.h"
#include "kernels/parallel.h"

namespace occwm::kernels {
namespace {

using geo_detail::argmax_lowest;
using geo_detail::grid_index;

inline void source_point(const GeoWarp& w, double cx, double cy, double cz, double q[3]) {
  for (int a = 0; a < 3; ++a) q[a] = ((w.r[a][0] * cx + w.r[a][1] * cy) + w.t[a]) + w.r[a][2] * cz;
}

inline int code_of(const std::uint8_t* labels, const AlignedShape& s, long x, long y, long z) {
  if (x < 0 || y < 0 || z < 0 || x >= s.nx || y >= s.ny || z >= s.nz) return s.classes + 1;
  const int v = labels[(x * s.ny + y) * s.nz + z];
  return v == s.unknown ? s.classes : v;
}

// acc[k] += float(the trilinear code histogram of one source at q)[k], corners in (dx, dy, dz)
// order in double; `own` (optional) receives that float histogram (zero elsewhere).
inline void add_histogram(const std::uint8_t* labels, const AlignedShape& s, const double q[3],
                          double* acc, float* own) {
  long u0[3];
  double w1[3];
  const int n[3] = {s.nx, s.ny, s.nz};
  for (int a = 0; a < 3; ++a) {
    const double u = q[a] - 0.5;
    const double f = std::floor(u);
    u0[a] = grid_index(f, n[a]);
    w1[a] = u - f;
  }
  int codes[8];
  int c = 0;
  bool uniform = true;
  if (u0[0] >= 0 && u0[1] >= 0 && u0[2] >= 0 && u0[0] + 1 < s.nx && u0[1] + 1 < s.ny &&
      u0[2] + 1 < s.nz) {
    // The whole 2 x 2 x 2 neighbourhood inside the grid (most voxels): no bounds checks.
    const long sy = s.nz, sx = static_cast<long>(s.ny) * s.nz;
    const std::uint8_t* b = labels + u0[0] * sx + u0[1] * sy + u0[2];
    const long off[8] = {0, 1, sy, sy + 1, sx, sx + 1, sx + sy, sx + sy + 1};
    for (; c < 8; ++c) {
      const int v = b[off[c]];
      codes[c] = v == s.unknown ? s.classes : v;
      uniform = uniform && codes[c] == codes[0];
    }
  } else {
    for (int dx = 0; dx < 2; ++dx)
      for (int dy = 0; dy < 2; ++dy)
        for (int dz = 0; dz < 2; ++dz, ++c) {
          codes[c] = code_of(labels, s, u0[0] + dx, u0[1] + dy, u0[2] + dz);
          uniform = uniform && codes[c] == codes[0];
        }
  }
  if (uniform) {
    // One code at every corner (most voxels: open space, walls, unknown): the double sum of the
    // eight weights is 1 within a few ulps, which rounds to exactly 1.0f.
    acc[codes[0]] += 1.0;
    if (own != nullptr) own[codes[0]] = 1.0f;
    return;
  }
  double hist[kAlignedMaxCodes];
  c = 0;
  for (int dx = 0; dx < 2; ++dx)
    for (int dy = 0; dy < 2; ++dy)
      for (int dz = 0; dz < 2; ++dz, ++c) {
        const double wt =
            ((dx ? w1[0] : 1.0 - w1[0]) * (dy ? w1[1] : 1.0 - w1[1])) * (dz ? w1[2] : 1.0 - w1[2]);
        const int k = codes[c];
        bool seen = false;
        for (int i = 0; i < c; ++i) seen = seen || codes[i] == k;
        hist[k] = seen ? hist[k] + wt : wt;
      }
  for (int i = 0; i < 8; ++i) {
    const int k = codes[i];
    bool first = true;
    for (int j = 0; j < i; ++j) first = first && codes[j] != k;
    if (!first) continue;
    const float h = static_cast<float>(hist[k]);
    acc[k] += static_cast<double>(h);
    if (own != nullptr) own[k] = h;
  }
}

void input_rows(int cx0, int cx1, const GeoSource* src, int count, const AlignedShape& s,
                const AlignedPrior& rule, float* features, float* prior, float* known) {
  const int K = s.classes, codes = s.codes(), nz = s.nz, F = s.features(), p = s.pool;
  const float inv_cell = 1.0f / static_cast<float>(p * p);
  for (int cx = cx0; cx < cx1; ++cx)
    for (int cy = 0; cy < s.cells_y(); ++cy) {
      float* feat = features + (static_cast<long>(cx) * s.cells_y() + cy) * F;
      for (int f = 0; f < F; ++f) feat[f] = 0.0f;
      for (int px = 0; px < p; ++px)
        for (int py = 0; py < p; ++py) {
          const int x = cx * p + px, y = cy * p + py;
          for (int z = 0; z < nz; ++z) {
            const double c[3] = {x + 0.5, y + 0.5, z + 0.5};
            double acc[kAlignedMaxCodes];
            float newest[kAlignedMaxCodes];
            for (int k = 0; k < codes; ++k) {  // only the codes in use (no memset of the rest)
              acc[k] = 0.0;
              newest[k] = 0.0f;
            }
            for (int i = 0; i < count; ++i) {
              double q[3];
              source_point(src[i].warp, c[0], c[1], c[2], q);
              add_histogram(src[i].labels, s, q, acc, i == 0 ? newest : nullptr);
            }
            const long v = (static_cast<long>(x) * s.ny + y) * nz + z;
            float vote[kAlignedMaxCodes];
            float mass = 0.0f;
            for (int k = 0; k < codes; ++k) {
              vote[k] = static_cast<float>(acc[k] / count);
              feat[k * nz + z] += vote[k];
              feat[(codes + k) * nz + z] += newest[k];
              if (k < K) mass += vote[k];
            }
            const float div = rule.known && mass > 0.0f ? mass : 1.0f;
            float* pr = prior + v * K;
            for (int k = 0; k < K; ++k) {
              const float pk = k == 0 ? vote[k] * rule.empty_scale : vote[k];
              pr[k] = std::log((rule.known ? pk / div : pk) + rule.eps);
            }
            if (known != nullptr) known[v] = mass;
          }
        }
      for (int f = 0; f < F; ++f) feat[f] *= inv_cell;
    }
}

// h = ReLU(w_in [d, p (, m)] + b_in).
inline void fuse_hidden(const AlignedFusion& f, int K, const float* d, const float* p, float m,
                        float* h) {
  const int in = 2 * K + (f.known_input ? 1 : 0);
  for (int j = 0; j < f.hidden; ++j) {
    const float* w = f.w_in + static_cast<long>(j) * in;
    float a = f.b_in[j];
    for (int c = 0; c < K; ++c) a += w[c] * d[c];
    for (int c = 0; c < K; ++c) a += w[K + c] * p[c];
    if (f.known_input) a += w[2 * K] * m;
    h[j] = a > 0.0f ? a : 0.0f;
  }
}

// l += w_out h + b_out (the reference's order: the MLP's output is added to decoded +
// prior_scale * prior).
inline void fuse_out(const AlignedFusion& f, int K, const float* h, float* l) {
  for (int c = 0; c < K; ++c) {
    const float* w = f.w_out + static_cast<long>(c) * f.hidden;
    float a = f.b_out[c];
    for (int j = 0; j < f.hidden; ++j) a += w[j] * h[j];
    l[c] += a;
  }
}

}  // namespace

void aligned_inputs(const GeoSource* sources, int count, const AlignedShape& s,
                    const AlignedPrior& prior_rule, float* features, float* prior, float* known,
                    const Exec& exec) noexcept {
  // prepare() refuses these; a session always has at least one source.
  if (count < 1 || s.classes < 2 || s.classes > kAlignedMaxClasses || s.pool < 1) return;
  parallel_ranges(
      s.cells_x(), exec.threads,
      [&](int x0, int x1) {
        input_rows(x0, x1, sources, count, s, prior_rule, features, prior, known);
      },
      static_cast<long>(s.nx) * s.ny * s.nz * (s.codes() + 40L * count));
}

void aligned_finish(const float* decoded, const float* prior, const float* known,
                    const AlignedShape& s, float prior_scale, const AlignedFusion* fusion,
                    int label_classes, float* logits, std::uint8_t* labels,
                    const Exec& exec) noexcept {
  if (fusion != nullptr && (fusion->hidden < 1 || fusion->hidden > kAlignedMaxFusion)) return;
  if (fusion != nullptr && fusion->known_input && known == nullptr) return;
  if (decoded == nullptr) fusion = nullptr;  // the ablation: the prior alone
  const int K = s.classes, nz = s.nz, p = s.pool;
  const int n = label_classes < 1 || label_classes > K ? K : label_classes;
  const long per_cell = static_cast<long>(p) * p * nz * K;
  parallel_ranges(
      s.nx, exec.threads,
      [&](int x0, int x1) {
        float l[kAlignedMaxClasses];
        for (int x = x0; x < x1; ++x)
          for (int y = 0; y < s.ny; ++y) {
            const long cell = (static_cast<long>(x / p) * s.cells_y() + y / p) * per_cell;
            for (int z = 0; z < nz; ++z) {
              const long v = (static_cast<long>(x) * s.ny + y) * nz + z;
              const float* pr = prior + v * K;
              if (decoded == nullptr) {
                for (int c = 0; c < K; ++c) l[c] = prior_scale * pr[c];
              } else {
                const float* d =
                    decoded + cell + (static_cast<long>((x % p) * p + (y % p)) * nz + z) * K;
                for (int c = 0; c < K; ++c) l[c] = d[c] + prior_scale * pr[c];
                if (fusion != nullptr && fusion->output != nullptr) {
                  const float* f = fusion->output + v * K;
                  for (int c = 0; c < K; ++c) l[c] += f[c];
                } else if (fusion != nullptr) {
                  float h[kAlignedMaxFusion];
                  fuse_hidden(*fusion, K, d, pr, fusion->known_input ? known[v] : 0.0f, h);
                  fuse_out(*fusion, K, h, l);
                }
              }
              if (logits != nullptr)
                for (int c = 0; c < K; ++c) logits[v * K + c] = l[c];
              if (labels != nullptr) labels[v] = argmax_lowest(l, n);
            }
          }
      },
      static_cast<long>(s.nx) * s.ny * nz * K * 3);
}

void aligned_fusion_inputs(const float* decoded, const float* prior, const float* known,
                           const AlignedShape& s, bool known_input, float* x,
                           const Exec& exec) noexcept {
  if (known_input && known == nullptr) return;
  const int K = s.classes, nz = s.nz, p = s.pool, in = 2 * K + (known_input ? 1 : 0);
  const long per_cell = static_cast<long>(p) * p * nz * K;
  parallel_ranges(
      s.nx, exec.threads,
      [&](int x0, int x1) {
        for (int xx = x0; xx < x1; ++xx)
          for (int y = 0; y < s.ny; ++y) {
            const long cell = (static_cast<long>(xx / p) * s.cells_y() + y / p) * per_cell;
            for (int z = 0; z < nz; ++z) {
              const long v = (static_cast<long>(xx) * s.ny + y) * nz + z;
              const float* d =
                  decoded + cell + (static_cast<long>((xx % p) * p + (y % p)) * nz + z) * K;
              float* row = x + v * in;
              for (int c = 0; c < K; ++c) row[c] = d[c];
              for (int c = 0; c < K; ++c) row[K + c] = prior[v * K + c];
              if (known_input) row[2 * K] = known[v];
            }
          }
      },
      static_cast<long>(s.nx) * s.ny * nz * in);
}

}  // namespace occwm::kernels
