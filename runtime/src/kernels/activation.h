// SiLU over a contiguous row, auto-vectorised for the session's ISA (the same loop compiled for
// the baseline, AVX2 and AVX-512; kernels/fast_math.h).
#pragma once

#include "kernels/types.h"

namespace occwm::kernels {

void silu_row(float* x, long n, Isa isa) noexcept;

}  // namespace occwm::kernels
