// Kernels of the aligned world model (variant roboocc-aligned, docs/model.md "roboocc-aligned";
// reference: tools/python/occwm/model/aligned.py and aligned_inputs.py): the history warped
// into the next grid as the world model's cell features and the vote's log prior, and the
// voxel head that decodes the world model's cells on top of that prior.
// Voxels channels-last: row v = (x * ny + y) * nz + z. Cells: (x / pool, y / pool), row-major.
#pragma once

#include <cstdint>

#include "kernels/geo.h"
#include "kernels/types.h"

namespace occwm::kernels {

inline constexpr int kAlignedMaxClasses = 32;
inline constexpr int kAlignedMaxCodes = kAlignedMaxClasses + 2;  // classes, unknown, outside

struct AlignedShape {
  int nx = 0, ny = 0, nz = 0;  // the grid
  int classes = 0;             // K: the model's class table (labels 0..K-1, `unknown`)
  int unknown = 255;
  int pool = 2;  // cell = pool x pool voxels in x, y
  int codes() const noexcept { return classes + 2; }
  int features() const noexcept { return 2 * codes() * nz; }  // per cell
  int cells_x() const noexcept { return nx / pool; }
  int cells_y() const noexcept { return ny / pool; }
};

// The inputs of one step from a history of `count` >= 1 sources, newest first (GeoSource: the
// labels and the warp from the next grid into the source's). Per voxel v, codes 0..K-1 the
// classes, K unknown, K+1 outside the source grid:
//   hist_s(v)  each source's trilinear code histogram, in double, rounded to float;
//   vote(v)    their mean: accumulated in double (newest first), divided by count, to float;
//   newest(v)  hist_0(v).
// Writes features (cells x F, F = 2 (K + 2) Z; feature (ch * Z + z) of a cell is the mean over
// its pool x pool voxels at height z of [vote, newest][ch], summed in (px, py) order in float,
// times 1 / pool^2) and prior (voxels x K): log(vote_c(v) * (c == 0 ? empty_scale : 1) + eps).
void aligned_inputs(const GeoSource* sources, int count, const AlignedShape& s, float empty_scale,
                    float eps, float* features, float* prior, const Exec& exec) noexcept;

// The per-voxel fusion MLP of the voxel head (AlignedConfig.fusion_hidden):
// f = w_out ReLU(w_in [decoded (K), prior (K)] + b_in) + b_out, row-major weights.
struct AlignedFusion {
  int hidden = 0;                // <= kAlignedMaxFusion
  const float* w_in = nullptr;   // (hidden, 2 K)
  const float* b_in = nullptr;   // (hidden)
  const float* w_out = nullptr;  // (K, hidden)
  const float* b_out = nullptr;  // (K)
};
inline constexpr int kAlignedMaxFusion = 64;

// The voxel head's finish: decoded (cells x pool^2 Z K, entry ((px * pool + py) * Z + z) * K + c
// of a cell the logit of class c at the voxel (cell_x * pool + px, cell_y * pool + py, z)) ->
// logits[v][c] = decoded + prior_scale * prior[v][c] (+ the fusion MLP's output when `fusion`
// is not nullptr; logits may be nullptr) and labels[v] = argmax over the first
// `label_classes` <= K classes (lowest index on ties).
void aligned_finish(const float* decoded, const float* prior, const AlignedShape& s,
                    float prior_scale, const AlignedFusion* fusion, int label_classes,
                    float* logits, std::uint8_t* labels, const Exec& exec) noexcept;

}  // namespace occwm::kernels
