// The tokenizer (VQ-VAE) on one frame: labels -> tokens (encoder + nearest code) and
// tokens -> per-voxel classes (decoder + classifier). Inputs must be validated by the caller.
#pragma once

#include <cstdint>

#include "engine/blocks.h"
#include "engine/state.h"

namespace occwm::engine {

void run_encoder(const TokenizerP& t, const TokBufs& b, const std::uint8_t* labels,
                 std::int32_t* tokens, const Exec& e, BlockTrace* trace) noexcept;

// Any of labels / probs / logits may be null.
void run_decoder(const TokenizerP& t, const TokBufs& b, const std::int32_t* tokens,
                 std::uint8_t* labels, float* probs, float* logits, const Exec& e,
                 BlockTrace* trace) noexcept;

}  // namespace occwm::engine
