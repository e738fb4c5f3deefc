#include "kernels/ops.h"

#include <algorithm>
#include <cmath>

#include "kernels/activation.h"
#include "kernels/dispatch.h"
#include "kernels/fast_math.h"
#include "kernels/limits.h"
#include "kernels/ops_avx512.h"
#include "kernels/parallel.h"

namespace occwm::kernels {
void group_norm(const FeatureMap& in, int groups, float eps, const float* gamma, const float* beta,
                bool silu_after, const FeatureMap& out, double* partial,
                const Exec& exec) noexcept {
  const int channels = in.channels;
  const int per_group = channels / groups;
  parallel_ranges(
      in.h, exec.threads,
      [&](int x0, int x1) {
        // Per channel along the row first (independent sums the compiler vectorises; per
        // pixel, a group's few channels made one short dependent chain), then per group.
        double cs[kMaxNormChannels], cq[kMaxNormChannels];
        for (int x = x0; x < x1; ++x) {
          std::fill(cs, cs + channels, 0.0);
          std::fill(cq, cq + channels, 0.0);
          for (int y = 0; y < in.w; ++y) {
            const float* p = in.at(x, y);
            for (int c = 0; c < channels; ++c) {
              const double v = static_cast<double>(p[c]);
              cs[c] += v;
              cq[c] += v * v;
            }
          }
          double* ps = partial + static_cast<long>(x) * groups * 2;
          for (int g = 0; g < groups; ++g) {
            double s = 0.0, q = 0.0;
            for (int c = g * per_group; c < (g + 1) * per_group; ++c) {
              s += cs[c];
              q += cq[c];
            }
            ps[2 * g] = s;
            ps[2 * g + 1] = q;
          }
        }
      },
      static_cast<long>(in.h) * in.w * channels);
  float mean[kMaxNormChannels], scale[kMaxNormChannels];
  const double count = static_cast<double>(in.h) * in.w * per_group;
  for (int g = 0; g < groups; ++g) {
    double s = 0.0, q = 0.0;
    for (int x = 0; x < in.h; ++x) {
      s += partial[(static_cast<long>(x) * groups + g) * 2];
      q += partial[(static_cast<long>(x) * groups + g) * 2 + 1];
    }
    const double m = s / count;
    const double var = std::max(q / count - m * m, 0.0);
    const double rstd = 1.0 / std::sqrt(var + static_cast<double>(eps));
    for (int c = g * per_group; c < (g + 1) * per_group; ++c) {
      mean[c] = static_cast<float>(m);
      scale[c] = static_cast<float>(rstd * static_cast<double>(gamma[c]));
    }
  }
  parallel_ranges(
      in.h, exec.threads,
      [&](int x0, int x1) {
        for (int x = x0; x < x1; ++x) {
          for (int y = 0; y < in.w; ++y) {
            const float* p = in.at(x, y);
            float* o = out.at(x, y);
            for (int c = 0; c < channels; ++c) o[c] = (p[c] - mean[c]) * scale[c] + beta[c];
            if (silu_after) silu_row(o, channels, exec.isa);
          }
        }
      },
      static_cast<long>(in.h) * in.w * channels * (silu_after ? 8 : 1));
}

namespace {

constexpr int kLanes = 8;

// sum_c v_c (square false) or sum_c (v_c - m)^2 in double: channel c in partial c % kLanes,
// the partials added in a fixed order. (One dependent chain per row kept LayerNorm waiting on
// its adds.)
double lane_sum(const float* v, int n, double m, bool square) {
  double part[kLanes] = {};
  int c = 0;
  for (; c + kLanes <= n; c += kLanes) {
    for (int l = 0; l < kLanes; ++l) {
      const double d = static_cast<double>(v[c + l]) - m;
      part[l] += square ? d * d : d;
    }
  }
  for (int l = 0; c + l < n; ++l) {
    const double d = static_cast<double>(v[c + l]) - m;
    part[l] += square ? d * d : d;
  }
  double s = 0.0;
  for (int l = 0; l < kLanes; ++l) s += part[l];
  return s;
}

}  // namespace

void residual_layer_norm(int rows, int channels, const float* x, const float* alpha,
                         const float* res, float eps, const float* mul, const float* add,
                         float* out, const Exec& exec) noexcept {
  parallel_ranges(
      rows, exec.threads,
      [&](int r0, int r1) {
        float t[kMaxNormChannels];
        for (int r = r0; r < r1; ++r) {
          const float* xr = x + static_cast<long>(r) * channels;
          const float* rr = res ? res + static_cast<long>(r) * channels : nullptr;
          for (int c = 0; c < channels; ++c) {
            float v = alpha ? alpha[c] * xr[c] : xr[c];
            if (rr) v += rr[c];
            t[c] = v;
          }
          // Sums in kLanes independent partials (channel c in partial c % kLanes), added in a
          // fixed order: one dependent chain per row kept the kernel waiting on its adds.
          const double m = lane_sum(t, channels, 0.0, false) / channels;
          const double q = lane_sum(t, channels, m, true);
          const float rstd =
              static_cast<float>(1.0 / std::sqrt(q / channels + static_cast<double>(eps)));
          const float mf = static_cast<float>(m);
          float* o = out + static_cast<long>(r) * channels;
          for (int c = 0; c < channels; ++c) {
            const float n = (t[c] - mf) * rstd;
            o[c] = add ? n * mul[c] + add[c] : n * mul[c];
          }
        }
      },
      static_cast<long>(rows) * channels * 4);
}

namespace {

bool attention_portable(int c0, int c1, const AttentionArgs& a) {
  const int dim = a.heads * a.head_dim;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(a.head_dim)));
  float p[kMaxAttentionKeys];
  for (int cell = c0; cell < c1; ++cell) {
    const long base = static_cast<long>(cell) * dim;
    for (int h = 0; h < a.heads; ++h) {
      const long off = base + h * a.head_dim;
      const float* qh = a.q + off;
      float mx = -INFINITY;
      for (int j = 0; j < a.n; ++j) {
        const float* k = a.keys[j] + off;
        float dot = 0.0f;
        for (int d = 0; d < a.head_dim; ++d) dot += qh[d] * k[d];
        const float sc = dot * scale - a.slopes[h] * static_cast<float>(a.n - 1 - j);
        p[j] = sc;
        mx = std::max(mx, sc);
      }
      float sum = 0.0f;
      for (int j = 0; j < a.n; ++j) {
        p[j] = std::exp(p[j] - mx);
        sum += p[j];
      }
      const float inv = 1.0f / sum;
      float* o = a.out + off;
      for (int d = 0; d < a.head_dim; ++d) o[d] = 0.0f;
      for (int j = 0; j < a.n; ++j) {
        const float w = p[j] * inv;
        const float* v = a.values[j] + off;
        for (int d = 0; d < a.head_dim; ++d) o[d] += w * v[d];
      }
    }
  }
  return true;
}

