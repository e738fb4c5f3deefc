#include "kernels/reference.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace occwm::kernels::ref {
namespace {

double D(float x) { return static_cast<double>(x); }
double D(const float* p, std::size_t i, double fallback) { return p ? D(p[i]) : fallback; }

}  // namespace

Image conv2d(const Image& in, const float* weight, const float* bias, int cout, int k, int stride,
             int pad) {
  const int oh = (in.h + 2 * pad - k) / stride + 1;
  const int ow = (in.w + 2 * pad - k) / stride + 1;
  Image out(oh, ow, cout);
  for (int x = 0; x < oh; ++x)
    for (int y = 0; y < ow; ++y)
      for (int o = 0; o < cout; ++o) {
        double s = D(bias, o, 0.0);
        for (int i = 0; i < in.c; ++i)
          for (int dx = 0; dx < k; ++dx)
            for (int dy = 0; dy < k; ++dy) {
              const int ix = x * stride + dx - pad, iy = y * stride + dy - pad;
              if (ix < 0 || iy < 0 || ix >= in.h || iy >= in.w) continue;
              const std::size_t wi = ((static_cast<std::size_t>(o) * in.c + i) * k + dx) * k + dy;
              s += D(weight[wi]) * D(in.at(ix, iy, i));
            }
        out.at(x, y, o) = static_cast<float>(s);
      }
  return out;
}

Image causal_conv3d(const std::vector<Image>& frames, const float* weight, const float* bias,
                    int cout, int kt, int kx, int ky) {
  const Image& f0 = frames.front();
  Image out(f0.h, f0.w, cout);
  const int px = kx / 2, py = ky / 2;
  for (int x = 0; x < f0.h; ++x)
    for (int y = 0; y < f0.w; ++y)
      for (int o = 0; o < cout; ++o) {
        double s = D(bias, o, 0.0);
        for (int i = 0; i < f0.c; ++i)
          for (int t = 0; t < kt; ++t)
            for (int dx = 0; dx < kx; ++dx)
              for (int dy = 0; dy < ky; ++dy) {
                const int ix = x + dx - px, iy = y + dy - py;
                if (ix < 0 || iy < 0 || ix >= f0.h || iy >= f0.w) continue;
                const std::size_t wi =
                    (((static_cast<std::size_t>(o) * f0.c + i) * kt + t) * kx + dx) * ky + dy;
                s += D(weight[wi]) * D(frames[t].at(ix, iy, i));
              }
        out.at(x, y, o) = static_cast<float>(s);
      }
  return out;
}

std::vector<float> linear(const std::vector<float>& x, int in, const float* weight,
                          const float* bias, int out) {
  const std::size_t rows = x.size() / in;
  std::vector<float> y(rows * out);
  for (std::size_t r = 0; r < rows; ++r)
    for (int o = 0; o < out; ++o) {
      double s = D(bias, o, 0.0);
      for (int i = 0; i < in; ++i)
        s += D(weight[static_cast<std::size_t>(o) * in + i]) * D(x[r * in + i]);
      y[r * out + o] = static_cast<float>(s);
    }
  return y;
}

Image group_norm(const Image& in, int groups, float eps, const float* gamma, const float* beta) {
  Image out(in.h, in.w, in.c);
  const int per = in.c / groups;
  const double n = static_cast<double>(in.h) * in.w * per;
  for (int g = 0; g < groups; ++g) {
    double s = 0.0;
    for (int x = 0; x < in.h; ++x)
      for (int y = 0; y < in.w; ++y)
        for (int c = g * per; c < (g + 1) * per; ++c) s += D(in.at(x, y, c));
    const double mean = s / n;
    double q = 0.0;
    for (int x = 0; x < in.h; ++x)
      for (int y = 0; y < in.w; ++y)
        for (int c = g * per; c < (g + 1) * per; ++c) q += std::pow(D(in.at(x, y, c)) - mean, 2);
    const double rstd = 1.0 / std::sqrt(q / n + D(eps));
    for (int x = 0; x < in.h; ++x)
      for (int y = 0; y < in.w; ++y)
        for (int c = g * per; c < (g + 1) * per; ++c)
          out.at(x, y, c) =
              static_cast<float>((D(in.at(x, y, c)) - mean) * rstd * D(gamma[c]) + D(beta[c]));
  }
  return out;
}

void silu(std::vector<float>& x) {
  for (float& v : x) v = static_cast<float>(D(v) / (1.0 + std::exp(-D(v))));
}

void relu(std::vector<float>& x) {
  for (float& v : x) v = std::max(v, 0.0f);
}

