#include "kernels/activation.h"

#include "kernels/fast_math.h"

namespace occwm::kernels {
namespace {

// One loop body; the target attributes below only change the vector width it compiles to.
#define OCCWM_SILU_LOOP \
  for (long i = 0; i < n; ++i) x[i] = silu_fast(x[i]);

void silu_portable(float* x, long n) { OCCWM_SILU_LOOP }

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
__attribute__((target("avx2,fma"))) void silu_avx2(float* x, long n) { OCCWM_SILU_LOOP }
__attribute__((target("avx512f"))) void silu_avx512(float* x, long n) { OCCWM_SILU_LOOP }
#else
void silu_avx2(float* x, long n) { silu_portable(x, n); }
void silu_avx512(float* x, long n) { silu_portable(x, n); }
#endif

#undef OCCWM_SILU_LOOP

}  // namespace

void silu_row(float* x, long n, Isa isa) noexcept {
  switch (isa) {
    case Isa::kAvx512:
      silu_avx512(x, n);
      return;
    case Isa::kAvx2:
      silu_avx2(x, n);
      return;
    case Isa::kAuto:
    case Isa::kPortable:
      break;
  }
  silu_portable(x, n);
}

}  // namespace occwm::kernels