bool attention_avx512(int c0, int c1, const AttentionArgs& a) {
  return avx512::cell_attention(c0, c1, a.heads, a.head_dim, a.q, a.keys, a.values, a.n, a.slopes,
                                a.out);
}

constexpr Impl<AttentionFn> kAttention[] = {
    {Isa::kAvx512, Precision::kFp32, "avx512", attention_avx512},
    {Isa::kPortable, Precision::kFp32, "portable", attention_portable},
};

}  // namespace

std::span<const Impl<AttentionFn>> attention_table() noexcept { return kAttention; }

void cell_attention(int cells, int heads, int head_dim, const float* q, const float* const* keys,
                    const float* const* values, int n, const float* slopes, float* out,
                    const Exec& exec) noexcept {
  const AttentionArgs args{heads, head_dim, q, keys, values, n, slopes, out};
  parallel_ranges(
      cells, exec.threads,
      [&](int c0, int c1) {
        run_first(attention_table(), exec.isa, Precision::kFp32, c0, c1, args);
      },
      static_cast<long>(cells) * heads * head_dim * n * 4);
}

void channel_affine(const float* in, int in_stride, const float* scale, const float* shift,
                    const FeatureMap& out, const Exec& exec) noexcept {
  parallel_ranges(
      out.h, exec.threads,
      [&](int x0, int x1) {
        for (int x = x0; x < x1; ++x) {
          for (int y = 0; y < out.w; ++y) {
            const float* p = in + (static_cast<long>(x) * out.w + y) * in_stride;
            float* o = out.at(x, y);
            for (int c = 0; c < out.channels; ++c) o[c] = p[c] * scale[c] + shift[c];
          }
        }
      },
      static_cast<long>(out.h) * out.w * out.channels);
}

