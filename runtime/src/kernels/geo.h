// Kernels of the geometry-grounded head (variant roboocc-geo, docs/model.md "roboocc-geo"):
// the warp of the last frame into the next frame's grid fused with the head's input
// projection, the depthwise dilated 3D conv of its blocks, and the final logits + prior.
// Channels-last over voxels: row v = (x * ny + y) * nz + z, `channels` floats per row.
// kernels/geo_reference.h has the plain twins they are tested against.
#pragma once

#include <cstdint>

#include "kernels/types.h"

namespace occwm::kernels {

inline constexpr int kGeoCodes = 14;  // 0..11 the source class, 12 unknown, 13 outside
inline constexpr int kGeoUnknownCode = 12;
inline constexpr int kGeoOutsideCode = 13;

// Next-grid voxel centre c (voxel units) -> last-grid position q = r c + t (t in voxels):
// q = ((r[.][0] cx + r[.][1] cy) + t) + r[.][2] cz, in double, as the pose-warp baseline.
struct GeoWarp {
  double r[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  double t[3] = {0, 0, 0};
};

// The head's input projection, folded into per-code tables at prepare time (C = channels):
//   h(v) = ReLU(code_tab[code(v)] + sum_corners w_c hist_tab[code_c] + sum_a off_w[a] off_a(v)
//               + tok_tab[token_class(v)])
// code_tab includes the bias; tok_tab/token_class are nullptr without token input.
struct GeoEmbedTables {
  int channels = 0;
  const float* code_tab = nullptr;  // [kGeoCodes][C]
  const float* hist_tab = nullptr;  // [kGeoCodes][C]
  const float* off_w = nullptr;     // [3][C]
  const float* tok_tab = nullptr;   // [classes][C] or nullptr
};

// labels: the last frame (0..classes-1 or `unknown_label`), nx * ny * nz. Writes code[v]
// (0..13, uint8) and h (voxels x C).
void geo_embed(const std::uint8_t* labels, int nx, int ny, int nz, int unknown_label,
               const GeoWarp& warp, const GeoEmbedTables& tab, const std::uint8_t* token_class,
               std::uint8_t* code, float* h, const Exec& exec) noexcept;

// out[v][c] = sum over the k^3 taps of w[tap][c] * in[v + d * (tap offset)][c], zero outside
// the grid. w is tap-major: [(i * k + j) * k + l][C] for offsets (i, j, l) - k / 2 along (x, y, z).
void depthwise3d(const float* in, int nx, int ny, int nz, int channels, const float* w, int k,
                 int dilation, float* out, const Exec& exec) noexcept;

// logits[v][p(v)] += prior_scale where p(v) is the pose-warp class of code[v] (codes 12, 13 ->
// class 0); then labels (argmax, lowest index on ties) unless nullptr. `classes` logits per
// voxel. Probabilities: softmax_rows (ops.h) over the result.
void geo_finish(int voxels, int classes, const std::uint8_t* code, float prior_scale, float* logits,
                std::uint8_t* labels, const Exec& exec) noexcept;

// One source frame of the history warp (format 1.2 heads): its labels and the warp from the
// target grid into its grid.
struct GeoSource {
  const std::uint8_t* labels = nullptr;
  GeoWarp warp;
};

// The warp over a history of `count` >= 1 sources, newest first (kernels/geo_history.cpp).
// Per voxel v: each source's trilinear code histogram (double, rounded to float as geo_embed's
// reference does), averaged over the sources in double, newest first, then rounded to float:
// hist(v). code(v) and the offset are the newest source's. Writes code, h =
// ReLU(code_tab[code] + sum_k hist_k hist_tab[k] + sum_a off_a off_w[a] + tok_tab[token]) and
// prior[v][c] = hist_c(v) for the `classes` classes, prior[v][0] scaled by empty_scale (zero
// everywhere: no source of the history knows the voxel).
void geo_embed_history(const GeoSource* sources, int count, int nx, int ny, int nz,
                       int unknown_label, const GeoEmbedTables& tab,
                       const std::uint8_t* token_class, int classes, float empty_scale,
                       std::uint8_t* code, float* prior, float* h, const Exec& exec) noexcept;

// The finish of a history head: p(v) = prior[v] (soft) or the one-hot of code[v]'s pose-warp
// class (nearest, soft == false); known(v) = some prior[v][c] > 0. logits[v] += prior_scale *
// p(v), or with unknown_only, logits[v] = prior_scale * p(v) where known(v). Then labels
// (argmax, lowest index on ties) unless nullptr.
void geo_finish_history(int voxels, int classes, const std::uint8_t* code, const float* prior,
                        bool soft, bool unknown_only, float prior_scale, float* logits,
                        std::uint8_t* labels, const Exec& exec) noexcept;

}  // namespace occwm::kernels
