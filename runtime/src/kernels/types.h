// Shared types of the inference kernels: the execution context (threads, instruction set) and
// the channels-last feature map every kernel reads and writes.
//
// Kernels never allocate, never throw and partition work by output element only, so a result is
// bit-identical for any thread count (a reduction is never split across threads).
#pragma once

#include <cstdint>

#include "occwm/session_params.h"

namespace occwm::kernels {

// One ISA enum for the API and the kernels: SessionParams::isa is the request, Exec::isa the
// resolved choice. The session resolves kAuto before any kernel runs; a kernel handed kAuto
// runs its portable loop.
using Isa = ::occwm::KernelIsa;

struct Exec {
  int threads = 1;
  Isa isa = Isa::kPortable;
  // bf16 operands (fp32 accumulation) for the matrices packed with a bf16 copy (gemm.h): on
  // AVX512_BF16 when isa is kAvx512 and the CPU has it, otherwise the portable bf16 kernel.
  bool bf16 = false;
  // bf16 sessions: scratch (planned in the arena) where conv() rounds its input maps to bf16
  // once per call, so that the bf16 GEMM reads them instead of rounding each A row in every
  // tile (a 3x3 conv reads each input value 9 times, HSTA's 3x7x7 147 times). nullptr or too
  // small: the GEMM rounds as it reads (the same values).
  std::uint16_t* bf16_scratch = nullptr;
  long bf16_scratch_len = 0;  // uint16 values
};

// kSilu: x * sigmoid(x) by silu_row (activation.h) of the kernel's ISA, on each finished tile.
enum class Act : std::uint8_t { kNone = 0, kRelu = 1, kSilu = 2 };

// A 2D feature map stored channels-last with a zero border of `pad` pixels on every side:
// element (x, y, c) is at data[((x + pad) * (w + 2 pad) + (y + pad)) * stride + c],
// 0 <= c < channels <= stride. `stride` > `channels` lets two maps share one buffer (e.g. the
// two HSTA branches writing the halves of the fuse input).
struct FeatureMap {
  float* data = nullptr;
  int h = 0, w = 0, pad = 0, stride = 0, channels = 0;

  [[nodiscard]] int padded_w() const { return w + 2 * pad; }
  [[nodiscard]] long pixel_index(int x, int y) const {
    return static_cast<long>(x + pad) * padded_w() + (y + pad);
  }
  [[nodiscard]] float* at(int x, int y) const { return data + pixel_index(x, y) * stride; }
  // Floats the whole padded buffer spans.
  [[nodiscard]] long span_floats() const {
    return static_cast<long>(h + 2 * pad) * padded_w() * stride;
  }
};

// The floats a map of this geometry needs.
constexpr long map_floats(int h, int w, int pad, int stride) {
  return static_cast<long>(h + 2 * pad) * (w + 2 * pad) * stride;
}

}  // namespace occwm::kernels
