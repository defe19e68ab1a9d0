#pragma once
// The GEMV algorithm once, as templates over a vector-traits type V (simd_<isa>.hpp), included
// only by the kernels_<isa>.cpp files: each compiles it with its own ISA flags.
//
// Everything here has internal linkage (an unnamed namespace) and no standard-library template
// is used: an inline function with external linkage compiled with AVX-512 flags in one file
// could be the copy the linker keeps for every file, and run on a CPU without AVX-512.
//
// V provides: F (kLanes fp32 lanes), zero/load/fma/reduce_add; the bf16 pair step (kBf16Step
// elements: bf16_w / bf16_x prepare a weight and an input chunk, bf16_dot accumulates their
// products); the int8 step (kInt8Step bytes: I accumulators, int8_w / int8_x / int8_dot,
// reduce_i, kXOffset); prefetch; kMaxGroup inputs per group and row_block(nb) rows per block
// (sized to the ISA's registers).
#include <cstdint>

#include "kernel_table.hpp"

namespace treemesh::kernels {
namespace {

inline float bf16_to_float(uint16_t v) {
  const uint32_t u = uint32_t(v) << 16;
  float f;
  __builtin_memcpy(&f, &u, 4);
  return f;
}

inline uint16_t float_to_bf16(float f) {
  uint32_t u;
  __builtin_memcpy(&u, &f, 4);
  if ((u & 0x7fffffffu) > 0x7f800000u) return uint16_t((u >> 16) | 0x40);  // NaN stays NaN
  u += 0x7fffu + ((u >> 16) & 1u);                                           // round to nearest even
  return uint16_t(u >> 16);
}

inline int64_t min64(int64_t a, int64_t b) { return a < b ? a : b; }

// The element access of one GEMV dtype: fp32 or bf16 (uint16 bit patterns).
struct Fp32Elems {
  using T = float;
  static float value(float v) { return v; }
  static float result(float s) { return s; }
};
struct Bf16Elems {
  using T = uint16_t;
  static float value(uint16_t v) { return bf16_to_float(v); }
  static uint16_t result(float s) { return float_to_bf16(s); }
};

// One chunk step of a (row, input) sum: fp32 FMA of kLanes, or V's bf16 pair step.
template <class V, class E>
struct Step;
template <class V>
struct Step<V, Fp32Elems> {
  static constexpr int64_t kElems = V::kLanes;
  using W = typename V::F;
  using X = typename V::F;
  static W w(const float* p) { return V::load(p); }
  static X x(const float* p) { return V::load(p); }
  static typename V::F dot(typename V::F acc, W w, X x) { return V::fma(w, x, acc); }
};
template <class V>
struct Step<V, Bf16Elems> {
  static constexpr int64_t kElems = V::kBf16Step;
  using W = typename V::BW;
  using X = typename V::BX;
  static W w(const uint16_t* p) { return V::bf16_w(p); }
  static X x(const uint16_t* p) { return V::bf16_x(p); }
  static typename V::F dot(typename V::F acc, W w, X x) { return V::bf16_dot(acc, w, x); }
};

// The fixed-count loops over rows, inputs and chunks carry `#pragma GCC unroll`: at -O2 GCC
// otherwise keeps the accumulator arrays in memory, and every FMA waits for a store and a load.
// R rows r, r + rs, ..., r + (R-1) rs times NB inputs from b0, one accumulator per (row,
// input), each row prefetched V::kPrefetch bytes ahead (past its end: the next row of its
// stream, r + 1 + k rs). Every (row, input) sum runs the same instructions in the same order
// whatever R, rs, NB and the row split are, so a batch gives each input bit for bit what it
// gets alone. [O(R NB in)]
template <class V, class E, int R, int NB>
inline void gemv_block(const GemvJob& j, int64_t r, int64_t rs, int64_t b0, int64_t vec) {
  using S = Step<V, E>;
  using T = typename E::T;
  const int64_t in = j.in, step = rs * in;
  const T* w0 = static_cast<const T*>(j.W) + r * in;
  const T* x0 = static_cast<const T*>(j.x) + b0 * in;
  typename V::F acc[R][NB];
#pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) acc[k][b] = V::zero();
  for (int64_t i = 0; i < vec; i += S::kElems) {
    typename S::X xv[NB];
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) xv[b] = S::x(x0 + b * in + i);
#pragma GCC unroll 16
    for (int k = 0; k < R; ++k) {
      V::prefetch(reinterpret_cast<const char*>(w0 + k * step + i) + V::kPrefetch);
      const typename S::W wv = S::w(w0 + k * step + i);
#pragma GCC unroll 16
      for (int b = 0; b < NB; ++b) acc[k][b] = S::dot(acc[k][b], wv, xv[b]);
    }
  }
  const T* bias = static_cast<const T*>(j.b);
  T* y = static_cast<T*>(j.y);
#pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      float s = V::reduce_add(acc[k][b]);
      for (int64_t i = vec; i < in; ++i) s += E::value(w0[k * step + i]) * E::value(x0[b * in + i]);
      if (bias) s += E::value(bias[r + k * rs]);
      y[(b0 + b) * j.out + r + k * rs] = E::result(s);
    }
}

