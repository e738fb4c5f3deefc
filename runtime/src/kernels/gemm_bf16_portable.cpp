// Portable bf16 GEMM: the numerics of the AVX512_BF16 kernel (A rounded to bf16 as it is read,
// B from the bf16 panels, exact products summed in fp32 a K pair at a time) in plain C++. The
// fallback where the CPU lacks AVX512_BF16 and the twin the optimised kernel is tested against;
// not fast. Tiles of 4 rows x 16 columns, as the portable fp32 kernel.
#include <algorithm>

#include "kernels/bf16.h"
#include "kernels/gemm_driver.h"

namespace occwm::kernels {
namespace {

constexpr int kBf16Mr = 4;
constexpr int kBf16Half = 16;

template <int MR>
void bf16_tile_half(const GemmCall& c, int m0, int p, int half, int s0, int s1, bool first,
                    bool last) {
  const int col0 = p * kPanel + half * kBf16Half;
  const int ncols = std::min(kBf16Half, c.b->n - col0);
  if (ncols <= 0) return;
  float acc[MR][kBf16Half];
  float* orow[MR];
  for (int i = 0; i < MR; ++i) orow[i] = c.out + c.o.offset(m0 + i) + col0;
  if (first) {
    for (int i = 0; i < MR; ++i) {
      for (int j = 0; j < kBf16Half; ++j) acc[i][j] = c.b->bias ? c.b->bias[col0 + j] : 0.0f;
      if (c.res) {
        const float* r = c.res + c.r.offset(m0 + i) + col0;
        for (int j = 0; j < ncols; ++j) acc[i][j] += r[j];
      }
    }
  } else {
    for (int i = 0; i < MR; ++i)
      for (int j = 0; j < kBf16Half; ++j) acc[i][j] = j < ncols ? orow[i][j] : 0.0f;
  }
  const int len = c.seg_len;  // even (bf16_applies)
  const std::uint16_t* bp = c.b->bf16 + static_cast<long>(p) * c.b->k * kPanel +
                            static_cast<long>(s0) * len * kPanel + half * kBf16Half * 2;
  long aoff[MR];
  for (int i = 0; i < MR; ++i) aoff[i] = c.a.offset(m0 + i);
  for (int s = s0; s < s1; ++s) {
    const float* a[MR];
    const std::uint16_t* a16[MR];
    for (int i = 0; i < MR; ++i) {
      a[i] = c.seg[s] + aoff[i];
      a16[i] = c.seg16 ? c.seg16[s] + aoff[i] : nullptr;
    }
    for (int k = 0; k < len; k += 2, bp += 2 * kPanel) {
      for (int i = 0; i < MR; ++i) {
        const float a0 = a16[i] ? from_bf16(a16[i][k]) : round_bf16(a[i][k]);
        const float a1 = a16[i] ? from_bf16(a16[i][k + 1]) : round_bf16(a[i][k + 1]);
        for (int j = 0; j < kBf16Half; ++j) {
          acc[i][j] += a0 * from_bf16(bp[2 * j]);
          acc[i][j] += a1 * from_bf16(bp[2 * j + 1]);
        }
      }
    }
  }
  if (last && c.act == Act::kRelu)
    for (int i = 0; i < MR; ++i)
      for (int j = 0; j < kBf16Half; ++j) acc[i][j] = std::max(acc[i][j], 0.0f);
  for (int i = 0; i < MR; ++i)
    for (int j = 0; j < ncols; ++j) orow[i][j] = acc[i][j];
  if (last && c.act == Act::kSilu)
    for (int i = 0; i < MR; ++i) silu_row(orow[i], ncols, Isa::kPortable);
}

}  // namespace

void gemm_bf16_portable(const GemmCall& call, const Exec& exec) noexcept {
  detail::run_gemm<kBf16Mr>(
      call, exec,
      [](const GemmCall& c, int m0, auto rows, int p, int s0, int s1, bool first, bool last) {
        constexpr int R = decltype(rows)::value;
        bf16_tile_half<R>(c, m0, p, 0, s0, s1, first, last);
        bf16_tile_half<R>(c, m0, p, 1, s0, s1, first, last);
      });
}

}  // namespace occwm::kernels
