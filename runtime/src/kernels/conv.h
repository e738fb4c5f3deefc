// Convolutions and linears expressed as segmented GEMMs (gemm.h).
#pragma once

#include <array>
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

// A nearest 2x upsampling followed by a 3x3 'same' conv (stride 1) is, at each output parity
// (p, q) (pixels (2x + p, 2y + q)), a 2x2 conv of the low-res map: along an axis, taps 1 and 2
// (parity 0) or 0 and 1 (parity 1) read the same low-res pixel, so their weights add. 4 x 4
// taps per output pixel instead of 9: 4/9 of the multiply-adds, and no upsampled map.
// Packs weight (cout, cin, 3, 3) into the four parity convs (index 2 p + q), each K = 4 cin; the
// combined weights are summed in double and rounded once.
std::array<PackedWeights, 4> pack_upsample_conv(std::span<const float> weight,
                                                std::span<const float> bias, int cout, int cin);

// out (2 in.h x 2 in.w) = act(conv3x3(upsample2x(in)) + bias); in.pad >= 1.
void upsample_conv(const std::array<PackedWeights, 4>& w, const FeatureMap& in,
                   const FeatureMap& out, Act act, const Exec& exec) noexcept;

// y[r] = act(W x[r] + b [+ res[r]]) for `rows` rows with the given strides (floats per row).
void linear(const PackedMatrix& w, int rows, const float* x, long x_stride, float* y, long y_stride,
            Act act, const Exec& exec, const float* res = nullptr, long res_stride = 0) noexcept;

}  // namespace occwm::kernels
