// The AVX2+FMA+F16C kernels (compiled with -mavx2 -mfma -mf16c; run only where the CPU has
// them). 16 ymm registers: at most 3 inputs per group, row blocks sized so that the
// accumulators, the inputs and the weight chunk fit (row_block).
#include <immintrin.h>

#include "kernel_attend_body.hpp"

namespace treemesh::kernels {
namespace {

struct Avx2 {
  using F = __m256;
  static constexpr int kLanes = 8, kRegs = 16, kMaxGroup = 3, kAttendGroup = 2, kScoreRows = 4;
  static constexpr int kPrefetch = 512;
  // 1 input: 8 rows (8 accumulators + 2 input halves + 2 weight halves), 2: 4 rows, 3: 2 rows.
  static constexpr int row_block(int nb) { return nb == 1 ? 8 : nb == 2 ? 4 : 2; }
  static F zero() { return _mm256_setzero_ps(); }
  static F set1(float v) { return _mm256_set1_ps(v); }
  static F load(const float* p) { return _mm256_loadu_ps(p); }
  static void store(float* p, F v) { _mm256_storeu_ps(p, v); }
  static F load_bf16(const uint16_t* p) {
    const __m128i h = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    return _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_cvtepu16_epi32(h), 16));
  }
  static F fma(F a, F b, F c) { return _mm256_fmadd_ps(a, b, c); }
  static F add(F a, F b) { return _mm256_add_ps(a, b); }
  static F sub(F a, F b) { return _mm256_sub_ps(a, b); }
  static F mul(F a, F b) { return _mm256_mul_ps(a, b); }
  static F max(F a, F b) { return _mm256_max_ps(a, b); }
  static F abs(F a) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), a); }
  static __m128 halves_add(F a) { return _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1)); }
  static float reduce_add(F a) {
    __m128 s = halves_add(a);
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    s = _mm_add_ss(s, _mm_movehdup_ps(s));
    return _mm_cvtss_f32(s);
  }
  static float reduce_max(F a) {
    __m128 s = _mm_max_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1));
    s = _mm_max_ps(s, _mm_movehl_ps(s, s));
    s = _mm_max_ss(s, _mm_movehdup_ps(s));
    return _mm_cvtss_f32(s);
  }
  static F round_even(F a) { return _mm256_round_ps(a, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC); }
  // 2^n, n integer-valued in [-126, 0]: (n + 127) into the exponent field.
  static F pow2(F n) {
    const __m256i e = _mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127));
    return _mm256_castsi256_ps(_mm256_slli_epi32(e, 23));
  }
  static F zero_where_neg_inf(F in, F v) {
    return _mm256_and_ps(_mm256_cmp_ps(in, _mm256_set1_ps(-__builtin_inff()), _CMP_NEQ_OQ), v);
  }
  static void prefetch(const void* p) { _mm_prefetch(static_cast<const char*>(p), _MM_HINT_T0); }

  // bf16: 16 elements per step, the even ones (<< 16) and the odd ones (high halves masked)
  // as two fp32 vectors: two integer ops, no shuffle, then two FMAs.
  static constexpr int kBf16Step = 16;
  struct BW {
    F e, o;
  };
  using BX = BW;
  static BW bf16_w(const uint16_t* p) {
    const __m256i raw = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
    return {_mm256_castsi256_ps(_mm256_slli_epi32(raw, 16)),
            _mm256_castsi256_ps(_mm256_and_si256(raw, _mm256_set1_epi32(int32_t(0xffff0000u))))};
  }
  static BX bf16_x(const uint16_t* p) { return bf16_w(p); }
  static F bf16_dot(F acc, BW w, BX x) { return _mm256_fmadd_ps(w.o, x.o, _mm256_fmadd_ps(w.e, x.e, acc)); }

  // int8: vpmaddubsw of |w| (unsigned) and x carrying w's sign (vpsignb): each pair sum is at
  // most 2 * 127 * 127 < 32767, so nothing saturates and the int32 sums are exact.
  using I = __m256i;
  struct IW {
    __m256i a, s;
  };
  using IX = __m256i;
  static constexpr int kInt8Step = 32, kXOffset = 0;
  static I zero_i() { return _mm256_setzero_si256(); }
  static IW int8_w(const int8_t* p) {
    const __m256i w = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
    return {_mm256_abs_epi8(w), w};
  }
  static IX int8_x(const uint8_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); }
  static I int8_dot(I acc, IW w, IX x) {
    const __m256i pairs = _mm256_maddubs_epi16(w.a, _mm256_sign_epi8(x, w.s));
    return _mm256_add_epi32(acc, _mm256_madd_epi16(pairs, _mm256_set1_epi16(1)));
  }
  static int32_t reduce_i(I a) {
    __m128i s = _mm_add_epi32(_mm256_castsi256_si128(a), _mm256_extracti128_si256(a, 1));
    s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0x4e));
    s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0xb1));
    return _mm_cvtsi128_si32(s);
  }
  static int32_t x_value(uint8_t u) { return int8_t(u); }
  // 8 values: x / s rounded to nearest even (MXCSR), clamped, as signed bytes.
  static void quantize_store(F v, F s, uint8_t* dst) {
    __m256i q = _mm256_cvtps_epi32(_mm256_div_ps(v, s));
    q = _mm256_min_epi32(_mm256_max_epi32(q, _mm256_set1_epi32(-127)), _mm256_set1_epi32(127));
    const __m128i w16 = _mm_packs_epi32(_mm256_castsi256_si128(q), _mm256_extracti128_si256(q, 1));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(dst), _mm_packs_epi16(w16, w16));
  }
};

constexpr KernelTable kAvx2 = {"treemesh-avx2",
                               true,
                               fp32_rows<Avx2>,
                               bf16_rows<Avx2>,
                               int8_rows<Avx2>,
                               Avx2::kXOffset,
                               quantize_inputs<Avx2>,
                               attend_kernel<Avx2>,
                               softmax_bf16_rows<Avx2>};

}  // namespace

const KernelTable& avx2_table() { return kAvx2; }

}  // namespace treemesh::kernels
