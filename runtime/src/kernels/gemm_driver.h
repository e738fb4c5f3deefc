// The blocking loop shared by every ISA's segmented GEMM (gemm.h); included by the ISA files.
//
// Blocking: K in blocks of about 512 floats (whole segments) so that the B sub-panels of one
// block stay in L2 while a thread walks its rows; rows in micro-kernel tiles of MR; the 32-wide
// column panels innermost so the A rows of a tile are reused from L1. Partial sums between K
// blocks live in the output rows; the bias and residual enter with the first block, the
// activation with the last.
#pragma once

#include <algorithm>
#include <type_traits>

#include "kernels/activation.h"
#include "kernels/gemm.h"
#include "kernels/parallel.h"

namespace occwm::kernels::detail {

inline int kblock_segments(int seg_len) { return std::max(1, 512 / std::max(1, seg_len)); }

// Calls f(std::integral_constant<int, R>{}) with R = rows, for 1 <= rows <= MR: the tile
// functions are templates on their row count.
template <int MR, class F>
void with_rows(int rows, F&& f) {
  if constexpr (MR > 1) {
    if (rows < MR) {
      with_rows<MR - 1>(rows, f);
      return;
    }
  }
  f(std::integral_constant<int, MR>{});
}

// tile(call, m0, rows, panel, s0, s1, first, last) computes rows [m0, m0 + rows) of one panel
// over segments [s0, s1); `rows` is a std::integral_constant (with_rows).
template <int MR, class Tile>
void run_gemm(const GemmCall& c, const Exec& e, Tile tile) {
  if (c.m <= 0 || c.b == nullptr || c.b->panels <= 0) return;
  const int mblocks = (c.m + MR - 1) / MR;
  const int kb = kblock_segments(c.seg_len);
  parallel_ranges(mblocks, e.threads, [&](int b0, int b1) {
    for (int s0 = 0; s0 < c.nseg; s0 += kb) {
      const int s1 = std::min(c.nseg, s0 + kb);
      for (int mb = b0; mb < b1; ++mb) {
        const int m0 = mb * MR;
        with_rows<MR>(std::min(MR, c.m - m0), [&](auto rows) {
          for (int p = 0; p < c.b->panels; ++p) tile(c, m0, rows, p, s0, s1, s0 == 0, s1 == c.nseg);
        });
      }
    }
  });
}

}  // namespace occwm::kernels::detail
