#pragma once
// zstd compression of voxel payloads and the 1-bit packing of masks (internal to the runtime).
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace occwm::detail {

std::vector<std::uint8_t> zstd_compress(std::span<const std::uint8_t> raw, int level);
// Decompresses exactly `raw_size` bytes; throws FormatError (prefixed by `what`) if the frame
// is corrupt or does not decode to exactly raw_size bytes.
std::vector<std::uint8_t> zstd_decompress(std::span<const std::uint8_t> data, std::size_t raw_size,
                                          const std::string& what);

// 0/1 bytes -> bits, least significant bit first.
std::vector<std::uint8_t> pack_bits(std::span<const std::uint8_t> values);
std::vector<std::uint8_t> unpack_bits(std::span<const std::uint8_t> bits, std::size_t count);

}  // namespace occwm::detail
