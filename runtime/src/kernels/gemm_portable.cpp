// Portable segmented GEMM: plain C++ the compiler vectorises for the target's baseline vector
// unit (SSE2 on x86-64, NEON on ARM64). Tiles of 4 rows x 16 columns (half a panel): 16
// vector accumulators on NEON's 32 registers.
#include <algorithm>

#include "kernels/gemm_driver.h"

namespace occwm::kernels {
namespace {

constexpr int kMr = 4;
constexpr int kHalf = 16;

template <int MR>
void tile_half(const GemmCall& c, int m0, int p, int half, int s0, int s1, bool first, bool last) {
  const int col0 = p * kPanel + half * kHalf;
  const int ncols = std::min(kHalf, c.b->n - col0);
  if (ncols <= 0) return;
  float acc[MR][kHalf];
  float* orow[MR];
  for (int i = 0; i < MR; ++i) orow[i] = c.out + c.o.offset(m0 + i) + col0;
  if (first) {
    for (int i = 0; i < MR; ++i) {
      for (int j = 0; j < kHalf; ++j) acc[i][j] = c.b->bias ? c.b->bias[col0 + j] : 0.0f;
      if (c.res) {
        const float* r = c.res + c.r.offset(m0 + i) + col0;
        for (int j = 0; j < ncols; ++j) acc[i][j] += r[j];
      }
    }
  } else {
    for (int i = 0; i < MR; ++i)
      for (int j = 0; j < kHalf; ++j) acc[i][j] = j < ncols ? orow[i][j] : 0.0f;
  }
  const int len = c.seg_len;
  const float* bp = c.b->data + static_cast<long>(p) * c.b->k * kPanel +
                    static_cast<long>(s0) * len * kPanel + half * kHalf;
  long aoff[MR];
  for (int i = 0; i < MR; ++i) aoff[i] = c.a.offset(m0 + i);
  for (int s = s0; s < s1; ++s) {
    const float* a[MR];
    for (int i = 0; i < MR; ++i) a[i] = c.seg[s] + aoff[i];
    for (int k = 0; k < len; ++k, bp += kPanel) {
      for (int i = 0; i < MR; ++i) {
        const float av = a[i][k];
        for (int j = 0; j < kHalf; ++j) acc[i][j] += av * bp[j];
      }
    }
  }
  if (last && c.act == Act::kRelu)
    for (int i = 0; i < MR; ++i)
      for (int j = 0; j < kHalf; ++j) acc[i][j] = std::max(acc[i][j], 0.0f);
  for (int i = 0; i < MR; ++i)
    for (int j = 0; j < ncols; ++j) orow[i][j] = acc[i][j];
  if (last && c.act == Act::kSilu)
    for (int i = 0; i < MR; ++i) silu_row(orow[i], ncols, Isa::kPortable);
}

template <int MR>
void tile(const GemmCall& c, int m0, int p, int s0, int s1, bool first, bool last) {
  tile_half<MR>(c, m0, p, 0, s0, s1, first, last);
  tile_half<MR>(c, m0, p, 1, s0, s1, first, last);
}

}  // namespace

void gemm_portable(const GemmCall& call, const Exec& exec) noexcept {
  detail::run_gemm<kMr>(
      call, exec,
      [](const GemmCall& c, int m0, auto rows, int p, int s0, int s1, bool first, bool last) {
        tile<decltype(rows)::value>(c, m0, p, s0, s1, first, last);
      });
}

}  // namespace occwm::kernels
