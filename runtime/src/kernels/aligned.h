// Kernels of the aligned world model (variant roboocc-aligned, docs/model.md "roboocc-aligned";
// reference: tools/python/occwm/model/aligned.py and aligned_inputs.py): the history warped
// into the next grid as the world model's cell features and the vote's log prior, and the
// voxel head that decodes the world model's cells on top of that prior.
// Voxels channels-last: row v = (x * ny + y) * nz + z. Cells: (x / pool, y / pool), row-major.
#pragma once

#include <cstdint>

#include "kernels/geo.h"
#include "kernels/types.h"
#include "occwm/limits.h"

namespace occwm::kernels {

inline constexpr int kAlignedMaxClasses = occwm::kMaxClasses;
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

// The vote's log prior (AlignedConfig: empty_scale, prior_eps, prior_known).
struct AlignedPrior {
  float empty_scale = 0.8f;
  float eps = 0.01f;
  bool known = false;  // over the vote's class mass m (m = 0: the vote itself, all zero)
};

// The inputs of one step from a history of `count` >= 1 sources, newest first (GeoSource: the
// labels and the warp from the next grid into the source's). Per voxel v, codes 0..K-1 the
// classes, K unknown, K+1 outside the source grid:
//   hist_s(v)  each source's trilinear code histogram, in double, rounded to float;
//   vote(v)    their mean: accumulated in double (newest first), divided by count, to float;
//   newest(v)  hist_0(v);
//   m(v)       the vote's class mass, the float sum of vote_0..vote_K-1 in class order.
// Writes features (cells x F, F = 2 (K + 2) Z; feature (ch * Z + z) of a cell is the mean over
// its pool x pool voxels at height z of [vote, newest][ch], summed in (px, py) order in float,
// times 1 / pool^2), prior (voxels x K): log(p_c(v) + eps) with p_c = vote_c(v) * (c == 0 ?
// empty_scale : 1), divided by m(v) when prior.known and m(v) > 0, and m (voxels; nullptr: not
// written).
void aligned_inputs(const GeoSource* sources, int count, const AlignedShape& s,
                    const AlignedPrior& prior_rule, float* features, float* prior, float* known,
                    const Exec& exec) noexcept;

// The per-voxel fusion MLP of the voxel head (AlignedConfig.fusion_hidden):
// f = w_out ReLU(w_in [decoded (K), prior (K) (, m)] + b_in) + b_out, row-major weights.
// Without voxel-context blocks aligned_finish runs the MLP per voxel itself (`output` nullptr);
// with the blocks of AlignedConfig.fusion_dilations the engine computes it as GEMMs over every
// voxel (aligned_fusion_inputs, the two linears, the geometry head's blocks between them) and
// passes it as `output`.
struct AlignedFusion {
  int hidden = 0;                 // <= kAlignedMaxFusion
  bool known_input = false;       // the vote's class mass m is the last input (prior_known)
  const float* w_in = nullptr;    // (hidden, 2 K [+ 1])
  const float* b_in = nullptr;    // (hidden)
  const float* w_out = nullptr;   // (K, hidden)
  const float* b_out = nullptr;   // (K)
  const float* output = nullptr;  // [voxels][K]: the MLP's output, given
  int inputs(int classes) const noexcept { return 2 * classes + (known_input ? 1 : 0); }
};
inline constexpr int kAlignedMaxFusion = 64;

// The fusion MLP's input rows: x[v] = [decoded (K), prior (K) (, m)] (decoded as in
// aligned_finish), [voxels][fusion.inputs(K)].
void aligned_fusion_inputs(const float* decoded, const float* prior, const float* known,
                           const AlignedShape& s, bool known_input, float* x,
                           const Exec& exec) noexcept;

// The voxel head's finish: decoded (cells x pool^2 Z K, entry ((px * pool + py) * Z + z) * K + c
// of a cell the logit of class c at the voxel (cell_x * pool + px, cell_y * pool + py, z)) ->
// logits[v][c] = decoded + prior_scale * prior[v][c] (+ the fusion MLP's output when `fusion`
// is not nullptr; `known` = m of aligned_inputs when fusion->known_input; logits may be
// nullptr) and labels[v] = argmax over the first `label_classes` <= K classes (lowest index on
// ties). decoded == nullptr: the ablation, logits = prior_scale * prior (no fusion).
// gate_power > 0 (AlignedConfig.gate_power; needs `known`): the world model's residual fades
// where the history knew the voxel: logits = prior_scale * prior + g (decoded (+ fusion)),
// g = (1 - clamp(m, 0, 1))^gate_power; 0: no gate, the sums in the order above.
void aligned_finish(const float* decoded, const float* prior, const float* known,
                    const AlignedShape& s, float prior_scale, float gate_power,
                    const AlignedFusion* fusion, int label_classes, float* logits,
                    std::uint8_t* labels, const Exec& exec) noexcept;

}  // namespace occwm::kernels
