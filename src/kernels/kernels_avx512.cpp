// The AVX-512 F+BW+VL kernels (compiled with -mavx512f -mavx512bw -mavx512vl), and the tables
// that swap in the AVX512-BF16 / VNNI bodies where the CPU has them.
#include "simd_avx512.hpp"

namespace treemesh::kernels {
namespace {

// One table per (bf16, vnni): constant-initialised, so no vector code runs at start-up.
constexpr KernelTable make(const char* name, bool bf16, bool vnni) {
  return {name,
          true,
          fp32_rows<Avx512>,
          bf16 ? avx512_bf16_rows : bf16_rows<Avx512>,
          vnni ? avx512_vnni_int8_rows : int8_rows<Avx512>,
          vnni ? kAvx512VnniOffset : Avx512::kXOffset,
          vnni ? avx512_vnni_quantize : quantize_inputs<Avx512>,
          attend_kernel<Avx512>,
          softmax_bf16_rows<Avx512>};
}
constexpr KernelTable kPlain = make("treemesh-avx512", false, false);
constexpr KernelTable kBf16 = make("treemesh-avx512-bf16", true, false);
constexpr KernelTable kVnni = make("treemesh-avx512-vnni", false, true);
constexpr KernelTable kBoth = make("treemesh-avx512-bf16-vnni", true, true);

}  // namespace

const KernelTable& avx512_table(bool bf16, bool vnni) {
  return bf16 ? (vnni ? kBoth : kBf16) : (vnni ? kVnni : kPlain);
}

}  // namespace treemesh::kernels
