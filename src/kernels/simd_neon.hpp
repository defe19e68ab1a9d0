#pragma once
// The AArch64 Advanced SIMD (NEON) vector traits, shared by the kernels_neon*.cpp files.
// 32 q registers: 5 inputs per group, 8-row blocks for up to 2 inputs, as AVX-512.
#include <arm_neon.h>

#include "kernel_attend_body.hpp"

namespace treemesh::kernels {
namespace {

struct Neon {
  using F = float32x4_t;
  static constexpr int kLanes = 4, kRegs = 32, kMaxGroup = 5, kAttendGroup = 6, kScoreRows = 4;
  static constexpr int kPrefetch = 512;
  static constexpr int row_block(int nb) { return nb <= 2 ? 8 : 4; }
  static F zero() { return vdupq_n_f32(0.f); }
  static F set1(float v) { return vdupq_n_f32(v); }
  static F load(const float* p) { return vld1q_f32(p); }
  static void store(float* p, F v) { vst1q_f32(p, v); }
  static F load_bf16(const uint16_t* p) { return vreinterpretq_f32_u32(vshll_n_u16(vld1_u16(p), 16)); }
  static F fma(F a, F b, F c) { return vfmaq_f32(c, a, b); }
  static F add(F a, F b) { return vaddq_f32(a, b); }
  static F sub(F a, F b) { return vsubq_f32(a, b); }
  static F mul(F a, F b) { return vmulq_f32(a, b); }
  static F max(F a, F b) { return vmaxq_f32(a, b); }
  static F abs(F a) { return vabsq_f32(a); }
  static float reduce_add(F a) { return vaddvq_f32(a); }
  static float reduce_max(F a) { return vmaxvq_f32(a); }
  static F round_even(F a) { return vrndnq_f32(a); }
  // 2^n, n integer-valued in [-126, 0]: (n + 127) into the exponent field.
  static F pow2(F n) {
    return vreinterpretq_f32_s32(vshlq_n_s32(vaddq_s32(vcvtq_s32_f32(n), vdupq_n_s32(127)), 23));
  }
  static F zero_where_neg_inf(F in, F v) {
    const uint32x4_t masked = vceqq_f32(in, vdupq_n_f32(-__builtin_inff()));
    return vreinterpretq_f32_u32(vbicq_u32(vreinterpretq_u32_f32(v), masked));
  }
  static void prefetch(const void* p) { __builtin_prefetch(p); }

  // bf16: 8 elements per step as even (<< 16) and odd (high halves masked) fp32 vectors.
  static constexpr int kBf16Step = 8;
  struct BW {
    F e, o;
  };
  using BX = BW;
  static BW bf16_w(const uint16_t* p) {
    const uint32x4_t raw = vreinterpretq_u32_u16(vld1q_u16(p));
    return {vreinterpretq_f32_u32(vshlq_n_u32(raw, 16)),
            vreinterpretq_f32_u32(vandq_u32(raw, vdupq_n_u32(0xffff0000u)))};
  }
  static BX bf16_x(const uint16_t* p) { return bf16_w(p); }
  static F bf16_dot(F acc, BW w, BX x) { return vfmaq_f32(vfmaq_f32(acc, w.e, x.e), w.o, x.o); }

  // int8 without dotprod: 8 widening products (at most 127 * 127 in int16) per vmull, pairs
  // added into int32 lanes by vpadal: exact.
  using I = int32x4_t;
  using IW = int8x16_t;
  using IX = int8x16_t;
  static constexpr int kInt8Step = 16, kXOffset = 0;
  static I zero_i() { return vdupq_n_s32(0); }
  static IW int8_w(const int8_t* p) { return vld1q_s8(p); }
  static IX int8_x(const uint8_t* p) { return vreinterpretq_s8_u8(vld1q_u8(p)); }
  static I int8_dot(I acc, IW w, IX x) {
    acc = vpadalq_s16(acc, vmull_s8(vget_low_s8(w), vget_low_s8(x)));
    return vpadalq_s16(acc, vmull_high_s8(w, x));
  }
  static int32_t reduce_i(I a) { return vaddvq_s32(a); }
  static int32_t x_value(uint8_t u) { return int8_t(u); }
  // 4 values: x / s rounded to nearest even, clamped, as signed bytes.
  static void quantize_store(F v, F s, uint8_t* dst) {
    int32x4_t q = vcvtnq_s32_f32(vdivq_f32(v, s));
    q = vminq_s32(vmaxq_s32(q, vdupq_n_s32(-127)), vdupq_n_s32(127));
    const int16x4_t h = vmovn_s32(q);
    const int8x8_t b = vmovn_s16(vcombine_s16(h, h));
    uint8_t bytes[8];
    vst1_u8(bytes, vreinterpret_u8_s8(b));
    __builtin_memcpy(dst, bytes, 4);
  }
};

}  // namespace

// The dotprod int8 body (kernels_neon_dotprod.cpp, compiled with +dotprod).
void neon_dotprod_int8_rows(void* ctx, int64_t begin, int64_t end);

}  // namespace treemesh::kernels
