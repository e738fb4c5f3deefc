// libFuzzer target: the sequence file parser must refuse or accept any byte string without
// crashing, and whatever it accepts must pass validation and re-encode.
#include <cstddef>
#include <cstdint>
#include <span>

#include "occwm/error.h"
#include "occwm/sequence.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const occwm::Sequence seq = occwm::decode_sequence(std::span<const std::uint8_t>(data, size));
    occwm::validate_sequence(seq);
    (void)occwm::encode_sequence(seq, {.zstd_level = 1});
  } catch (const occwm::FormatError&) {
    // Refusal is the expected outcome for almost every input.
  }
  return 0;
}
