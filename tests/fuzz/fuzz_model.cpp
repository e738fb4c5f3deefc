// libFuzzer target for the model file loader (.occwm): any input must load or be refused with
// occwm::FormatError; nothing else may escape, crash or trip ASan/UBSan. Each input is tried
// as given and again with its trailer resealed (checksum recomputed), so that mutations also
// reach the checks behind the checksum and the success path.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "occwm/error.h"
#include "occwm/model_file.h"

namespace {

void try_load(std::span<const std::uint8_t> bytes) {
  try {
    const occwm::ModelGraph g = occwm::load_model_from_memory(bytes);
    // A loaded graph's views must be readable: touch the first and last element of a few.
    volatile float sink = 0.0f;
    for (const occwm::TensorView* v : {&g.tokenizer.class_embed, &g.tokenizer.codebook}) {
      if (!v->empty()) sink = sink + v->data[0] + v->data[v->numel() - 1];
    }
    (void)sink;
  } catch (const occwm::FormatError&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try_load({data, size});
  if (size > occwm::kModelTrailerSize) {
    std::vector<std::uint8_t> sealed(data, data + size - occwm::kModelTrailerSize);
    occwm::append_model_trailer(sealed);
    try_load(sealed);
  }
  return 0;
}
