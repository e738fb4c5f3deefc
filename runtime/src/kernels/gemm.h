// The one matrix kernel behind every conv and linear of the runtime: a "segmented" GEMM
//
//   out[m][n] = act( bias[n] + res[m][n] + sum_s sum_c A_s[m][c] * B[s * L + c][n] )
//
// where the K = S x L reduction is split into S segments of L contiguous floats and row m of
// segment s starts at seg[s] + row(a, m). A 2D conv over a padded channels-last map is one
// segment per kernel tap (seg[s] = input + tap offset, L = C_in, row(a, m) = top-left input
// pixel of output pixel m), a causal 3D conv one segment per (time tap, kx, ky) with the time
// taps pointing at the ring of past inputs, a linear a single segment. No im2col copy is made.
//
// B is packed once at model load (pack_*): column panels of kPanel = 32, each [K][32], columns
// past N zero. Threads split the output rows (blocks of the micro-kernel's height); the K loop
// order is fixed, so results do not depend on the thread count.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/types.h"

namespace occwm::kernels {

inline constexpr int kPanel = 32;

// Where row m of an operand starts. Dense: base + m * stride. Over a feature map: row m is
// output pixel (x, y) = (m / w, m % w) and starts at the buffer pixel
// (x * step + off, y * step + off) of a buffer `pw` pixels wide, times `stride` floats; for a
// conv input, off = map pad - conv pad and step = the conv stride.
struct Rows {
  long stride = 0;
  int w = 0;  // 0: dense
  int step = 1, pw = 0, off = 0;

  [[nodiscard]] long offset(int m) const {
    if (w == 0) return m * stride;
    const int x = m / w, y = m - x * w;
    return (static_cast<long>(x * step + off) * pw + (y * step + off)) * stride;
  }
  static Rows dense(long stride) { return {stride, 0, 1, 0, 0}; }
  // The interior pixels of a map, in (x, y) order.
  static Rows interior(const FeatureMap& m) { return {m.stride, m.w, 1, m.padded_w(), m.pad}; }
  // The top-left tap of a (stride, pad) conv producing an out_w wide output from map m.
  static Rows conv_input(const FeatureMap& m, int out_w, int stride, int pad) {
    return {m.stride, out_w, stride, m.padded_w(), m.pad - pad};
  }
};

// A packed right-hand side (weights) with its bias; owned by the model.
struct PackedMatrix {
  const float* data = nullptr;  // panels x [k][32]
  const float* bias = nullptr;  // panels * 32 floats (zero padded), or nullptr
  int k = 0, n = 0, panels = 0;
  // The same weights rounded to bf16 for the bf16 GEMM (nullptr: fp32 only), panels x
  // [k / 2][32][2]: consecutive K rows of a column side by side, the pairs the AVX512_BF16 dot
  // product takes. Only for even k.
  const std::uint16_t* bf16 = nullptr;
};

struct GemmCall {
  int m = 0;
  const float* const* seg = nullptr;  // nseg pointers
  int nseg = 0, seg_len = 0;          // K = nseg * seg_len (must equal b->k)
  // Optional, for the bf16 GEMM: the same A already rounded to bf16, segment s at seg16[s] with
  // the same row offsets (a.offset(m) values). The fp32 kernels ignore it.
  const std::uint16_t* const* seg16 = nullptr;
  Rows a;
  const PackedMatrix* b = nullptr;
  float* out = nullptr;  // columns 0..n-1 of each output row are written
  Rows o;
  const float* res = nullptr;  // optional residual added before the activation (may alias out)
  Rows r;
  Act act = Act::kNone;
};

void gemm(const GemmCall& call, const Exec& exec) noexcept;

// The per-ISA implementations (gemm() dispatches on exec.isa; exposed for tests/benchmarks).
void gemm_portable(const GemmCall& call, const Exec& exec) noexcept;
void gemm_avx2(const GemmCall& call, const Exec& exec) noexcept;
void gemm_avx512(const GemmCall& call, const Exec& exec) noexcept;

// The bf16 GEMM: A rounded to bf16 as it is read, B from PackedMatrix::bf16, products summed in
// fp32 (bias, residual and activation as above). gemm() takes it when exec.bf16 is set and
// bf16_applies(call); otherwise the fp32 kernels run.
inline constexpr int kMaxBf16SegLen = 2048;
[[nodiscard]] inline bool bf16_applies(const GemmCall& c) noexcept {
  return c.b != nullptr && c.b->bf16 != nullptr && c.seg_len % 2 == 0 &&
         c.seg_len <= kMaxBf16SegLen;
}
void gemm_bf16_portable(const GemmCall& call, const Exec& exec) noexcept;
// dst[i] = bf16(src[i]) for i < n, rounded to nearest even (AVX512_BF16 where the CPU has it,
// else bf16.h's to_bf16: the same bits); split over the team like the other kernels.
void round_to_bf16(const float* src, long n, std::uint16_t* dst, const Exec& exec) noexcept;
// AVX512_BF16 (vdpbf16ps); the portable bf16 kernel where the CPU lacks it.
void gemm_avx512_bf16(const GemmCall& call, const Exec& exec) noexcept;
bool avx512_bf16_supported() noexcept;

// Owning packed matrix (model side).
struct PackedWeights {
  std::vector<float> data, bias;
  std::vector<std::uint16_t> bf16;  // empty: no bf16 copy
  int k = 0, n = 0, panels = 0;
  [[nodiscard]] PackedMatrix view() const {
    return {data.data(), bias.empty() ? nullptr : bias.data(), k, n,
            panels,      bf16.empty() ? nullptr : bf16.data()};
  }
};

// Packs a row-major (N x K) matrix, i.e. a Linear weight (out, in) or a conv weight already
// re-ordered by the caller into (out, K) with K in segment order; bias may be empty.
// With `bf16` (and k even) the bf16 copy is packed too.
PackedWeights pack_nk(std::span<const float> w_nk, int n, int k, std::span<const float> bias,
                      bool bf16 = true);

}  // namespace occwm::kernels
