// The aligned world model's history warp and voxel finish (kernels/aligned.h). The warp's
// per-voxel arithmetic is aligned_detail.h's; on AVX-512 the sources' histograms of eight voxels
// of a column are accumulated in vector lanes (aligned_avx512.cpp), with the same results.
#include "kernels/aligned.h"

#include <algorithm>
#include <cmath>

#include "kernels/aligned_avx512.h"
#include "kernels/aligned_detail.h"
#include "kernels/dispatch.h"
#include "kernels/geo_grid.h"
#include "kernels/parallel.h"

namespace occwm::kernels {
namespace {

using aligned_detail::kLanes;
using geo_detail::argmax_lowest;

// kAvx512: each run of voxels tries the AVX-512 votes and finish first (they decline shapes they
// do not take, and the run then takes the per-voxel loop).
template <bool kAvx512>
bool input_rows(int cx0, int cx1, const AlignedInputsArgs& a) {
  const GeoSource* src = a.sources;
  const int count = a.count;
  const AlignedShape& s = *a.shape;
  const AlignedPrior& rule = *a.rule;
  float *features = a.features, *prior = a.prior, *known = a.known;
  const int K = s.classes, codes = s.codes(), nz = s.nz, F = s.features(), p = s.pool;
  const float inv_cell = 1.0f / static_cast<float>(p * p);
  const float log_eps = std::log(rule.eps);
  for (int cx = cx0; cx < cx1; ++cx)
    for (int cy = 0; cy < s.cells_y(); ++cy) {
      float* feat = features + (static_cast<long>(cx) * s.cells_y() + cy) * F;
      for (int f = 0; f < F; ++f) feat[f] = 0.0f;
      for (int px = 0; px < p; ++px)
        for (int py = 0; py < p; ++py) {
          const int x = cx * p + px, y = cy * p + py;
          // kLanes voxels of the column at a time: the sources' histograms summed per voxel
          // (newest first), then each voxel's vote.
          for (int z0 = 0; z0 < nz; z0 += kLanes) {
            const int lanes = std::min(kLanes, nz - z0);
            // Code-major: acc[k][l], lane l the voxel z0 + l.
            alignas(64) double acc[kAlignedMaxCodes][kLanes];
            alignas(64) float newest[kAlignedMaxCodes][kLanes];
            for (int k = 0; k < codes; ++k)  // only the codes in use
              for (int l = 0; l < kLanes; ++l) {
                acc[k][l] = 0.0;
                newest[k][l] = 0.0f;
              }
            if (!kAvx512 || !avx512::aligned_votes(src, count, s, x, y, z0, lanes, acc, newest)) {
              for (int l = 0; l < lanes; ++l) {
                const double c[3] = {x + 0.5, y + 0.5, z0 + l + 0.5};
                for (int i = 0; i < count; ++i) {
                  double q[3];
                  aligned_detail::source_point(src[i].warp, c[0], c[1], c[2], q);
                  aligned_detail::add_histogram(src[i].labels, s, q, &acc[0][l],
                                                i == 0 ? &newest[0][l] : nullptr, kLanes);
                }
              }
            }
            const long v0 = (static_cast<long>(x) * s.ny + y) * nz + z0;
            if (!kAvx512 || !avx512::aligned_finish_lanes(
                                acc, newest, count, s, rule, log_eps, z0, lanes, feat,
                                prior + v0 * K, known != nullptr ? known + v0 : nullptr)) {
              for (int l = 0; l < lanes; ++l)
                aligned_detail::finish_voxel(&acc[0][l], &newest[0][l], kLanes, count, s, rule,
                                             log_eps, z0 + l, feat, prior + (v0 + l) * K,
                                             known != nullptr ? known + v0 + l : nullptr);
            }
          }
        }
      for (int f = 0; f < F; ++f) feat[f] *= inv_cell;
    }
  return true;
}

constexpr Impl<AlignedInputsFn> kAlignedInputs[] = {
    {Isa::kAvx512, Precision::kFp32, "avx512", input_rows<true>},
    {Isa::kPortable, Precision::kFp32, "portable", input_rows<false>},
};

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
  const AlignedInputsArgs args{sources, count, &s, &prior_rule, features, prior, known};
  parallel_ranges(
      s.cells_x(), exec.threads,
      [&](int x0, int x1) {
        run_first(aligned_inputs_table(), exec.isa, Precision::kFp32, x0, x1, args);
      },
      static_cast<long>(s.nx) * s.ny * s.nz * (s.codes() + 40L * count));
}

void aligned_finish(const float* decoded, const float* prior, const float* known,
                    const AlignedShape& s, float prior_scale, float gate_power,
                    const AlignedFusion* fusion, int label_classes, float* logits,
                    std::uint8_t* labels, const Exec& exec) noexcept {
  if (fusion != nullptr && (fusion->hidden < 1 || fusion->hidden > kAlignedMaxFusion)) return;
  if (fusion != nullptr && fusion->known_input && known == nullptr) return;
  if (gate_power > 0.0f && decoded != nullptr && known == nullptr) return;
  if (decoded == nullptr) fusion = nullptr;  // the ablation: the prior alone
  const int K = s.classes;
  const int n = label_classes < 1 || label_classes > K ? K : label_classes;
  const AlignedFinishArgs args{decoded,    prior,  known, &s,     prior_scale,
                               gate_power, fusion, n,     logits, labels};
  parallel_ranges(
      s.nx, exec.threads,
      [&](int x0, int x1) {
        run_first(aligned_finish_table(), exec.isa, Precision::kFp32, x0, x1, args);
      },
      static_cast<long>(s.nx) * s.ny * s.nz * K * 3);
}

namespace {

bool finish_rows_portable(int x0, int x1, const AlignedFinishArgs& a) {
  const AlignedShape& s = *a.shape;
  const float *decoded = a.decoded, *prior = a.prior, *known = a.known;
  const AlignedFusion* fusion = a.fusion;
  const float prior_scale = a.prior_scale, gate_power = a.gate_power;
  const bool gated = gate_power > 0.0f && decoded != nullptr;
  const int K = s.classes, nz = s.nz, p = s.pool;
  const long per_cell = static_cast<long>(p) * p * nz * K;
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
          const float* d = decoded + cell + (static_cast<long>((x % p) * p + (y % p)) * nz + z) * K;
          // The residual, and without a gate the prior in it (the reference's order).
          for (int c = 0; c < K; ++c) l[c] = gated ? d[c] : d[c] + prior_scale * pr[c];
          if (fusion != nullptr && fusion->output != nullptr) {
            const float* f = fusion->output + v * K;
            for (int c = 0; c < K; ++c) l[c] += f[c];
          } else if (fusion != nullptr) {
            float h[kAlignedMaxFusion];
            fuse_hidden(*fusion, K, d, pr, fusion->known_input ? known[v] : 0.0f, h);
            fuse_out(*fusion, K, h, l);
          }
          if (gated) {
            const float g = std::pow(1.0f - std::clamp(known[v], 0.0f, 1.0f), gate_power);
            for (int c = 0; c < K; ++c) l[c] = prior_scale * pr[c] + g * l[c];
          }
        }
        if (a.logits != nullptr)
          for (int c = 0; c < K; ++c) a.logits[v * K + c] = l[c];
        if (a.labels != nullptr) a.labels[v] = argmax_lowest(l, a.label_classes);
      }
    }
  return true;
}

bool finish_rows_avx512(int x0, int x1, const AlignedFinishArgs& a) {
  return avx512::aligned_finish_rows(x0, x1, a.decoded, a.prior, a.known, *a.shape, a.prior_scale,
                                     a.gate_power, a.fusion, a.label_classes, a.logits, a.labels);
}

constexpr Impl<AlignedFinishFn> kAlignedFinish[] = {
    {Isa::kAvx512, Precision::kFp32, "avx512", finish_rows_avx512},
    {Isa::kPortable, Precision::kFp32, "portable", finish_rows_portable},
};

}  // namespace

std::span<const Impl<AlignedInputsFn>> aligned_inputs_table() noexcept { return kAlignedInputs; }
std::span<const Impl<AlignedFinishFn>> aligned_finish_table() noexcept { return kAlignedFinish; }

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
