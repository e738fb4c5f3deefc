// The runtime's non-GEMM kernels (optimised versions; kernels/reference.h has the plain ones
// they are tested against). Channels-last everywhere: a "row" is one BEV cell (or voxel).
// None allocates or throws; each partitions its outputs over threads (parallel.h).
#pragma once

#include <cstdint>

#include "kernels/types.h"

namespace occwm::kernels {

// GroupNorm over the interior of `in` (groups of channels/groups consecutive channels, biased
// variance), optional SiLU, written into the interior of `out` (same h, w, channels; other
// padding/stride allowed; may alias `in` when the geometry is the same). `partial` is scratch
// of 2 * in.h * groups doubles: per-row partial sums, combined in row order (deterministic).
void group_norm(const FeatureMap& in, int groups, float eps, const float* gamma, const float* beta,
                bool silu, const FeatureMap& out, double* partial, const Exec& exec) noexcept;

// out[m] = LayerNorm(alpha * x[m] + res[m]) * mul + add over C channels per row, eps `eps`;
// alpha == nullptr means 1, res == nullptr means 0, add == nullptr means 0. Rows contiguous.
// CCSA's modulate(LN(a * attn + x), b, g) passes mul = 1 + b, add = g; an affine LayerNorm
// passes its weight and bias.
void residual_layer_norm(int rows, int channels, const float* x, const float* alpha,
                         const float* res, float eps, const float* mul, const float* add,
                         float* out, const Exec& exec) noexcept;

// Causal attention of one query frame per BEV cell over n cached frames (oldest first):
// score_j = q.k_j / sqrt(head_dim) - slope_h * (n - 1 - j), softmax over j, out = sum p_j v_j.
// q, out: [cells][heads * head_dim]; keys[j], values[j]: frame j's [cells][heads * head_dim].
void cell_attention(int cells, int heads, int head_dim, const float* q, const float* const* keys,
                    const float* const* values, int n, const float* slopes, float* out,
                    const Exec& exec) noexcept;

// out(x, y, c) = in[row(x, y)][c] * scale[c] + shift[c]; `in` rows contiguous with `in_stride`
// floats per cell (eval-mode BatchNorm as an affine, written into a padded map).
void channel_affine(const float* in, int in_stride, const float* scale, const float* shift,
                    const FeatureMap& out, const Exec& exec) noexcept;

// out(x, y, :) = table[tokens[x * w + y]] (out.channels floats per row of `table`).
void embed_tokens(const std::int32_t* tokens, const float* table, const FeatureMap& out,
                  const Exec& exec) noexcept;

// Index of the minimum of each row of `scores` ([rows][n]), lowest index on ties.
void argmin_rows(int rows, int n, const float* scores, std::int32_t* out,
                 const Exec& exec) noexcept;
// Index of the maximum of each row, lowest index on ties.
void argmax_rows(int rows, int n, const float* scores, std::int32_t* out,
                 const Exec& exec) noexcept;
// Row-wise softmax (may run in place).
void softmax_rows(int rows, int n, const float* in, float* out, const Exec& exec) noexcept;

// The tokenizer's per-voxel classifier: features [cells][depth * dim] (row stride `stride`),
// logits_v = W f_v + b for the `depth` voxels of each cell, W (classes, dim). Writes the argmax
// class of voxel (cell * depth + z) to labels, the softmax probabilities and the raw logits
// ([voxel][classes]), each where its pointer is not null.
void classify_voxels(int cells, int depth, int dim, int classes, const float* features, long stride,
                     const float* weight, const float* bias, std::uint8_t* labels, float* probs,
                     float* logits, const Exec& exec) noexcept;

// Zeroes the border (pad pixels on every side) of a map, all `stride` floats per pixel.
void clear_border(const FeatureMap& m) noexcept;

// x = x * sigmoid(x), elementwise over n floats.
void silu_inplace(float* x, long n, const Exec& exec) noexcept;

// Single-vector linear y = W x + b, W (out, in) row-major; for per-frame pose MLPs.
void linear_vector(const float* w, const float* b, int out, int in, const float* x,
                   float* y) noexcept;

}  // namespace occwm::kernels
