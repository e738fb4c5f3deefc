// Convolutions and linears expressed as segmented GEMMs (gemm.h).
#pragma once

#include <span>

#include "kernels/gemm.h"
#include "kernels/limits.h"

namespace occwm::kernels {

// Packs a conv weight (cout, cin, kt, kx, ky) (kt = 1 for a 2D conv) into the GEMM's K order
// (time tap, kx, ky, input channel).
PackedWeights pack_conv(std::span<const float> weight, std::span<const float> bias, int cout,
                        int cin, int kt, int kx, int ky);

// out = act(conv(frames) + bias [+ res]) over the interior of `out`. frames[0..kt) are the
// inputs oldest first (a 2D conv: kt = 1), all with the same geometry and pad >= conv pad
// ('same' zero padding is read from their borders). Stride applies to x and y.
void conv(const PackedMatrix& w, int kt, int kx, int ky, int stride, int pad,
          const FeatureMap* frames, const FeatureMap& out, const FeatureMap* res, Act act,
          const Exec& exec) noexcept;

// y[r] = act(W x[r] + b [+ res[r]]) for `rows` rows with the given strides (floats per row).
void linear(const PackedMatrix& w, int rows, const float* x, long x_stride, float* y, long y_stride,
            Act act, const Exec& exec, const float* res = nullptr, long res_stride = 0) noexcept;

}  // namespace occwm::kernels
