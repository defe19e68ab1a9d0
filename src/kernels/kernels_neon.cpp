// The AArch64 NEON kernels, and the table that swaps in the dotprod int8 body where the CPU
// has it (Armv8.2 sdot; detected through getauxval in isa.cpp).
#include "simd_neon.hpp"

namespace treemesh::kernels {
namespace {

constexpr KernelTable make(const char* name, bool dotprod) {
  return {name,
          true,
          fp32_rows<Neon>,
          bf16_rows<Neon>,
          dotprod ? neon_dotprod_int8_rows : int8_rows<Neon>,
          Neon::kXOffset,
          quantize_inputs<Neon>,
          attend_kernel<Neon>,
          softmax_bf16_rows<Neon>};
}
constexpr KernelTable kPlain = make("treemesh-neon", false);
constexpr KernelTable kDotprod = make("treemesh-neon-dotprod", true);

}  // namespace

const KernelTable& neon_table(bool dotprod) { return dotprod ? kDotprod : kPlain; }

}  // namespace treemesh::kernels