void embed_tokens(const std::int32_t* tokens, const float* table, const FeatureMap& out,
                  const Exec& exec) noexcept {
  parallel_ranges(
      out.h, exec.threads,
      [&](int x0, int x1) {
        for (int x = x0; x < x1; ++x) {
          for (int y = 0; y < out.w; ++y) {
            const float* src = table + static_cast<long>(tokens[x * out.w + y]) * out.channels;
            std::copy(src, src + out.channels, out.at(x, y));
          }
        }
      },
      static_cast<long>(out.h) * out.w * out.channels);
}

namespace {

bool best_portable(int r0, int r1, int n, const float* scores, bool max, std::int32_t* out) {
  for (int r = r0; r < r1; ++r) {
    const float* s = scores + static_cast<long>(r) * n;
    int best = 0;
    for (int j = 1; j < n; ++j)
      if (max ? s[j] > s[best] : s[j] < s[best]) best = j;
    out[r] = best;
  }
  return true;
}

// The vector scan leaves a row holding NaN to the sequential one (its out[r] is -1).
bool best_avx512(int r0, int r1, int n, const float* scores, bool max, std::int32_t* out) {
  int nan_rows = 0;
  if (!avx512::best_in_rows(r0, r1, n, scores, max, out, &nan_rows)) return false;
  for (int r = r0; r < r1 && nan_rows > 0; ++r)
    if (out[r] < 0) {
      best_portable(r, r + 1, n, scores, max, out);
      --nan_rows;
    }
  return true;
}

constexpr Impl<BestInRowsFn> kBestInRows[] = {
    {Isa::kAvx512, Precision::kFp32, "avx512", best_avx512},
    {Isa::kPortable, Precision::kFp32, "portable", best_portable},
};

void best_in_rows(int rows, int n, const float* scores, bool max, std::int32_t* out,
                  const Exec& exec) noexcept {
  parallel_ranges(
      rows, exec.threads,
      [&](int r0, int r1) {
        run_first(best_in_rows_table(), exec.isa, Precision::kFp32, r0, r1, n, scores, max, out);
      },
      static_cast<long>(rows) * n);
}

}  // namespace

std::span<const Impl<BestInRowsFn>> best_in_rows_table() noexcept { return kBestInRows; }

void argmin_rows(int rows, int n, const float* scores, std::int32_t* out,
                 const Exec& exec) noexcept {
  best_in_rows(rows, n, scores, false, out, exec);
}

void argmax_rows(int rows, int n, const float* scores, std::int32_t* out,
                 const Exec& exec) noexcept {
  best_in_rows(rows, n, scores, true, out, exec);
}

void softmax_rows(int rows, int n, const float* in, float* out, const Exec& exec) noexcept {
  parallel_ranges(
      rows, exec.threads,
      [&](int r0, int r1) {
        for (int r = r0; r < r1; ++r) {
          const float* s = in + static_cast<long>(r) * n;
          float* o = out + static_cast<long>(r) * n;
          float mx = s[0];
          for (int j = 1; j < n; ++j) mx = std::max(mx, s[j]);
          float sum = 0.0f;
          for (int j = 0; j < n; ++j) {
            o[j] = std::exp(s[j] - mx);
            sum += o[j];
          }
          const float inv = 1.0f / sum;
          for (int j = 0; j < n; ++j) o[j] *= inv;
        }
      },
      static_cast<long>(rows) * n * 8);
}

