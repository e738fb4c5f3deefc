#include "kernels/gemm.h"

#include <stdexcept>

#include "kernels/bf16.h"
#include "kernels/dispatch.h"

namespace occwm::kernels {

namespace {

constexpr Impl<GemmFn> kGemm[] = {
    {Isa::kAvx512, Precision::kFp32, "avx512", takes_all<GemmCall, gemm_avx512>},
    {Isa::kAvx2, Precision::kFp32, "avx2", takes_all<GemmCall, gemm_avx2>},
    {Isa::kPortable, Precision::kFp32, "portable", takes_all<GemmCall, gemm_portable>},
    // vdpbf16ps where the CPU has AVX512_BF16 (the portable bf16 kernel where it lacks it).
    {Isa::kAvx512, Precision::kBf16, "avx512_bf16", takes_all<GemmCall, gemm_avx512_bf16>},
    {Isa::kPortable, Precision::kBf16, "bf16_portable", takes_all<GemmCall, gemm_bf16_portable>},
};

}  // namespace

std::span<const Impl<GemmFn>> gemm_table() noexcept { return kGemm; }

void gemm(const GemmCall& call, const Exec& exec) noexcept {
  const Precision p = exec.bf16 && bf16_applies(call) ? Precision::kBf16 : Precision::kFp32;
  run_first(gemm_table(), exec.isa, p, call, exec);
}

PackedWeights pack_nk(std::span<const float> w_nk, int n, int k, std::span<const float> bias,
                      bool bf16) {
  if (n <= 0 || k <= 0 || w_nk.size() != static_cast<size_t>(n) * static_cast<size_t>(k))
    throw std::invalid_argument("pack_nk: weight size does not match n x k");
  if (!bias.empty() && bias.size() != static_cast<size_t>(n))
    throw std::invalid_argument("pack_nk: bias size does not match n");
  PackedWeights pw;
  pw.k = k;
  pw.n = n;
  pw.panels = (n + kPanel - 1) / kPanel;
  pw.data.assign(static_cast<size_t>(pw.panels) * static_cast<size_t>(k) * kPanel, 0.0f);
  for (int col = 0; col < n; ++col) {
    const int p = col / kPanel, j = col % kPanel;
    float* dst = pw.data.data() + static_cast<size_t>(p) * k * kPanel + j;
    const float* src = w_nk.data() + static_cast<size_t>(col) * k;
    for (int r = 0; r < k; ++r) dst[static_cast<size_t>(r) * kPanel] = src[r];
  }
  if (!bias.empty()) {
    pw.bias.assign(static_cast<size_t>(pw.panels) * kPanel, 0.0f);
    for (int col = 0; col < n; ++col) pw.bias[col] = bias[col];
  }
  if (bf16 && k % 2 == 0) {
    // Panel p, pair r (K rows 2r, 2r + 1), column j -> [p][r][j][2].
    pw.bf16.assign(pw.data.size(), 0);
    for (int p = 0; p < pw.panels; ++p) {
      const float* src = pw.data.data() + static_cast<size_t>(p) * k * kPanel;
      std::uint16_t* dst = pw.bf16.data() + static_cast<size_t>(p) * k * kPanel;
      for (int r = 0; r < k / 2; ++r)
        for (int j = 0; j < kPanel; ++j)
          for (int e = 0; e < 2; ++e)
            dst[(static_cast<size_t>(r) * kPanel + j) * 2 + e] =
                to_bf16(src[static_cast<size_t>(2 * r + e) * kPanel + j]);
    }
  }
  return pw;
}

}  // namespace occwm::kernels
