#pragma once
// The AVX-512 F+BW+VL vector traits, shared by the kernels_avx512*.cpp files (each compiled
// with AVX-512 flags; nothing else may include this). 32 zmm registers: 5 inputs per group,
// 8-row blocks for up to 2 inputs.
#include <immintrin.h>

// GCC 12 warns about the undefined upper half inside _mm512_reduce_add_ps itself
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include "kernel_attend_body.hpp"

namespace treemesh::kernels {
namespace {

struct Avx512 {
  using F = __m512;
  static constexpr int kLanes = 16, kRegs = 32, kMaxGroup = 5, kAttendGroup = 6, kScoreRows = 4;
  // 8 rows with a 512-byte prefetch distance measured best (about 20% over 4 rows without)
  static constexpr int kPrefetch = 512;
  static constexpr int row_block(int nb) { return nb <= 2 ? 8 : 4; }
  static F zero() { return _mm512_setzero_ps(); }
  static F set1(float v) { return _mm512_set1_ps(v); }
  static F load(const float* p) { return _mm512_loadu_ps(p); }
  static void store(float* p, F v) { _mm512_storeu_ps(p, v); }
  static F load_bf16(const uint16_t* p) {
    const __m256i h = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
    return _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(h), 16));
  }
  static F fma(F a, F b, F c) { return _mm512_fmadd_ps(a, b, c); }
  static F add(F a, F b) { return _mm512_add_ps(a, b); }
  static F sub(F a, F b) { return _mm512_sub_ps(a, b); }
  static F mul(F a, F b) { return _mm512_mul_ps(a, b); }
  static F max(F a, F b) { return _mm512_max_ps(a, b); }
  static F abs(F a) { return _mm512_abs_ps(a); }
  static float reduce_add(F a) { return _mm512_reduce_add_ps(a); }
  static float reduce_max(F a) { return _mm512_reduce_max_ps(a); }
  static F round_even(F a) { return _mm512_roundscale_ps(a, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC); }
  static F pow2(F n) { return _mm512_scalef_ps(_mm512_set1_ps(1.0f), n); }
  static F zero_where_neg_inf(F in, F v) {
    return _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(in, _mm512_set1_ps(-__builtin_inff()), _CMP_NEQ_OQ), v);
  }
  static void prefetch(const void* p) { _mm_prefetch(static_cast<const char*>(p), _MM_HINT_T0); }

  // bf16 without AVX512-BF16: 32 elements per step as even (<< 16) and odd (masked) fp32.
  static constexpr int kBf16Step = 32;
  struct BW {
    F e, o;
  };
  using BX = BW;
  static BW bf16_w(const uint16_t* p) {
    const __m512i raw = _mm512_loadu_si512(p);
    return {_mm512_castsi512_ps(_mm512_slli_epi32(raw, 16)),
            _mm512_castsi512_ps(_mm512_and_si512(raw, _mm512_set1_epi32(int32_t(0xffff0000u))))};
  }
  static BX bf16_x(const uint16_t* p) { return bf16_w(p); }
  static F bf16_dot(F acc, BW w, BX x) { return _mm512_fmadd_ps(w.o, x.o, _mm512_fmadd_ps(w.e, x.e, acc)); }

  // int8 without VNNI: vpmaddubsw of |w| and x negated where w < 0 (AVX-512 has no vpsignb),
  // pair sums at most 2 * 127 * 127: exact, as the AVX2 form.
  using I = __m512i;
  struct IW {
    __m512i a;
    __mmask64 neg;
  };
  using IX = __m512i;
  static constexpr int kInt8Step = 64, kXOffset = 0;
  static I zero_i() { return _mm512_setzero_si512(); }
  static IW int8_w(const int8_t* p) {
    const __m512i w = _mm512_loadu_si512(p);
    return {_mm512_abs_epi8(w), _mm512_movepi8_mask(w)};
  }
  static IX int8_x(const uint8_t* p) { return _mm512_loadu_si512(p); }
  static I int8_dot(I acc, IW w, IX x) {
    const __m512i xs = _mm512_mask_sub_epi8(x, w.neg, _mm512_setzero_si512(), x);
    const __m512i pairs = _mm512_maddubs_epi16(w.a, xs);
    return _mm512_add_epi32(acc, _mm512_madd_epi16(pairs, _mm512_set1_epi16(1)));
  }
  static int32_t reduce_i(I a) { return _mm512_reduce_add_epi32(a); }
  static int32_t x_value(uint8_t u) { return int8_t(u); }
  // 16 values: x / s rounded to nearest even (MXCSR), clamped, plus Offset, as bytes.
  template <int Offset = 0>
  static void quantize_store(F v, F s, uint8_t* dst) {
    __m512i q = _mm512_cvtps_epi32(_mm512_div_ps(v, s));
    q = _mm512_min_epi32(_mm512_max_epi32(q, _mm512_set1_epi32(-127)), _mm512_set1_epi32(127));
    q = _mm512_add_epi32(q, _mm512_set1_epi32(Offset));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst), _mm512_cvtepi32_epi8(q));
  }
};

}  // namespace

// The AVX512-BF16 and VNNI bodies (kernels_avx512_bf16.cpp, kernels_avx512_vnni.cpp).
void avx512_bf16_rows(void* ctx, int64_t begin, int64_t end);
void avx512_vnni_int8_rows(void* ctx, int64_t begin, int64_t end);
void avx512_vnni_quantize(const uint16_t* x, int64_t n, int64_t in, uint8_t* xq, float* sx);
constexpr int kAvx512VnniOffset = 128;

}  // namespace treemesh::kernels
