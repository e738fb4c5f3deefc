// The int8 GEMM (gemm_int8.h): weight packing, activation quantisation, the portable loop and
// the dispatch table.
#include "kernels/gemm_int8.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "kernels/activation.h"
#include "kernels/dispatch.h"
#include "kernels/parallel.h"

namespace occwm::kernels {

PackedInt8 pack_int8_nk(std::span<const float> w_nk, int n, int k, std::span<const float> bias) {
  if (n <= 0 || k <= 0 || k % 4 != 0 ||
      w_nk.size() != static_cast<std::size_t>(n) * static_cast<std::size_t>(k))
    throw std::invalid_argument("pack_int8_nk: weight size is not n x k with k a multiple of 4");
  if (!bias.empty() && bias.size() != static_cast<std::size_t>(n))
    throw std::invalid_argument("pack_int8_nk: bias size does not match n");
  PackedInt8 p;
  p.k = k;
  p.n = n;
  p.panels = (n + kPanel - 1) / kPanel;
  const std::size_t cols = static_cast<std::size_t>(p.panels) * kPanel;
  p.data.assign(cols * static_cast<std::size_t>(k), 0);
  p.scale.assign(cols, 1.0f);
  p.colsum.assign(cols, 0);
  if (!bias.empty()) {
    p.bias.assign(cols, 0.0f);
    std::copy(bias.begin(), bias.end(), p.bias.begin());
  }
  for (int col = 0; col < n; ++col) {
    const float* w = w_nk.data() + static_cast<std::size_t>(col) * k;
    float amax = 0.0f;
    for (int i = 0; i < k; ++i) amax = std::max(amax, std::fabs(w[i]));
    if (!std::isfinite(amax)) throw std::invalid_argument("pack_int8_nk: a non-finite weight");
    const float sb = amax > 0.0f ? amax / 127.0f : 1.0f;
    p.scale[col] = sb;
    const int panel = col / kPanel, j = col % kPanel;
    std::int32_t sum = 0;
    for (int i = 0; i < k; ++i) {
      const float q = std::clamp(std::nearbyint(w[i] / sb), -127.0f, 127.0f);
      const auto qi = static_cast<std::int8_t>(q);
      sum += qi;
      const std::size_t at =
          ((static_cast<std::size_t>(panel) * (k / 4) + i / 4) * kPanel + j) * 4 + i % 4;
      p.data[at] = qi;
    }
    p.colsum[col] = sum;
  }
  return p;
}

bool int8_applies(const Int8GemmCall& c) noexcept {
  return c.m > 0 && c.b != nullptr && c.b->panels > 0 && c.seg != nullptr && c.nseg > 0 &&
         c.seg_len > 0 && c.seg_len % 4 == 0 && static_cast<long>(c.nseg) * c.seg_len == c.b->k &&
         c.b->k <= kMaxInt8K && c.a_zero >= 0 && c.a_zero <= 255 && c.out != nullptr;
}

namespace {

constexpr int kInt8Mr = 4;

// Rows [m0, m0 + rows) of one panel: the exact int32 sums, then the fp32 expression of
// gemm_int8.h, column by column.
void int8_tile(const Int8GemmCall& c, int m0, int rows, int p) {
  const int col0 = p * kPanel;
  const int ncols = std::min(kPanel, c.b->n - col0);
  std::int32_t acc[kInt8Mr][kPanel] = {};
  long aoff[kInt8Mr];
  for (int i = 0; i < rows; ++i) aoff[i] = c.a.offset(m0 + i);
  const int quads = c.seg_len / 4;
  const std::int8_t* bp = c.b->data.data() + static_cast<long>(p) * c.b->k * kPanel;
  for (int s = 0; s < c.nseg; ++s)
    for (int q = 0; q < quads; ++q, bp += 4 * kPanel)
      for (int i = 0; i < rows; ++i) {
        const std::uint8_t* a = c.seg[s] + aoff[i] + 4 * q;
        for (int j = 0; j < kPanel; ++j) {
          const std::int8_t* b = bp + 4 * j;
          acc[i][j] += a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
        }
      }
  for (int i = 0; i < rows; ++i) {
    float* o = c.out + c.o.offset(m0 + i) + col0;
    const float* r = c.res ? c.res + c.r.offset(m0 + i) + col0 : nullptr;
    for (int j = 0; j < ncols; ++j) {
      const int col = col0 + j;
      const float s = c.a_scale * c.b->scale[col];
      const float v = s * static_cast<float>(acc[i][j] - c.a_zero * c.b->colsum[col]);
      float t = c.b->bias.empty() ? 0.0f : c.b->bias[col];
      if (r != nullptr) t = t + r[j];
      float y = t + v;
      if (c.act == Act::kRelu) y = y > 0.0f ? y : 0.0f;
      o[j] = y;
    }
    if (c.act == Act::kSilu) silu_row(o, ncols, Isa::kPortable);
  }
}

constexpr Impl<GemmInt8Fn> kGemmInt8[] = {
    // vpdpbusd where the CPU has AVX512_VNNI (the portable loop where it lacks it).
    {Isa::kAvx512, Precision::kInt8, "avx512_vnni", takes_all<Int8GemmCall, gemm_int8_avx512>},
    {Isa::kPortable, Precision::kInt8, "int8_portable",
     takes_all<Int8GemmCall, gemm_int8_portable>},
};

}  // namespace

std::span<const Impl<GemmInt8Fn>> gemm_int8_table() noexcept { return kGemmInt8; }

void gemm_int8_portable(const Int8GemmCall& c, const Exec& e) noexcept {
  if (!int8_applies(c)) return;
  const int mblocks = (c.m + kInt8Mr - 1) / kInt8Mr;
  parallel_ranges(
      mblocks, e.threads,
      [&](int b0, int b1) {
        for (int mb = b0; mb < b1; ++mb) {
          const int m0 = mb * kInt8Mr, rows = std::min(kInt8Mr, c.m - m0);
          for (int p = 0; p < c.b->panels; ++p) int8_tile(c, m0, rows, p);
        }
      },
      static_cast<long>(c.m) * c.b->k * c.b->panels * kPanel);
}

void gemm_int8(const Int8GemmCall& call, const Exec& exec) noexcept {
  if (!int8_applies(call)) return;
  run_first(gemm_int8_table(), exec.isa, Precision::kInt8, call, exec);
}

namespace int8_detail {
void quantize_portable(const float* src, long n, float inv_scale, int zero, std::uint8_t* dst) {
  const float lo = static_cast<float>(-zero), hi = static_cast<float>(255 - zero);
  for (long i = 0; i < n; ++i) {
    float v = src[i] * inv_scale;
    v = v > lo ? v : lo;  // vmaxps(v, lo): lo for a NaN
    v = v < hi ? v : hi;  // vminps(v, hi)
    dst[i] = static_cast<std::uint8_t>(static_cast<int>(std::nearbyint(v)) + zero);
  }
}
bool quantize_avx512(const float* src, long n, float inv_scale, int zero, std::uint8_t* dst);
}  // namespace int8_detail

void quantize_u8(const float* src, long n, float inv_scale, int zero, std::uint8_t* dst,
                 const Exec& e) noexcept {
  if (n <= 0 || zero < 0 || zero > 255) return;
  constexpr long kChunk = 16384;
  const int chunks = static_cast<int>((n + kChunk - 1) / kChunk);
  parallel_ranges(
      chunks, e.threads,
      [&](int c0, int c1) {
        const long i0 = c0 * kChunk, i1 = std::min(n, c1 * kChunk);
        if (e.isa == Isa::kAvx512 &&
            int8_detail::quantize_avx512(src + i0, i1 - i0, inv_scale, zero, dst + i0))
          return;
        int8_detail::quantize_portable(src + i0, i1 - i0, inv_scale, zero, dst + i0);
      },
      n);
}

}  // namespace occwm::kernels