namespace {

// Logits, labels and probabilities (each optional) of the voxels of cells [c0, c1).
void classify_rows(int c0, int c1, int depth, int dim, int classes, const float* features,
                   long stride, const float* weight, const float* bias, std::uint8_t* labels,
                   float* probs, float* logits) noexcept {
  float l[kMaxClasses];
  for (int cell = c0; cell < c1; ++cell) {
    const float* f = features + cell * stride;
    for (int z = 0; z < depth; ++z, f += dim) {
      const long v = static_cast<long>(cell) * depth + z;
      int best = 0;
      for (int k = 0; k < classes; ++k) {
        float s = bias[k];
        const float* w = weight + k * dim;
        for (int d = 0; d < dim; ++d) s += w[d] * f[d];
        l[k] = s;
        if (s > l[best]) best = k;
      }
      if (labels) labels[v] = static_cast<std::uint8_t>(best);
      if (logits) std::copy(l, l + classes, logits + v * classes);
      if (probs) {
        const float mx = l[best];
        float sum = 0.0f;
        float* p = probs + v * classes;
        for (int k = 0; k < classes; ++k) {
          p[k] = exp_fast(l[k] - mx);
          sum += p[k];
        }
        const float inv = 1.0f / sum;
        for (int k = 0; k < classes; ++k) p[k] *= inv;
      }
    }
  }
}

bool classify_labels_portable(int c0, int c1, const ClassifyArgs& a) {
  classify_rows(c0, c1, a.depth, a.dim, a.classes, a.features, a.stride, a.weight, a.bias, a.labels,
                nullptr, nullptr);
  return true;
}

bool classify_labels_avx512(int c0, int c1, const ClassifyArgs& a) {
  return avx512::classify_labels(c0, c1, a.depth, a.dim, a.classes, a.features, a.stride, a.weight,
                                 a.bias, a.labels);
}

constexpr Impl<ClassifyFn> kClassifyLabels[] = {
    {Isa::kAvx512, Precision::kFp32, "avx512", classify_labels_avx512},
    {Isa::kPortable, Precision::kFp32, "portable", classify_labels_portable},
};

}  // namespace

std::span<const Impl<ClassifyFn>> classify_labels_table() noexcept { return kClassifyLabels; }

void classify_voxels(int cells, int depth, int dim, int classes, const float* features, long stride,
                     const float* weight, const float* bias, std::uint8_t* labels, float* probs,
                     float* logits, const Exec& exec) noexcept {
  const ClassifyArgs args{depth, dim, classes, features, stride, weight, bias, labels};
  const bool labels_only = labels != nullptr && probs == nullptr && logits == nullptr;
  parallel_ranges(cells, exec.threads, [&](int c0, int c1) {
    if (labels_only)
      run_first(classify_labels_table(), exec.isa, Precision::kFp32, c0, c1, args);
    else
      classify_rows(c0, c1, depth, dim, classes, features, stride, weight, bias, labels, probs,
                    logits);
  });
}

void clear_border(const FeatureMap& m) noexcept {
  if (m.pad == 0) return;
  const int pw = m.padded_w(), ph = m.h + 2 * m.pad;
  const long row = static_cast<long>(pw) * m.stride;
  for (int x = 0; x < ph; ++x) {
    float* r = m.data + x * row;
    if (x < m.pad || x >= m.pad + m.h) {
      std::fill(r, r + row, 0.0f);
    } else {
      std::fill(r, r + static_cast<long>(m.pad) * m.stride, 0.0f);
      std::fill(r + static_cast<long>(m.pad + m.w) * m.stride, r + row, 0.0f);
    }
  }
}

void silu_inplace(float* x, long n, const Exec& exec) noexcept {
  constexpr long kChunk = 4096;
  const int chunks = static_cast<int>((n + kChunk - 1) / kChunk);
  parallel_ranges(
      chunks, exec.threads,
      [&](int b0, int b1) {
        const long e = std::min(n, b1 * kChunk);
        silu_row(x + b0 * kChunk, e - b0 * kChunk, exec.isa);
      },
      n * 8);
}

void linear_vector(const float* w, const float* b, int out, int in, const float* x,
                   float* y) noexcept {
  for (int o = 0; o < out; ++o) {
    double s = b ? static_cast<double>(b[o]) : 0.0;
    const float* wr = w + static_cast<long>(o) * in;
    for (int i = 0; i < in; ++i) s += static_cast<double>(wr[i]) * static_cast<double>(x[i]);
    y[o] = static_cast<float>(s);
  }
}

}  // namespace occwm::kernels
