// The portable kernels: the shared algorithm over one-lane "vectors". Runs on every CPU, and
// is what TREEMESH_ISA=scalar selects (then callers prefer LibTorch where they have it).
#include "kernel_attend_body.hpp"

namespace treemesh::kernels {
namespace {

struct Scalar {
  using F = float;
  static constexpr int kLanes = 1, kRegs = 16, kMaxGroup = 4, kAttendGroup = 4, kScoreRows = 4;
  static constexpr int kPrefetch = 0;
  static constexpr int row_block(int) { return 4; }
  static F zero() { return 0.f; }
  static F set1(float v) { return v; }
  static F load(const float* p) { return *p; }
  static void store(float* p, F v) { *p = v; }
  static F load_bf16(const uint16_t* p) { return bf16_to_float(*p); }
  static F fma(F a, F b, F c) { return a * b + c; }
  static F add(F a, F b) { return a + b; }
  static F sub(F a, F b) { return a - b; }
  static F mul(F a, F b) { return a * b; }
  static F max(F a, F b) { return a > b ? a : b; }
  static F abs(F a) { return __builtin_fabsf(a); }
  static float reduce_add(F a) { return a; }
  static float reduce_max(F a) { return a; }
  static F round_even(F a) { return __builtin_nearbyintf(a); }
  // 2^n, n integer-valued in [-126, 0]: the exponent field itself.
  static F pow2(F n) {
    const uint32_t bits = uint32_t(int32_t(n) + 127) << 23;
    float f;
    __builtin_memcpy(&f, &bits, 4);
    return f;
  }
  static F zero_where_neg_inf(F in, F v) { return in == -__builtin_inff() ? 0.f : v; }
  static void prefetch(const void*) {}

  // bf16: two elements per step, in index order (the reference's order).
  static constexpr int kBf16Step = 2;
  struct BW {
    float e, o;
  };
  using BX = BW;
  static BW bf16_w(const uint16_t* p) { return {bf16_to_float(p[0]), bf16_to_float(p[1])}; }
  static BX bf16_x(const uint16_t* p) { return bf16_w(p); }
  static F bf16_dot(F acc, BW w, BX x) { return (acc + w.e * x.e) + w.o * x.o; }

  // int8: signed bytes, one per step.
  using I = int32_t;
  using IW = int32_t;
  using IX = int32_t;
  static constexpr int kInt8Step = 1, kXOffset = 0;
  static I zero_i() { return 0; }
  static IW int8_w(const int8_t* p) { return *p; }
  static IX int8_x(const uint8_t* p) { return int8_t(*p); }
  static I int8_dot(I acc, IW w, IX x) { return acc + w * x; }
  static int32_t reduce_i(I a) { return a; }
  static int32_t x_value(uint8_t u) { return int8_t(u); }
  static void quantize_store(F v, F s, uint8_t* dst) {
    float q = __builtin_nearbyintf(v / s);
    q = q < -127.f ? -127.f : q > 127.f ? 127.f : q;
    dst[0] = uint8_t(int(q));
  }
};

constexpr KernelTable kScalar = {"treemesh-scalar",
                                 false,
                                 fp32_rows<Scalar>,
                                 bf16_rows<Scalar>,
                                 int8_rows<Scalar>,
                                 Scalar::kXOffset,
                                 quantize_inputs<Scalar>,
                                 attend_kernel<Scalar>,
                                 softmax_bf16_rows<Scalar>};

}  // namespace

const KernelTable& scalar_table() { return kScalar; }

}  // namespace treemesh::kernels
