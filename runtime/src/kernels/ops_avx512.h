// AVX-512 versions of the two non-GEMM kernels that dominated a small model's step once the GEMMs
// ran near peak: the tokenizer's per-voxel classifier and CCSA's per-cell attention (ops.h has
// their contracts). Each works on an output range [c0, c1) so that ops.cpp keeps the threading;
// each returns false, touching nothing, when the shape is one it does not take (the caller then
// runs the portable loop). Defined only on x86-64 with GCC or clang; elsewhere they always
// return false.
#pragma once

#include <cstdint>

namespace occwm::kernels::avx512 {

// Labels only (no logits, no probabilities) of the voxels of cells [c0, c1), feature rows
// contiguous (stride == depth * dim). Voxels in the vector lanes: logits are summed in the
// portable loop's order with separate multiplies and adds, so the labels equal the portable
// kernel's (built without -march=native) bit for bit. Takes every classes <= 64 and dim.
bool classify_labels(int c0, int c1, int depth, int dim, int classes, const float* features,
                     long stride, const float* weight, const float* bias,
                     std::uint8_t* labels) noexcept;

// Attention of cells [c0, c1); takes head_dim a multiple of 16 (the head in vector registers).
bool cell_attention(int c0, int c1, int heads, int head_dim, const float* q,
                    const float* const* keys, const float* const* values, int n,
                    const float* slopes, float* out) noexcept;

}  // namespace occwm::kernels::avx512
