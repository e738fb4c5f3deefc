#include "kernels/geo_reference.h"

#include <cmath>
#include <cstddef>

namespace occwm::kernels::ref {
namespace {

long grid_index(double v, int n) {  // as kernels/geo.cpp: beyond the grid clamps outside it
  const double lo = -2.0, hi = static_cast<double>(n) + 1.0;
  return static_cast<long>(v > lo ? (v < hi ? v : hi) : lo);
}

int code_at(const std::uint8_t* labels, int nx, int ny, int nz, int unknown, long ix, long iy,
            long iz) {
  if (ix < 0 || iy < 0 || iz < 0 || ix >= nx || iy >= ny || iz >= nz) return kGeoOutsideCode;
  const int v = labels[(ix * ny + iy) * nz + iz];
  return v == unknown ? kGeoUnknownCode : v;
}

}  // namespace

GeoFeatures geo_features(const std::uint8_t* labels, int nx, int ny, int nz, int unknown_label,
                         const GeoWarp& w) {
  const std::size_t n = static_cast<std::size_t>(nx) * ny * nz;
  GeoFeatures f;
  f.code.resize(n);
  f.hist.assign(n * kGeoCodes, 0.0f);
  f.offset.resize(n * 3);
  for (int x = 0; x < nx; ++x)
    for (int y = 0; y < ny; ++y)
      for (int z = 0; z < nz; ++z) {
        const std::size_t v = (static_cast<std::size_t>(x) * ny + y) * nz + z;
        const double c[3] = {x + 0.5, y + 0.5, z + 0.5};
        double q[3];
        for (int a = 0; a < 3; ++a)
          q[a] = ((w.r[a][0] * c[0] + w.r[a][1] * c[1]) + w.t[a]) + w.r[a][2] * c[2];
        const long fx = grid_index(std::floor(q[0]), nx);
        const long fy = grid_index(std::floor(q[1]), ny);
        const long fz = grid_index(std::floor(q[2]), nz);
        f.code[v] =
            static_cast<std::uint8_t>(code_at(labels, nx, ny, nz, unknown_label, fx, fy, fz));
        for (int a = 0; a < 3; ++a)
          f.offset[v * 3 + a] = static_cast<float>(q[a] - std::floor(q[a]) - 0.5);
        // Trilinear over the source centres: corners floor(q - 0.5) + {0, 1}, histogram in double.
        double hist[kGeoCodes] = {};
        long u0[3];
        double w1[3];
        for (int a = 0; a < 3; ++a) {
          const double u = q[a] - 0.5;
          u0[a] = grid_index(std::floor(u), a == 0 ? nx : a == 1 ? ny : nz);
          w1[a] = u - std::floor(u);
        }
        for (int dx = 0; dx < 2; ++dx)
          for (int dy = 0; dy < 2; ++dy)
            for (int dz = 0; dz < 2; ++dz) {
              const double wt =
                  ((dx ? w1[0] : 1 - w1[0]) * (dy ? w1[1] : 1 - w1[1])) * (dz ? w1[2] : 1 - w1[2]);
              hist[code_at(labels, nx, ny, nz, unknown_label, u0[0] + dx, u0[1] + dy,
                           u0[2] + dz)] += wt;
            }
        for (int k = 0; k < kGeoCodes; ++k) f.hist[v * kGeoCodes + k] = static_cast<float>(hist[k]);
      }
  return f;
}

GeoFeatures geo_features_history(const GeoSource* sources, int count, int nx, int ny, int nz,
                                 int unknown_label) {
  GeoFeatures f = geo_features(sources[0].labels, nx, ny, nz, unknown_label, sources[0].warp);
  if (count == 1) return f;
  std::vector<double> acc(f.hist.begin(), f.hist.end());
  for (int s = 1; s < count; ++s) {
    const GeoFeatures g =
        geo_features(sources[s].labels, nx, ny, nz, unknown_label, sources[s].warp);
    for (std::size_t i = 0; i < acc.size(); ++i) acc[i] += static_cast<double>(g.hist[i]);
  }
  for (std::size_t i = 0; i < acc.size(); ++i) f.hist[i] = static_cast<float>(acc[i] / count);
  return f;
}

std::vector<float> geo_project(const GeoFeatures& f, const float* code_embed, int e,
                               const float* token_embed, const std::uint8_t* token_class,
                               const float* w_in, const float* b_in, int channels) {
  const std::size_t n = f.code.size();
  const int in = e * (token_embed ? 2 : 1) + kGeoCodes + 3;
  std::vector<float> x(static_cast<std::size_t>(in));
  std::vector<float> h(n * channels);
  for (std::size_t v = 0; v < n; ++v) {
    int k = 0;
    for (int d = 0; d < e; ++d) x[k++] = code_embed[f.code[v] * e + d];
    for (int c = 0; c < kGeoCodes; ++c) x[k++] = f.hist[v * kGeoCodes + c];
    for (int a = 0; a < 3; ++a) x[k++] = f.offset[v * 3 + a];
    if (token_embed)
      for (int d = 0; d < e; ++d) x[k++] = token_embed[token_class[v] * e + d];
    for (int o = 0; o < channels; ++o) {
      double s = static_cast<double>(b_in[o]);
      for (int i = 0; i < in; ++i)
        s += static_cast<double>(w_in[o * in + i]) * static_cast<double>(x[i]);
      h[v * channels + o] = s > 0 ? static_cast<float>(s) : 0.0f;
    }
  }
  return h;
}

std::vector<float> depthwise3d(const std::vector<float>& in, int nx, int ny, int nz, int C,
                               const float* weight, int k, int d) {
  std::vector<float> out(in.size());
  const int r = k / 2;
  for (int x = 0; x < nx; ++x)
    for (int y = 0; y < ny; ++y)
      for (int z = 0; z < nz; ++z)
        for (int c = 0; c < C; ++c) {
          double s = 0;
          for (int i = 0; i < k; ++i)
            for (int j = 0; j < k; ++j)
              for (int l = 0; l < k; ++l) {
                const int xx = x + (i - r) * d, yy = y + (j - r) * d, zz = z + (l - r) * d;
                if (xx < 0 || yy < 0 || zz < 0 || xx >= nx || yy >= ny || zz >= nz) continue;
                s += static_cast<double>(weight[((c * k + i) * k + j) * k + l]) *
                     static_cast<double>(
                         in[((static_cast<std::size_t>(xx) * ny + yy) * nz + zz) * C + c]);
              }
          out[((static_cast<std::size_t>(x) * ny + y) * nz + z) * C + c] = static_cast<float>(s);
        }
  return out;
}

std::vector<std::uint8_t> geo_finish(std::vector<float>& logits, int classes,
                                     const std::vector<std::uint8_t>& code, float prior_scale) {
  std::vector<std::uint8_t> labels(code.size());
  for (std::size_t v = 0; v < code.size(); ++v) {
    float* l = logits.data() + v * classes;
    l[code[v] >= classes ? 0 : code[v]] += prior_scale;
    int best = 0;
    for (int c = 1; c < classes; ++c)
      if (l[c] > l[best]) best = c;
    labels[v] = static_cast<std::uint8_t>(best);
  }
  return labels;
}

std::vector<std::uint8_t> geo_finish_history(std::vector<float>& logits, int classes,
                                             const GeoFeatures& f, bool soft, float empty_scale,
                                             bool unknown_only, float prior_scale) {
  std::vector<std::uint8_t> labels(f.code.size());
  for (std::size_t v = 0; v < f.code.size(); ++v) {
    float* l = logits.data() + v * classes;
    const float* hist = f.hist.data() + v * kGeoCodes;
    bool known = false;
    for (int c = 0; c < classes; ++c) known = known || hist[c] > 0.0f;
    const int nearest = f.code[v] >= classes ? 0 : f.code[v];
    for (int c = 0; c < classes; ++c) {
      float p = soft ? hist[c] : (c == nearest ? 1.0f : 0.0f);
      if (soft && c == 0) p = hist[0] * empty_scale;
      l[c] = unknown_only && known ? prior_scale * p : l[c] + prior_scale * p;
    }
    int best = 0;
    for (int c = 1; c < classes; ++c)
      if (l[c] > l[best]) best = c;
    labels[v] = static_cast<std::uint8_t>(best);
  }
  return labels;
}

}  // namespace occwm::kernels::ref
