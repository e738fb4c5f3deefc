// The one dispatch point of the kernels: every op with more than one implementation lists them
// in a table of (ISA, precision, implementation), and the op runs the first entry of the
// session's precision whose ISA is the session's (resolved) ISA or portable, and which takes the
// call's shape. Ops hold no ISA switches of their own.
//
// An entry returns false, touching nothing, for a shape it does not take (e.g. the AVX-512
// depthwise kernel for 16 channels only); every table ends, for each precision it lists, with a
// portable entry that takes every shape. Tables list the fastest entry first. The op-by-op test
// (tests/cpp/test_kernel_table.cpp) runs every entry the CPU has against the reference twin
// (kernels/reference.h, geo_reference.h), with the tolerance of the entry's precision.
#pragma once

#include <cstdint>
#include <span>

#include "kernels/types.h"

namespace occwm::kernels {

struct GemmCall;
struct GeoWarp;
struct GeoEmbedTables;
struct LabelConv;
struct AlignedShape;
struct AlignedPrior;
struct GeoSource;
struct AlignedFusion;

enum class Precision : std::uint8_t { kFp32 = 0, kBf16 = 1, kInt8 = 2 };

template <class Fn>
struct Impl {
  Isa isa = Isa::kPortable;
  Precision precision = Precision::kFp32;
  const char* name = "";  // for tests, benchmarks and logs
  Fn* fn = nullptr;
};

// The entry for (isa, precision): the first one whose ISA is `isa` or portable and that takes
// the shape. kAuto runs the portable entries (the session resolves kAuto before any kernel runs).
template <class Fn, class... Args>
inline void run_first(std::span<const Impl<Fn>> table, Isa isa, Precision precision,
                      Args&&... args) noexcept {
  for (const Impl<Fn>& e : table)
    if (e.precision == precision && (e.isa == isa || e.isa == Isa::kPortable) && e.fn(args...))
      return;
}

// An entry for a kernel that takes every call of its op (the GEMMs): `Kernel` wrapped as the
// table's bool-returning function.
template <class Call, void (*Kernel)(const Call&, const Exec&) noexcept>
bool takes_all(const Call& call, const Exec& exec) {
  Kernel(call, exec);
  return true;
}

// ---- The ops and their tables -------------------------------------------------------------

// gemm (gemm.h): fp32 and bf16 entries; every entry takes every call (bf16 only those
// bf16_applies() accepts, which gemm() checks before asking for the bf16 entries).
using GemmFn = bool(const GemmCall& call, const Exec& exec);
std::span<const Impl<GemmFn>> gemm_table() noexcept;

// gemm_int8 (gemm_int8.h): int8 entries only.
struct Int8GemmCall;
using GemmInt8Fn = bool(const Int8GemmCall& call, const Exec& exec);
std::span<const Impl<GemmInt8Fn>> gemm_int8_table() noexcept;

// silu_row (activation.h): x[i] = x[i] * sigmoid(x[i]), i < n.
using SiluFn = bool(float* x, long n);
std::span<const Impl<SiluFn>> silu_table() noexcept;

// geo_embed (geo.h) of grid rows [x0, x1).
struct GeoEmbedArgs {
  const std::uint8_t* labels;
  int nx, ny, nz, unknown;
  const GeoWarp* warp;
  const GeoEmbedTables* tab;
  const std::uint8_t* token_class;
  std::uint8_t* code;
  float* h;
};
using GeoEmbedFn = bool(int x0, int x1, const GeoEmbedArgs& a);
std::span<const Impl<GeoEmbedFn>> geo_embed_table() noexcept;

// depthwise3d (geo.h) of grid rows [x0, x1).
struct DepthwiseArgs {
  const float* in;
  int nx, ny, nz, channels;
  const float* w;
  int k, dilation;
  float* out;
};
using DepthwiseFn = bool(int x0, int x1, const DepthwiseArgs& a);
std::span<const Impl<DepthwiseFn>> depthwise_table() noexcept;

// label_conv (label_conv.h) of output rows [x0, x1), from the runs of every pixel.
using LabelConvFn = bool(const LabelConv& c, int x0, int x1, const std::uint16_t* runs,
                         const std::uint16_t* counts, const FeatureMap& out);
std::span<const Impl<LabelConvFn>> label_conv_table() noexcept;

// cell_attention (ops.h) of cells [c0, c1).
struct AttentionArgs {
  int heads, head_dim;
  const float* q;
  const float* const* keys;
  const float* const* values;
  int n;
  const float* slopes;
  float* out;
};
using AttentionFn = bool(int c0, int c1, const AttentionArgs& a);
std::span<const Impl<AttentionFn>> attention_table() noexcept;

// argmax_rows / argmin_rows (ops.h) of rows [r0, r1): the first best index of each row.
using BestInRowsFn = bool(int r0, int r1, int n, const float* scores, bool max, std::int32_t* out);
std::span<const Impl<BestInRowsFn>> best_in_rows_table() noexcept;

// classify_voxels (ops.h), labels only, of cells [c0, c1).
struct ClassifyArgs {
  int depth, dim, classes;
  const float* features;
  long stride;
  const float* weight;
  const float* bias;
  std::uint8_t* labels;
};
using ClassifyFn = bool(int c0, int c1, const ClassifyArgs& a);
std::span<const Impl<ClassifyFn>> classify_labels_table() noexcept;

// aligned_inputs (aligned.h) of cell rows [x0, x1).
struct AlignedInputsArgs {
  const GeoSource* sources;
  int count;
  const AlignedShape* shape;
  const AlignedPrior* rule;
  float* features;
  float* prior;
  float* known;
};
using AlignedInputsFn = bool(int x0, int x1, const AlignedInputsArgs& a);
std::span<const Impl<AlignedInputsFn>> aligned_inputs_table() noexcept;

// aligned_finish (aligned.h) of grid rows [x0, x1); label_classes already clamped to 1..K, the
// fusion nullptr for the ablation.
struct AlignedFinishArgs {
  const float* decoded;
  const float* prior;
  const float* known;
  const AlignedShape* shape;
  float prior_scale, gate_power;
  const AlignedFusion* fusion;
  int label_classes;
  float* logits;
  std::uint8_t* labels;
};
using AlignedFinishFn = bool(int x0, int x1, const AlignedFinishArgs& a);
std::span<const Impl<AlignedFinishFn>> aligned_finish_table() noexcept;

}  // namespace occwm::kernels
