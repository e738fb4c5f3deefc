// A full-window recompute of the world model for tests: every layer evaluated over the whole
// teacher-forced sequence at once (explicit past frames for each causal conv, explicit K/V of
// the last W frames for each attention), no streaming state at all. Compared against a
// Session's streaming steps. Test-only.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "occwm/model.h"
#include "occwm/session.h"

namespace occwm::testing {

// tokens[t] (token_count codes), conds[t] (the 18-float condition of frame t) -> logits[t]
// ([cell][code]) for t = 0 .. T-1, on one thread with the kernels of `isa` (kAuto: the best).
std::vector<std::vector<float>> full_recompute(const Model& model,
                                               const std::vector<std::vector<std::int32_t>>& tokens,
                                               const std::vector<std::array<float, 18>>& conds,
                                               KernelIsa isa = KernelIsa::kPortable);

}  // namespace occwm::testing
