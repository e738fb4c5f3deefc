// AVX-512 versions of the non-GEMM kernels that dominated a small model's step once the GEMMs
// ran near peak: the tokenizer's per-voxel classifier, CCSA's per-cell attention and the
// argmax / argmin over code scores (ops.h has their contracts). Each works on an output range [c0,
// c1) so that ops.cpp keeps the threading; each returns false, touching nothing, when the shape is
// one it does not take (the caller then runs the portable loop). Defined only on x86-64 with GCC or
// clang; elsewhere they always return false.
#pragma once

#include <cstdint>

namespace occwm::kernels {
struct FeatureMap;
struct LabelConv;
}  // namespace occwm::kernels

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

// The index of the first maximum (max = true) or minimum of row r of scores ([rows][n]) for rows
// [r0, r1): 16 running bests, one per column residue, then the lowest index among the lanes
// that hold the best value, so the result is the sequential scan's. A row holding NaN is left to
// the caller's loop (*nan_rows counts them; their out[r] is -1). Takes n a multiple of 16.
bool best_in_rows(int r0, int r1, int n, const float* scores, bool max, std::int32_t* out,
                  int* nan_rows) noexcept;

// label_conv (label_conv.h) of output rows [x0, x1) from the runs of every pixel: the sums in
// vector registers, in the portable kernel's order. Takes cout a multiple of 16, up to 128.
bool label_conv_rows(const LabelConv& c, int x0, int x1, const std::uint16_t* runs,
                     const std::uint16_t* counts, const FeatureMap& out) noexcept;

}  // namespace occwm::kernels::avx512
