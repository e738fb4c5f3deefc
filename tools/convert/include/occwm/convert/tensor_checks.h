#pragma once
// Integrity checks of exported tensors (docs/export-format.md): the sha256 model.json records
// for every tensor, and finite weights.
#include <cstdint>
#include <span>
#include <string>

namespace occwm::convert {

// Lower-case hex sha256 of `bytes` (empty if the digest could not be computed).
std::string sha256_hex(std::span<const std::uint8_t> bytes);

// Index of the first NaN or infinite float32 (little-endian) in `bytes`, -1 if none.
long first_non_finite_f32(std::span<const std::uint8_t> bytes);

}  // namespace occwm::convert
