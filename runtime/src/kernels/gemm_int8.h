// The int8 GEMM (issue 27, item 3; not yet called by the engine): the segmented GEMM of gemm.h
// with uint8 activations and int8 weights, summed exactly in int32, then scaled to fp32:
//
//   out[m][n] = act( (bias[n] + res[m][n]) + (sa * sb[n]) * float(acc[m][n] - za * colsum[n]) )
//   acc[m][n] = sum_s sum_c qa_s[m][c] * qb[s * L + c][n]          (int32, exact)
//
// qa = the activations quantised per tensor (scale sa, zero point za: a = sa (qa - za)),
// qb = the weights quantised per output column, symmetric (w = sb[n] qb, qb in -127..127),
// colsum[n] = sum_k qb[k][n]. The AVX-512 VNNI kernel (vpdpbusd: four uint8 x int8 products
// per int32 lane) and the portable loop compute the same int32 sums and the same fp32
// expression in the same order, so their outputs are equal bit for bit (with Act::kSilu, up to
// the SiLU, which each runs through its ISA's silu_row).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/gemm.h"
#include "kernels/types.h"

namespace occwm::kernels {

// K (= nseg x seg_len) bound: 255 x 127 x K stays below 2^31.
inline constexpr int kMaxInt8K = 32768;

// Packed int8 weights (model side): column panels of kPanel = 32, each [k / 4][32][4] (four
// consecutive K rows of a column side by side, the quad vpdpbusd takes), columns past n zero.
struct PackedInt8 {
  std::vector<std::int8_t> data;
  std::vector<float> scale;          // panels * 32: sb per column (1 for padding columns)
  std::vector<std::int32_t> colsum;  // panels * 32
  std::vector<float> bias;           // panels * 32 (zero padded), or empty
  int k = 0, n = 0, panels = 0;
};

// Quantises a row-major (N x K) weight (as pack_nk takes it) per output row: sb[n] = max |w| /
// 127 (1 for an all-zero row), qb = w / sb rounded to nearest even. k must be a multiple of 4.
PackedInt8 pack_int8_nk(std::span<const float> w_nk, int n, int k, std::span<const float> bias);

struct Int8GemmCall {
  int m = 0;
  const std::uint8_t* const* seg = nullptr;  // nseg pointers to quantised activations
  int nseg = 0, seg_len = 0;                 // seg_len a multiple of 4; K = nseg x seg_len
  Rows a;                                    // row offsets, in bytes of seg
  const PackedInt8* b = nullptr;
  float a_scale = 1.0f;  // sa
  int a_zero = 0;        // za, 0..255
  float* out = nullptr;
  Rows o;
  const float* res = nullptr;  // optional residual (may alias out)
  Rows r;
  Act act = Act::kNone;
};

// Whether a call is one the int8 kernels take (shapes within bounds).
[[nodiscard]] bool int8_applies(const Int8GemmCall& c) noexcept;

// The table's entry for exec.isa (VNNI where the CPU has it, else the portable loop); a call
// int8_applies() refuses writes nothing.
void gemm_int8(const Int8GemmCall& call, const Exec& exec) noexcept;
void gemm_int8_portable(const Int8GemmCall& call, const Exec& exec) noexcept;
// AVX-512 VNNI; the portable loop where the CPU lacks it.
void gemm_int8_avx512(const Int8GemmCall& call, const Exec& exec) noexcept;
bool avx512_vnni_supported() noexcept;

// dst[i] = uint8( nearbyint( clamp(src[i] * inv_scale, -zero, 255 - zero) ) + zero ), the clamp
// as vmaxps / vminps order it (a NaN becomes -zero, so dst = 0); AVX-512 where exec.isa says,
// the same bytes.
void quantize_u8(const float* src, long n, float inv_scale, int zero, std::uint8_t* dst,
                 const Exec& exec) noexcept;

}  // namespace occwm::kernels
