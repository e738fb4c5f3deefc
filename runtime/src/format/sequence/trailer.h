#pragma once
// The sequence file's integrity trailer (format 1.1, docs/sequence-format.md "Integrity"):
// 16 bytes after the FlatBuffer: "OCSQCRC1", the CRC-32 (zlib's) of every byte before the
// trailer, and that byte count, both uint32 little-endian.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace occwm::detail {

inline constexpr std::size_t kSequenceTrailerSize = 16;

// Appends the trailer over bytes[0 .. size).
void append_sequence_trailer(std::vector<std::uint8_t>& bytes);

// The FlatBuffer part of a file. With a trailer (has_trailer) its length and CRC are verified
// (FormatError naming `name` when they do not match); without one, the whole input.
struct SequenceBody {
  std::span<const std::uint8_t> bytes;
  bool has_trailer = false;
};
SequenceBody split_sequence_trailer(std::span<const std::uint8_t> file, const std::string& name);

}  // namespace occwm::detail
