// The int8 GEMV with AVX-512 VNNI vpdpbusd (compiled with -mavx512vnni added): 64 unsigned
// input bytes (xq + 128) times 64 signed weights into 16 int32 lanes per instruction; the
// offset comes off as 128 * row_sum.
#include "simd_avx512.hpp"

namespace treemesh::kernels {
namespace {

struct Avx512Vnni : Avx512 {
  using IW = __m512i;
  static constexpr int kXOffset = kAvx512VnniOffset;
  static IW int8_w(const int8_t* p) { return _mm512_loadu_si512(p); }
  static I int8_dot(I acc, IW w, IX x) { return _mm512_dpbusd_epi32(acc, x, w); }
  static int32_t x_value(uint8_t u) { return u; }
  static void quantize_store(F v, F s, uint8_t* dst) { Avx512::quantize_store<kXOffset>(v, s, dst); }
};

}  // namespace

void avx512_vnni_int8_rows(void* ctx, int64_t begin, int64_t end) { int8_rows<Avx512Vnni>(ctx, begin, end); }
void avx512_vnni_quantize(const uint16_t* x, int64_t n, int64_t in, uint8_t* xq, float* sx) {
  quantize_inputs<Avx512Vnni>(x, n, in, xq, sx);
}

}  // namespace treemesh::kernels
