// One streaming step of the world model (docs/model.md "Streaming contract"): the tokens of
// world frame f and its pose condition in, the logits of frame f + 1 out (WorldBufs::logits,
// argmax to out_tokens). An aligned model's step embeds the cell features of the history
// warped into frame f + 1's grid instead and decodes its cells (head_norm, unpool) into
// AlignedBufs::decoded; aligned_finish then makes the voxel logits. The step writes frame f's slot
// of every ring (state.h); with f == n it is the head slot of the committed history, with f > n a
// rollout scratch slot.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/blocks.h"
#include "engine/state.h"

namespace occwm::engine {

struct StepInput {
  const std::int32_t* tokens = nullptr;  // token_count codes (validated)
  const float* pose = nullptr;           // pose_dim floats (ignored by pose-free variants)
  long f = 0;                            // world frame index since reset
  long n = 0;                            // committed steps (f >= n)
  const AlignedP* aligned = nullptr;     // aligned models: the embed and unpool linears
  const AlignedBufs* ab = nullptr;       // their features (in) and decoded cells (out)
};

void run_world_step(const WorldP& w, const WorldBufs& b, std::vector<LayerState>& enc,
                    std::vector<LayerState>& dec, const StepInput& in, int hx, int hy,
                    std::int32_t* out_tokens, const Exec& e, BlockTrace* trace) noexcept;

}  // namespace occwm::engine