// The int8 form over the same rows: exact int32 sums of Wq times the input bytes (V's int8
// step), the input offset times row_sum taken off, then y = bf16(float(sum) * scale[r] *
// sx[b] + b[r]), the same expression as gemv_int8_reference. Each row is prefetched
// V::kPrefetch bytes ahead, as above. [O(R NB in)]
template <class V, int R, int NB>
inline void int8_block(const Int8Job& j, int64_t r, int64_t rs, int64_t b0, int64_t vec) {
  const int64_t in = j.in, step = rs * in;
  const int8_t* w0 = j.W + r * in;
  const uint8_t* x0 = j.xq + b0 * in;
  typename V::I acc[R][NB];
#pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) acc[k][b] = V::zero_i();
  for (int64_t i = 0; i < vec; i += V::kInt8Step) {
    typename V::IX xv[NB];
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) xv[b] = V::int8_x(x0 + b * in + i);
#pragma GCC unroll 16
    for (int k = 0; k < R; ++k) {
      V::prefetch(w0 + k * step + i + V::kPrefetch);
      const typename V::IW wv = V::int8_w(w0 + k * step + i);
#pragma GCC unroll 16
      for (int b = 0; b < NB; ++b) acc[k][b] = V::int8_dot(acc[k][b], wv, xv[b]);
    }
  }
#pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      const int64_t row = r + k * rs;
      int32_t s = V::reduce_i(acc[k][b]);
      for (int64_t i = vec; i < in; ++i) s += int32_t(w0[k * step + i]) * V::x_value(x0[b * in + i]);
      float f = float(s - V::kXOffset * j.row_sum[row]) * j.scale[row];
      f *= j.sx[b0 + b];
      if (j.b) f += bf16_to_float(j.b[row]);
      j.y[(b0 + b) * j.out + row] = float_to_bf16(f);
    }
}

// Which block a job type runs.
template <class V, class E>
struct GemvBlocks {
  using Job = GemvJob;
  template <int R, int NB>
  static void run(const Job& j, int64_t r, int64_t rs, int64_t b0, int64_t vec) {
    gemv_block<V, E, R, NB>(j, r, rs, b0, vec);
  }
};
template <class V>
struct Int8Blocks {
  using Job = Int8Job;
  template <int R, int NB>
  static void run(const Job& j, int64_t r, int64_t rs, int64_t b0, int64_t vec) {
    int8_block<V, R, NB>(j, r, rs, b0, vec);
  }
};

// Rows [r, end) against inputs [b0, b0 + NB). The first A * s rows (A = V::row_block(NB),
// s = (end - r) / A) are A streams of s consecutive rows each, read side by side: block t
// holds rows r + t, r + t + s, ..., so every stream runs on through whole rows in memory
// order, which the hardware prefetchers follow (short rows read in blocks of adjacent rows
// make short streams that restart every block: 65% of the plain read for 2 KB rows on an AVX2
// Zen 3, against 87% for 8 KB rows). The rest: blocks of A / 2 adjacent rows, then single
// rows. [O((end - r) NB in)]
template <class V, class K, int NB>
void rows_group(const typename K::Job& j, int64_t r, int64_t end, int64_t b0, int64_t vec) {
  constexpr int A = V::row_block(NB), H = A / 2 > 1 ? A / 2 : 1;
  const int64_t s = (end - r) / A;
  for (int64_t t = 0; t < s; ++t) K::template run<A, NB>(j, r + t, s, b0, vec);
  r += A * s;
  if constexpr (H < A && H > 1)
    for (; r + H <= end; r += H) K::template run<H, NB>(j, r, 1, b0, vec);
  for (; r < end; ++r) K::template run<1, NB>(j, r, 1, b0, vec);
}

