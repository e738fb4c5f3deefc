// Sizes the kernels keep on the stack; Model creation refuses graphs that exceed them.
#pragma once

namespace occwm::kernels {

inline constexpr int kMaxNormChannels = 1024;  // GroupNorm / LayerNorm width
inline constexpr int kMaxAttentionKeys = 256;  // attention window
inline constexpr int kMaxClasses = 64;         // tokenizer classes
inline constexpr int kMaxSegments = 512;       // kt * kx * ky of a conv

}  // namespace occwm::kernels
