// The runtime's size limits, one place each: what the model-file loader, the converter, the
// sessions and the C API check against.
#pragma once

namespace occwm {

// Observed frames a geometry or aligned head may keep (its `history`).
inline constexpr int kMaxHistory = 64;
// Classes of a class table (labels 0..kMaxClasses-1; 255 unknown): the metrics' and the
// readers' capacity, and an aligned model's most classes.
inline constexpr int kMaxClasses = 32;
// Forecast steps of one occwm_session_rollout call (the C API converts the poses on its stack).
inline constexpr int kMaxCRolloutSteps = 64;

}  // namespace occwm
