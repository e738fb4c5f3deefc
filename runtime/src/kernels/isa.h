// Run-time choice of the kernels' instruction set.
#pragma once

#include <string_view>

#include "kernels/types.h"

namespace occwm::kernels {

// The best ISA this CPU supports (avx512f > avx2+fma > portable); always kPortable off x86-64.
Isa best_supported_isa() noexcept;
bool isa_supported(Isa isa) noexcept;
std::string_view isa_name(Isa isa) noexcept;
// "portable" | "avx2" | "avx512" -> true and *out set; anything else -> false.
bool parse_isa(std::string_view text, Isa* out) noexcept;

}  // namespace occwm::kernels
