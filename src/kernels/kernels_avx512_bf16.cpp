// The bf16 GEMV with AVX512-BF16 vdpbf16ps (compiled with -mavx512bf16 added): 32 bf16
// products per instruction, pairs summed in fp32.
#include "simd_avx512.hpp"

namespace treemesh::kernels {
namespace {

struct Avx512Bf16 : Avx512 {
  using BW = __m512bh;
  using BX = __m512bh;
  static BW bf16_w(const uint16_t* p) { return (__m512bh)_mm512_loadu_si512(p); }
  static BX bf16_x(const uint16_t* p) { return (__m512bh)_mm512_loadu_si512(p); }
  static F bf16_dot(F acc, BW w, BX x) { return _mm512_dpbf16_ps(acc, w, x); }
};

}  // namespace

void avx512_bf16_rows(void* ctx, int64_t begin, int64_t end) { bf16_rows<Avx512Bf16>(ctx, begin, end); }

}  // namespace treemesh::kernels
