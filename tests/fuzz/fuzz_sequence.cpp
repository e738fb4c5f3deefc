// libFuzzer target: the sequence file parser must refuse or accept any byte string without
// crashing, and whatever it accepts must pass validation and re-encode. Each input is tried as
// given and with its checksum trailer resealed (format 1.1): otherwise almost every mutation
// would stop at the CRC-32 and the parser behind it would go unexplored.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "format/sequence/trailer.h"
#include "occwm/error.h"
#include "occwm/runtime_log.h"
#include "occwm/sequence.h"

namespace {

void parse(std::span<const std::uint8_t> bytes) {
  try {
    const occwm::Sequence seq = occwm::decode_sequence(bytes);
    occwm::validate_sequence(seq);
    (void)occwm::encode_sequence(seq, {.zstd_level = 1});
  } catch (const occwm::FormatError&) {
    // Refusal is the expected outcome for almost every input.
  }
}

}  // namespace

// Format 1.0 inputs (no trailer) would log a warning each: keep the fuzzer's output readable.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  occwm::set_log_level(occwm::LogLevel::kOff);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  parse({data, size});
  // The FlatBuffer part (without a trailer when the input ends with one's magic), resealed.
  std::size_t body = size;
  if (size >= occwm::detail::kSequenceTrailerSize &&
      std::memcmp(data + size - occwm::detail::kSequenceTrailerSize, "OCSQCRC1", 8) == 0) {
    body = size - occwm::detail::kSequenceTrailerSize;
  }
  std::vector<std::uint8_t> sealed(data, data + body);
  occwm::detail::append_sequence_trailer(sealed);
  parse(sealed);
  return 0;
}
