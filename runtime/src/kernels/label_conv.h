// The tokenizer encoder's first layer: conv_in over the class embedding of a label grid, with
// the embedding folded into the weights.
//
// The encoder embeds each voxel's class (dim floats) and folds height into channels: channel
// z * dim + d of pixel (x, y) is class_embed[row(x, y, z)][d]. A k x k 'same' conv (stride 1) of
// that map is, per output pixel, bias + the sum over in-grid taps t and heights z of
//   T[t][z][r] = sum_d W[:, z * dim + d, t] class_embed[r][d]   (cout floats, r = row(x', y', z))
// so no multiply is needed at run time, only sums of table rows. Along a column the labels come
// in runs (empty space above the floor, unknown space behind a surface), so the tables are
// stored as prefix sums over height, P[t][r][z] = sum_{z' < z} T[t][z'][r], and a run of row r
// over [a, b) adds P[t][r][b] - P[t][r][a]. Per pixel that is at most two rows per run and tap,
// against depth * dim * cout multiply-adds per tap for the GEMM over the embedded map
// (docs/runtime.md "Kernels").
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/types.h"

namespace occwm::kernels {

// The start of a run that begins at height 0 (nothing to subtract).
inline constexpr std::uint16_t kLabelConvNoStart = 0xFFFF;

struct LabelConv {
  int k = 1, depth = 0, rows = 0, cout = 0;
  std::vector<float> prefix;  // [k * k][rows][depth + 1][cout], P[t][r][0] = 0
  std::vector<float> bias;    // [cout]
  // Row index of the prefix table (t, r, z), in units of cout floats.
  [[nodiscard]] long row(int t, int r, int z) const {
    return (static_cast<long>(t) * rows + r) * (depth + 1) + z;
  }
};

// Folds a conv weight (cout, depth * dim, k, k) and bias with class_embed ([rows][dim]); the
// prefix sums are accumulated in double and rounded once. Throws std::invalid_argument when
// rows * (depth + 1) does not fit the run encoding (uint16).
LabelConv fold_label_conv(std::span<const float> weight, std::span<const float> bias, int cout,
                          int depth, int dim, std::span<const float> class_embed, int rows, int k);

// Scratch of label_conv: per pixel (h * w) up to depth runs as (end, start) prefix rows.
[[nodiscard]] inline long label_conv_run_slots(int h, int w, int depth) {
  return static_cast<long>(h) * w * depth * 2;
}

// out (h x w, channels == cout) = conv_in(embed(labels)): labels ([h][w][depth], 0..rows-2 or
// 255 for the last row, unknown); runs ([h * w][depth][2], label_conv_run_slots) and counts
// ([h * w]) are scratch. Sums per output pixel in a fixed order (bias, then tap by tap, run by
// run: + P[end], - P[start] unless start is 0), the same on every ISA and thread count.
void label_conv(const LabelConv& c, const std::uint8_t* labels, std::uint16_t* runs,
                std::uint16_t* counts, const FeatureMap& out, const Exec& exec) noexcept;

}  // namespace occwm::kernels