// The one row loop of the GEMV kernels: rows [begin, end) in blocks of `block` rows, each
// block over the inputs in ceil(n / kMaxGroup) groups as even as possible. A block is read
// from memory once and stays in cache for the groups after the first; with one group, the
// whole range is one block (the longest streams, rows_group). [O((end - begin) n in)]
template <class V, class K>
void rows_in_input_groups(const typename K::Job& j, int64_t begin, int64_t end, int64_t block, int64_t vec) {
  constexpr int G = V::kMaxGroup;
  static_assert(G >= 1 && G <= 5);
  const int64_t groups = (j.n + G - 1) / G, size = (j.n + groups - 1) / groups;
  if (groups == 1) block = end - begin;
  for (int64_t r = begin; r < end; r += block) {
    const int64_t e = min64(end, r + block);
    for (int64_t b0 = 0; b0 < j.n; b0 += size) {
      switch (min64(size, j.n - b0)) {
        case 1: rows_group<V, K, 1>(j, r, e, b0, vec); break;
        case 2: if constexpr (G >= 2) rows_group<V, K, 2>(j, r, e, b0, vec); break;
        case 3: if constexpr (G >= 3) rows_group<V, K, 3>(j, r, e, b0, vec); break;
        case 4: if constexpr (G >= 4) rows_group<V, K, 4>(j, r, e, b0, vec); break;
        default: if constexpr (G >= 5) rows_group<V, K, 5>(j, r, e, b0, vec); break;
      }
    }
  }
}

// The RowBody entry points. [O((end - begin) n in)]
template <class V>
void fp32_rows(void* ctx, int64_t begin, int64_t end) {
  const auto& j = *static_cast<const GemvJob*>(ctx);
  rows_in_input_groups<V, GemvBlocks<V, Fp32Elems>>(j, begin, end, 32, j.in / V::kLanes * V::kLanes);
}
template <class V>
void bf16_rows(void* ctx, int64_t begin, int64_t end) {
  const auto& j = *static_cast<const GemvJob*>(ctx);
  rows_in_input_groups<V, GemvBlocks<V, Bf16Elems>>(j, begin, end, 64, j.in / V::kBf16Step * V::kBf16Step);
}
template <class V>
void int8_rows(void* ctx, int64_t begin, int64_t end) {
  const auto& j = *static_cast<const Int8Job*>(ctx);
  rows_in_input_groups<V, Int8Blocks<V>>(j, begin, end, 64, j.in / V::kInt8Step * V::kInt8Step);
}

// Each input's scale (max |x| / 127, 1 for zeros) and x / scale rounded to nearest even,
// clamped to -127..127, plus V::kXOffset, as bytes: V::quantize_store divides (IEEE) and
// rounds (nearest even) as the scalar tail does, so every ISA writes the same bytes. [O(n in)]
template <class V>
void quantize_inputs(const uint16_t* x, int64_t n, int64_t in, uint8_t* xq, float* sx) {
  const int64_t vec = in / V::kLanes * V::kLanes;
  for (int64_t b = 0; b < n; ++b) {
    const uint16_t* xb = x + b * in;
    typename V::F mv = V::zero();
    for (int64_t i = 0; i < vec; i += V::kLanes) mv = V::max(mv, V::abs(V::load_bf16(xb + i)));
    float amax = V::reduce_max(mv);
    for (int64_t i = vec; i < in; ++i) {
      const float a = __builtin_fabsf(bf16_to_float(xb[i]));
      amax = a > amax ? a : amax;
    }
    const float s = amax > 0 ? amax / 127.f : 1.f;
    sx[b] = s;
    const typename V::F sv = V::set1(s);
    for (int64_t i = 0; i < vec; i += V::kLanes) V::quantize_store(V::load_bf16(xb + i), sv, xq + b * in + i);
    for (int64_t i = vec; i < in; ++i) {
      float q = __builtin_nearbyintf(bf16_to_float(xb[i]) / s);
      q = q < -127.f ? -127.f : q > 127.f ? 127.f : q;
      xq[b * in + i] = uint8_t(int(q) + V::kXOffset);
    }
  }
}

}  // namespace
}  // namespace treemesh::kernels