std::vector<float> residual_layer_norm(const std::vector<float>& x, int channels,
                                       const float* alpha, const float* res, float eps,
                                       const float* mul, const float* add) {
  std::vector<float> out(x.size());
  const std::size_t rows = x.size() / channels;
  std::vector<double> t(channels);
  for (std::size_t r = 0; r < rows; ++r) {
    double s = 0.0;
    for (int c = 0; c < channels; ++c) {
      const std::size_t i = r * channels + c;
      t[c] = D(alpha, c, 1.0) * D(x[i]) + D(res, i, 0.0);
      s += t[c];
    }
    const double m = s / channels;
    double q = 0.0;
    for (int c = 0; c < channels; ++c) q += (t[c] - m) * (t[c] - m);
    const double rstd = 1.0 / std::sqrt(q / channels + D(eps));
    for (int c = 0; c < channels; ++c)
      out[r * channels + c] = static_cast<float>((t[c] - m) * rstd * D(mul[c]) + D(add, c, 0.0));
  }
  return out;
}

std::vector<float> attention(const std::vector<float>& q,
                             const std::vector<std::vector<float>>& keys,
                             const std::vector<std::vector<float>>& values, int cells, int heads,
                             int head_dim, const float* slopes) {
  const int dim = heads * head_dim;
  const int n = static_cast<int>(keys.size());
  std::vector<float> out(q.size());
  std::vector<double> p(n);
  for (int cell = 0; cell < cells; ++cell)
    for (int h = 0; h < heads; ++h) {
      const std::size_t off = static_cast<std::size_t>(cell) * dim + h * head_dim;
      double mx = -std::numeric_limits<double>::infinity();
      for (int j = 0; j < n; ++j) {
        double dot = 0.0;
        for (int d = 0; d < head_dim; ++d) dot += D(q[off + d]) * D(keys[j][off + d]);
        p[j] = dot / std::sqrt(static_cast<double>(head_dim)) - D(slopes[h]) * (n - 1 - j);
        mx = std::max(mx, p[j]);
      }
      double sum = 0.0;
      for (int j = 0; j < n; ++j) sum += (p[j] = std::exp(p[j] - mx));
      for (int d = 0; d < head_dim; ++d) {
        double o = 0.0;
        for (int j = 0; j < n; ++j) o += p[j] / sum * D(values[j][off + d]);
        out[off + d] = static_cast<float>(o);
      }
    }
  return out;
}

std::vector<float> embedding(const std::vector<std::int32_t>& rows, const float* table, int dim) {
  std::vector<float> out(rows.size() * dim);
  for (std::size_t r = 0; r < rows.size(); ++r)
    for (int d = 0; d < dim; ++d)
      out[r * dim + d] = table[static_cast<std::size_t>(rows[r]) * dim + d];
  return out;
}

std::vector<std::int32_t> nearest_code(const std::vector<float>& z, int dim, const float* codebook,
                                       int codes) {
  const std::size_t n = z.size() / dim;
  std::vector<std::int32_t> out(n);
  for (std::size_t r = 0; r < n; ++r) {
    double best = std::numeric_limits<double>::infinity();
    for (int k = 0; k < codes; ++k) {
      double d2 = 0.0;
      for (int d = 0; d < dim; ++d) {
        const double diff = D(z[r * dim + d]) - D(codebook[static_cast<std::size_t>(k) * dim + d]);
        d2 += diff * diff;
      }
      if (d2 < best) {
        best = d2;
        out[r] = k;
      }
    }
  }
  return out;
}

Image upsample2x(const Image& in) {
  Image out(in.h * 2, in.w * 2, in.c);
  for (int x = 0; x < out.h; ++x)
    for (int y = 0; y < out.w; ++y)
      for (int c = 0; c < in.c; ++c) out.at(x, y, c) = in.at(x / 2, y / 2, c);
  return out;
}

std::vector<std::int32_t> argmax_rows(const std::vector<float>& x, int n) {
  std::vector<std::int32_t> out(x.size() / n);
  for (std::size_t r = 0; r < out.size(); ++r) {
    const auto row = x.begin() + static_cast<std::ptrdiff_t>(r * n);
    out[r] = static_cast<std::int32_t>(std::max_element(row, row + n) - row);
  }
  return out;
}

std::vector<float> softmax_rows(const std::vector<float>& x, int n) {
  std::vector<float> out(x.size());
  for (std::size_t r = 0; r < x.size() / n; ++r) {
    double mx = -std::numeric_limits<double>::infinity(), sum = 0.0;
    for (int j = 0; j < n; ++j) mx = std::max(mx, D(x[r * n + j]));
    for (int j = 0; j < n; ++j) sum += std::exp(D(x[r * n + j]) - mx);
    for (int j = 0; j < n; ++j)
      out[r * n + j] = static_cast<float>(std::exp(D(x[r * n + j]) - mx) / sum);
  }
  return out;
}

}  // namespace occwm::kernels::ref
