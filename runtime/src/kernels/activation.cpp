#include "kernels/activation.h"

#include "kernels/dispatch.h"
#include "kernels/fast_math.h"

namespace occwm::kernels {
namespace {

// One loop body; the target attributes below only change the vector width it compiles to.
#define OCCWM_SILU_LOOP \
  for (long i = 0; i < n; ++i) x[i] = silu_fast(x[i]);

bool silu_portable(float* x, long n) {
  OCCWM_SILU_LOOP
  return true;
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define OCCWM_HAVE_SILU_X86 1
__attribute__((target("avx2,fma"))) bool silu_avx2(float* x, long n) {
  OCCWM_SILU_LOOP
  return true;
}
__attribute__((target("avx512f"))) bool silu_avx512(float* x, long n) {
  OCCWM_SILU_LOOP
  return true;
}
#endif

#undef OCCWM_SILU_LOOP

constexpr Impl<SiluFn> kSilu[] = {
#if defined(OCCWM_HAVE_SILU_X86)
    {Isa::kAvx512, Precision::kFp32, "avx512", silu_avx512},
    {Isa::kAvx2, Precision::kFp32, "avx2", silu_avx2},
#endif
    {Isa::kPortable, Precision::kFp32, "portable", silu_portable},
};

}  // namespace

std::span<const Impl<SiluFn>> silu_table() noexcept { return kSilu; }

void silu_row(float* x, long n, Isa isa) noexcept {
  run_first(silu_table(), isa, Precision::kFp32, x, n);
}

}  // namespace occwm::kernels
