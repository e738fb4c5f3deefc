// The roboocc-geo head on one forecast: warp the source frames (the last observed frame or, with
// a history, the last observed frames; in a feedback rollout the previous forecast) into the
// next grid, run the head, write classes/probabilities.
#pragma once

#include <cstdint>

#include "engine/blocks.h"
#include "engine/state.h"
#include "kernels/geo.h"
#include "occwm/session_params.h"

namespace occwm::engine {

// The warp from the source grid (grid_to_world `from`) to the target grid (`to`), in voxels.
kernels::GeoWarp geo_warp(const FramePose& from, const FramePose& to, float voxel_size) noexcept;

// The separable blocks on a volume of `c` channels ([voxels][c], voxels = nx ny nz): per block
// h = ReLU(h + pointwise(depthwise(h))), ping-ponging between h and next with u as scratch.
// Returns the buffer that holds the result (h or next). Each block's output is traced by name.
float* run_separable_blocks(const std::vector<GeoBlockP>& blocks, float* h, float* next, float* u,
                            int nx, int ny, int nz, int c, long frame, const Exec& e,
                            BlockTrace* trace) noexcept;

// token_class: the token model's decoded forecast (token_input heads only, else nullptr);
// labels / probs may be nullptr. `frame` labels the trace.
// sources: `count` frames newest first (count 1 unless the head has a history).
void run_geo_head(const GeoP& g, const TokenizerP& t, const GeoBufs& b,
                  const kernels::GeoSource* sources, int count, const std::uint8_t* token_class,
                  std::uint8_t* labels, float* probs, long frame, const Exec& e,
                  BlockTrace* trace) noexcept;

}  // namespace occwm::engine
