// AVX-512 GEMV kernels for batch-1 decoding.
#include "treemesh/model/gemv.hpp"

#include <immintrin.h>

// GCC 12 warns about the undefined upper half inside _mm512_reduce_add_ps itself
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <vector>
#ifdef _OPENMP
#include <omp.h>
#endif

namespace treemesh {

namespace {

using RowBody = void (*)(void*, int64_t, int64_t);

inline float bf16_to_float(uint16_t v) {
  uint32_t u = uint32_t(v) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

inline uint16_t float_to_bf16(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  if ((u & 0x7fffffffu) > 0x7f800000u) return uint16_t((u >> 16) | 0x40);  // NaN stays NaN
  u += 0x7fffu + ((u >> 16) & 1u);  // round to nearest even
  return uint16_t(u >> 16);
}

struct Bf16Job {
  const uint16_t *W, *x, *b;
  uint16_t* y;
  int64_t in, n, out;  // x [n, in], y [n, out]
};

// The fixed-count loops over rows, inputs and vector chunks carry `#pragma GCC unroll`: at
// -O2 GCC otherwise keeps the accumulator arrays in memory, and every dpbf16ps / FMA waits
// for a store and a load (measured: 2.6x slower for 4 inputs, 1.6x for one).
// R rows from r times NB inputs from b0: R x NB accumulators over the NB inputs, each row
// stream prefetched 512 bytes ahead (8 rows with that distance measured best here: about
// 20% over 4 rows without). Every (row, input) sum runs the same instructions in the same
// order whatever R, NB and the row split are, so a batch gives each input bit for bit
// what it would get alone.
template <int R, int NB>
__attribute__((target("avx512f,avx512bf16"))) inline void bf16_block(const Bf16Job& j, int64_t r, int64_t b0,
                                                                     int64_t vec) {
  const int64_t in = j.in;
  const uint16_t* w0 = j.W + r * in;
  const uint16_t* x0 = j.x + b0 * in;
  __m512 acc[R][NB];
  #pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) acc[k][b] = _mm512_setzero_ps();
  for (int64_t i = 0; i < vec; i += 32) {
    __m512bh xv[NB];
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) xv[b] = (__m512bh)_mm512_loadu_si512(x0 + b * in + i);
    #pragma GCC unroll 16
    for (int k = 0; k < R; ++k) {
      _mm_prefetch(reinterpret_cast<const char*>(w0 + k * in + i + 256), _MM_HINT_T0);
      const __m512bh wv = (__m512bh)_mm512_loadu_si512(w0 + k * in + i);
      #pragma GCC unroll 16
      for (int b = 0; b < NB; ++b) acc[k][b] = _mm512_dpbf16_ps(acc[k][b], wv, xv[b]);
    }
  }
  #pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      float s = _mm512_reduce_add_ps(acc[k][b]);
      for (int64_t i = vec; i < in; ++i) s += bf16_to_float(w0[k * in + i]) * bf16_to_float(x0[b * in + i]);
      if (j.b) s += bf16_to_float(j.b[r + k]);
      j.y[(b0 + b) * j.out + r + k] = float_to_bf16(s);
    }
}

// Rows [r, end) against inputs [b0, b0 + NB): blocks of R rows, then single rows.
template <int R, int NB>
__attribute__((target("avx512f,avx512bf16"))) int64_t bf16_row_blocks(const Bf16Job& j, int64_t r, int64_t end,
                                                                      int64_t b0, int64_t vec) {
  for (; r + R <= end; r += R) bf16_block<R, NB>(j, r, b0, vec);
  return r;
}

template <int NB>
__attribute__((target("avx512f,avx512bf16"))) void bf16_rows_group(const Bf16Job& j, int64_t begin, int64_t end,
                                                                   int64_t b0, int64_t vec) {
  int64_t r = begin;
  if constexpr (NB <= 2) r = bf16_row_blocks<8, NB>(j, r, end, b0, vec);
  r = bf16_row_blocks<4, NB>(j, r, end, b0, vec);
  bf16_row_blocks<1, NB>(j, r, end, b0, vec);
}

// The one row loop of the three GEMV kernels: rows [begin, end) in blocks of `block` rows,
// each block over the inputs in groups, G<NB>::run(j, r, e, b0, vec) per (block, group). A
// block is read from memory once and stays in cache for the groups after the first. The
// inputs are split into ceil(n / 5) groups as even as possible: 5 inputs' accumulators for 4
// weight rows still fit the 32 registers. Every (row, input) sum runs the same instructions
// whatever group it is in, so a batch gives each input what it gets alone.
template <template <int> class G, class Job>
void rows_in_input_groups(const Job& j, int64_t begin, int64_t end, int64_t block, int64_t vec) {
  const int64_t groups = (j.n + 4) / 5, size = (j.n + groups - 1) / groups;
  for (int64_t r = begin; r < end; r += block) {
    const int64_t e = std::min(end, r + block);
    for (int64_t b0 = 0; b0 < j.n; b0 += size) {
      switch (std::min(size, j.n - b0)) {
        case 1: G<1>::run(j, r, e, b0, vec); break;
        case 2: G<2>::run(j, r, e, b0, vec); break;
        case 3: G<3>::run(j, r, e, b0, vec); break;
        case 4: G<4>::run(j, r, e, b0, vec); break;
        default: G<5>::run(j, r, e, b0, vec); break;
      }
    }
  }
}

template <int NB>
struct Bf16Group {
  static void run(const Bf16Job& j, int64_t r, int64_t e, int64_t b0, int64_t vec) { bf16_rows_group<NB>(j, r, e, b0, vec); }
};

void bf16_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<Bf16Job*>(ctx);
  rows_in_input_groups<Bf16Group>(j, begin, end, 64, j.in / 32 * 32);
}

struct F32Job {
  const float *W, *x, *b;
  float* y;
  int64_t in, n, out;  // x [n, in], y [n, out]
};

// The fp32 counterpart of bf16_block: one FMA accumulator per (row, input).
template <int R, int NB>
__attribute__((target("avx512f"))) inline void fp32_block(const F32Job& j, int64_t r, int64_t b0, int64_t vec) {
  const int64_t in = j.in;
  const float* w0 = j.W + r * in;
  const float* x0 = j.x + b0 * in;
  __m512 acc[R][NB];
  #pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) acc[k][b] = _mm512_setzero_ps();
  for (int64_t i = 0; i < vec; i += 16) {
    __m512 xv[NB];
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) xv[b] = _mm512_loadu_ps(x0 + b * in + i);
    #pragma GCC unroll 16
    for (int k = 0; k < R; ++k) {
      const __m512 wv = _mm512_loadu_ps(w0 + k * in + i);
      #pragma GCC unroll 16
      for (int b = 0; b < NB; ++b) acc[k][b] = _mm512_fmadd_ps(wv, xv[b], acc[k][b]);
    }
  }
  #pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      float s = _mm512_reduce_add_ps(acc[k][b]);
      for (int64_t i = vec; i < in; ++i) s += w0[k * in + i] * x0[b * in + i];
      j.y[(b0 + b) * j.out + r + k] = s + (j.b ? j.b[r + k] : 0.f);
    }
}

template <int NB>
__attribute__((target("avx512f"))) void fp32_rows_group(const F32Job& j, int64_t begin, int64_t end, int64_t b0,
                                                        int64_t vec) {
  int64_t r = begin;
  for (; r + 4 <= end; r += 4) fp32_block<4, NB>(j, r, b0, vec);
  for (; r < end; ++r) fp32_block<1, NB>(j, r, b0, vec);
}

template <int NB>
struct Fp32Group {
  static void run(const F32Job& j, int64_t r, int64_t e, int64_t b0, int64_t vec) { fp32_rows_group<NB>(j, r, e, b0, vec); }
};

void fp32_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<F32Job*>(ctx);
  rows_in_input_groups<Fp32Group>(j, begin, end, 32, j.in / 16 * 16);
}

// K/V row element loads as fp32: either fp32 itself, or bf16 widened exactly (<< 16).
struct F32Rows {
  using T = float;
  static constexpr int64_t kLanes = 16;
  __attribute__((target("avx512f"))) static __m512 load(const float* p) { return _mm512_loadu_ps(p); }
  static float scalar(float v) { return v; }
};
struct Bf16Rows {
  using T = uint16_t;
  static constexpr int64_t kLanes = 16;
  __attribute__((target("avx512f"))) static __m512 load(const uint16_t* p) {
    __m256i h = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
    return _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_cvtepu16_epi32(h), 16));
  }
  static float scalar(uint16_t v) { return bf16_to_float(v); }
};

// e^x for x <= 0 (softmax after subtracting the maximum), 16 lanes: 2^(x log2 e) split into
// an integer power (scalef) and 2^f, |f| <= 1/2, by its Taylor series to degree 7 (relative
// error below 1e-8, under fp32 rounding). Below -87 the result flushes towards 0.
__attribute__((target("avx512f"))) inline __m512 exp_nonpositive(__m512 x) {
  x = _mm512_max_ps(x, _mm512_set1_ps(-87.0f));
  const __m512 t = _mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f));
  const __m512 n = _mm512_roundscale_ps(t, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m512 f = _mm512_mul_ps(_mm512_sub_ps(t, n), _mm512_set1_ps(0.693147180559945309f));  // f ln 2
  __m512 r = _mm512_set1_ps(1.0f / 5040);
  r = _mm512_fmadd_ps(r, f, _mm512_set1_ps(1.0f / 720));
  r = _mm512_fmadd_ps(r, f, _mm512_set1_ps(1.0f / 120));
  r = _mm512_fmadd_ps(r, f, _mm512_set1_ps(1.0f / 24));
  r = _mm512_fmadd_ps(r, f, _mm512_set1_ps(1.0f / 6));
  r = _mm512_fmadd_ps(r, f, _mm512_set1_ps(0.5f));
  r = _mm512_fmadd_ps(r, f, _mm512_set1_ps(1.0f));
  r = _mm512_fmadd_ps(r, f, _mm512_set1_ps(1.0f));
  return _mm512_scalef_ps(r, n);
}

template <class R>
struct AttendJob {
  const typename R::T *K, *V;  // [heads, slots, width]
  int64_t slots, prefix, tail_stride;
  const int64_t* rows;  // [n] the queries' sequences
  const int64_t* lens;  // [n] the queries' slot counts
  int64_t n;
  const float* q;  // [n, heads * width]
  float *out, *scratch;  // out [n, heads * width], scratch [n, heads, len_stride]
  int64_t heads, len_stride, width;
  float scale;
  // Slot t of query b: the shared prefix below `prefix`, else its own tail.
  int64_t slot(int64_t b, int64_t t) const { return t < prefix ? t : t + rows[b] * tail_stride; }
};

// Scores of T key rows [t, t + T) (slots from t0) against NB queries: p_b[t] = (K_t . q_b)
// * scale, one accumulator per (row, query), the same instructions for every row and
// query whatever T and NB are. [O(T NB width)]
template <class R, int T, int NB>
__attribute__((target("avx512f"))) inline void score_rows(const AttendJob<R>& j, const typename R::T* K,
                                                          const float* const* q, float* const* p, int64_t t) {
  const int64_t W = j.width, vec = W / R::kLanes * R::kLanes;
  __m512 acc[T][NB];
  #pragma GCC unroll 16
  for (int r = 0; r < T; ++r)
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) acc[r][b] = _mm512_setzero_ps();
  for (int64_t i = 0; i < vec; i += R::kLanes) {
    __m512 qv[NB];
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) qv[b] = _mm512_loadu_ps(q[b] + i);
    #pragma GCC unroll 16
    for (int r = 0; r < T; ++r) {
      const __m512 kv = R::load(K + r * W + i);
      #pragma GCC unroll 16
      for (int b = 0; b < NB; ++b) acc[r][b] = _mm512_fmadd_ps(kv, qv[b], acc[r][b]);
    }
  }
  #pragma GCC unroll 16
  for (int r = 0; r < T; ++r)
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      float s = _mm512_reduce_add_ps(acc[r][b]);
      for (int64_t i = vec; i < W; ++i) s += R::scalar(K[r * W + i]) * q[b][i];
      p[b][t + r] = s * j.scale;
    }
}

// Scores of slots [t0, t1) of the row block starting at K (row t0) for NB queries.
template <class R, int NB>
__attribute__((target("avx512f"))) void score_range(const AttendJob<R>& j, const typename R::T* K,
                                                    const float* const* q, float* const* p, int64_t t0, int64_t t1) {
  int64_t t = t0;
  for (; t + 4 <= t1; t += 4) score_rows<R, 4, NB>(j, K + (t - t0) * j.width, q, p, t);
  for (; t < t1; ++t) score_rows<R, 1, NB>(j, K + (t - t0) * j.width, q, p, t);
}

// p <- exp(p - max) / nothing; returns 1 / sum. The same order for every query. [O(len)]
__attribute__((target("avx512f"))) inline float softmax_in_place(float* p, int64_t len) {
  float m = -INFINITY;
  for (int64_t t = 0; t < len; ++t) m = std::max(m, p[t]);
  const __m512 mv = _mm512_set1_ps(m);
  __m512 sum = _mm512_setzero_ps();
  int64_t t = 0;
  for (; t + 16 <= len; t += 16) {
    const __m512 e = exp_nonpositive(_mm512_sub_ps(_mm512_loadu_ps(p + t), mv));
    _mm512_storeu_ps(p + t, e);
    sum = _mm512_add_ps(sum, e);
  }
  double total = _mm512_reduce_add_ps(sum);
  for (; t < len; ++t) total += (p[t] = std::exp(p[t] - m));
  return float(1.0 / total);
}

// acc_b += sum over slots [t0, t1) of (p_b[t] * inv_b) V_t, NV registers per query.
template <class R, int NV, int NB>
__attribute__((target("avx512f"))) inline void weigh_range(const typename R::T* V, int64_t W, float* const* p,
                                                           const float* inv, __m512 (*acc)[NV], int64_t t0,
                                                           int64_t t1) {
  for (int64_t t = t0; t < t1; ++t) {
    const typename R::T* v = V + (t - t0) * W;
    __m512 vv[NV];
    #pragma GCC unroll 16
    for (int c = 0; c < NV; ++c) vv[c] = R::load(v + 16 * c);
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      const __m512 wv = _mm512_set1_ps(p[b][t] * inv[b]);
      #pragma GCC unroll 16
      for (int c = 0; c < NV; ++c) acc[b][c] = _mm512_fmadd_ps(wv, vv[c], acc[b][c]);
    }
  }
}

// NB queries of one head: the shared prefix rows are read once for all of them, each tail
// by its own query. [O(NB len width)]
template <class R, int NV, int NB>
__attribute__((target("avx512f"))) void attend_group(const AttendJob<R>& j, int64_t h, int64_t b0) {
  const int64_t W = j.width;
  const typename R::T* K = j.K + h * j.slots * W;
  const typename R::T* V = j.V + h * j.slots * W;
  const float* q[NB];
  float* p[NB];
  float inv[NB];
  int64_t len[NB], P = j.prefix;
  #pragma GCC unroll 16
  for (int b = 0; b < NB; ++b) {
    q[b] = j.q + ((b0 + b) * j.heads + h) * W;
    p[b] = j.scratch + ((b0 + b) * j.heads + h) * j.len_stride;
    len[b] = j.lens[b0 + b];
    P = std::min(P, len[b]);
  }
  score_range<R, NB>(j, K, q, p, 0, P);
  #pragma GCC unroll 16
  for (int b = 0; b < NB; ++b) {
    const int64_t s = j.slot(b0 + b, P);
    score_range<R, 1>(j, K + s * W, &q[b], &p[b], P, len[b]);
    inv[b] = softmax_in_place(p[b], len[b]);
  }
  if constexpr (NV > 0) {  // each query's head output stays in NV registers over the whole sum
    __m512 acc[NB][NV];
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b)
      #pragma GCC unroll 16
      for (int c = 0; c < NV; ++c) acc[b][c] = _mm512_setzero_ps();
    weigh_range<R, NV, NB>(V, W, p, inv, acc, 0, P);
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      weigh_range<R, NV, 1>(V + j.slot(b0 + b, P) * W, W, &p[b], &inv[b], &acc[b], P, len[b]);
      float* o = j.out + ((b0 + b) * j.heads + h) * W;
      #pragma GCC unroll 16
      for (int c = 0; c < NV; ++c) _mm512_storeu_ps(o + 16 * c, acc[b][c]);
    }
  } else {
    const int64_t vec = W / R::kLanes * R::kLanes;
    #pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      float* o = j.out + ((b0 + b) * j.heads + h) * W;
      for (int64_t d = 0; d < W; ++d) o[d] = 0.f;
      for (int64_t t = 0; t < len[b]; ++t) {
        const float w = p[b][t] * inv[b];
        const __m512 wv = _mm512_set1_ps(w);
        const typename R::T* v = V + j.slot(b0 + b, t) * W;
        int64_t d = 0;
        for (; d < vec; d += R::kLanes)
          _mm512_storeu_ps(o + d, _mm512_fmadd_ps(wv, R::load(v + d), _mm512_loadu_ps(o + d)));
        for (; d < W; ++d) o[d] += w * R::scalar(v[d]);
      }
    }
  }
}

// One head per call of the body, its queries in groups of up to 6 (each group reads the
// shared prefix once; 6 queries' accumulators still fit the 32 registers). [O(n len width)]
template <class R, int NV>
__attribute__((target("avx512f"))) void attend_heads(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<AttendJob<R>*>(ctx);
  constexpr int64_t kGroup = 6;
  for (int64_t h = begin; h < end; ++h)
    for (int64_t b0 = 0; b0 < j.n; b0 += kGroup) {
      switch (std::min<int64_t>(kGroup, j.n - b0)) {
        case 1: attend_group<R, NV, 1>(j, h, b0); break;
        case 2: attend_group<R, NV, 2>(j, h, b0); break;
        case 3: attend_group<R, NV, 3>(j, h, b0); break;
        case 4: attend_group<R, NV, 4>(j, h, b0); break;
        case 5: attend_group<R, NV, 5>(j, h, b0); break;
        default: attend_group<R, NV, 6>(j, h, b0); break;
      }
    }
}

struct SoftmaxJob {
  const uint16_t* in;
  uint16_t* out;
  int64_t len;
};

// Rows [begin, end): max, e^(x - max) (16 lanes at a time, the scalar exp for the tail), sum,
// then each value times 1 / sum rounded to bf16. Two passes over a row that stays in L1/L2.
__attribute__((target("avx512f"))) void softmax_bf16_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<SoftmaxJob*>(ctx);
  const int64_t len = j.len, vec = len / 16 * 16;
  std::vector<float> e(static_cast<size_t>(len));
  for (int64_t r = begin; r < end; ++r) {
    const uint16_t* x = j.in + r * len;
    uint16_t* y = j.out + r * len;
    __m512 mv = _mm512_set1_ps(-INFINITY);
    for (int64_t t = 0; t < vec; t += 16) mv = _mm512_max_ps(mv, Bf16Rows::load(x + t));
    float m = _mm512_reduce_max_ps(mv);
    for (int64_t t = vec; t < len; ++t) m = std::max(m, bf16_to_float(x[t]));
    if (m == -INFINITY) m = 0;  // a fully masked row: zeros, no NaN
    mv = _mm512_set1_ps(m);
    __m512 sum = _mm512_setzero_ps();
    const __m512 minus_inf = _mm512_set1_ps(-INFINITY);
    for (int64_t t = 0; t < vec; t += 16) {
      const __m512 in = Bf16Rows::load(x + t);  // masked (-inf) entries weigh exactly 0
      const __m512 v = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(in, minus_inf, _CMP_NEQ_OQ),
                                           exp_nonpositive(_mm512_sub_ps(in, mv)));
      _mm512_storeu_ps(e.data() + t, v);
      sum = _mm512_add_ps(sum, v);
    }
    double total = _mm512_reduce_add_ps(sum);
    for (int64_t t = vec; t < len; ++t) total += (e[t] = std::exp(bf16_to_float(x[t]) - m));
    const float inv = total > 0 ? float(1.0 / total) : 0.f;
    for (int64_t t = 0; t < len; ++t) y[t] = float_to_bf16(e[t] * inv);
  }
}

struct Int8Job {
  const int8_t* W;
  const float* scale;
  const int32_t* row_sum;
  const uint8_t* xu;  // [n, in]: each input quantized, plus 128
  const float* sx;    // [n]: each input's scale
  const uint16_t* b;
  uint16_t* y;
  int64_t in, n, out;
};

// The end of one (row, input) sum, shared with the reference: the exact integer dot product
// of Wq and xq (acc counts xq + 128, so 128 * row_sum comes off), times the row's scale,
// times the input's, plus the bias, rounded once to bf16.
inline uint16_t int8_finish(int32_t acc, int32_t row_sum, float scale, float sx, const uint16_t* b, int64_t r) {
  float s = float(acc - 128 * row_sum) * scale;
  s *= sx;
  if (b) s += bf16_to_float(b[r]);
  return float_to_bf16(s);
}

// R weight rows times NB inputs with vpdpbusd: 64 unsigned input bytes times 64 signed
// weights into 16 int32 lanes per instruction; each weight row is read once for all NB.
template <int R, int NB>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline void int8_block(const Int8Job& j, int64_t r, int64_t b0,
                                                                               int64_t vec) {
  const int64_t in = j.in;
  const int8_t* w0 = j.W + r * in;
  const uint8_t* x0 = j.xu + b0 * in;
  __m512i acc[R][NB];
#pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) acc[k][b] = _mm512_setzero_si512();
  for (int64_t i = 0; i < vec; i += 64) {
    __m512i xv[NB];
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) xv[b] = _mm512_loadu_si512(x0 + b * in + i);
#pragma GCC unroll 16
    for (int k = 0; k < R; ++k) {
      _mm_prefetch(reinterpret_cast<const char*>(w0 + (k + R) * in + i), _MM_HINT_T0);  // the next block
      const __m512i wv = _mm512_loadu_si512(w0 + k * in + i);
#pragma GCC unroll 16
      for (int b = 0; b < NB; ++b) acc[k][b] = _mm512_dpbusd_epi32(acc[k][b], xv[b], wv);
    }
  }
#pragma GCC unroll 16
  for (int k = 0; k < R; ++k)
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      int32_t s = _mm512_reduce_add_epi32(acc[k][b]);
      for (int64_t i = vec; i < in; ++i) s += int32_t(w0[k * in + i]) * int32_t(x0[b * in + i]);
      j.y[(b0 + b) * j.out + r + k] = int8_finish(s, j.row_sum[r + k], j.scale[r + k], j.sx[b0 + b], j.b, r + k);
    }
}

template <int NB>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) void int8_rows_group(const Int8Job& j, int64_t begin,
                                                                             int64_t end, int64_t b0, int64_t vec) {
  int64_t r = begin;
  if constexpr (NB <= 2)  // 8 rows at once: more memory streams in flight for short int8 rows
    for (; r + 8 <= end; r += 8) int8_block<8, NB>(j, r, b0, vec);
  for (; r + 4 <= end; r += 4) int8_block<4, NB>(j, r, b0, vec);
  for (; r < end; ++r) int8_block<1, NB>(j, r, b0, vec);
}

template <int NB>
struct Int8Group {
  static void run(const Int8Job& j, int64_t r, int64_t e, int64_t b0, int64_t vec) { int8_rows_group<NB>(j, r, e, b0, vec); }
};

void int8_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<Int8Job*>(ctx);
  rows_in_input_groups<Int8Group>(j, begin, end, 64, j.in / 64 * 64);
}

struct Int8PartsJob {
  const GemvInt8Part* parts;
  int count;
  const uint8_t* xu;
  const float* sx;
  int64_t in, n;
};

// Several matrices' rows numbered one after another (one parallel region covers them all):
// run(part, b, e) for the share of [begin, end) in each part, as rows local to it. [O(count)]
template <class Part, class Run>
void for_part_ranges(const Part* parts, int count, int64_t begin, int64_t end, Run run) {
  int64_t offset = 0;
  for (int i = 0; i < count && offset < end; offset += parts[i].out, ++i) {
    const int64_t b = std::max(begin, offset), e = std::min(end, offset + parts[i].out);
    if (b < e) run(parts[i], b - offset, e - offset);
  }
}

void int8_parts_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<Int8PartsJob*>(ctx);
  for_part_ranges(j.parts, j.count, begin, end, [&](const GemvInt8Part& p, int64_t b, int64_t e) {
    Int8Job g{p.W, p.scale, p.row_sum, j.xu, j.sx, static_cast<const uint16_t*>(p.b), static_cast<uint16_t*>(p.y),
              j.in, j.n, p.out};
    int8_rows(&g, b, e);
  });
}

// Each input row's scale (max |x| / 127, 1 for zeros) and x / scale rounded to nearest even,
// plus 128, as bytes: the vector and scalar forms give the same bytes (IEEE division, the
// same rounding). [O(n in)]
__attribute__((target("avx512f,avx512bw"))) void quantize_inputs_avx512(const uint16_t* x, int64_t n, int64_t in,
                                                                       uint8_t* xu, float* sx) {
  const int64_t vec = in / 16 * 16;
  for (int64_t b = 0; b < n; ++b) {
    const uint16_t* xb = x + b * in;
    __m512 mv = _mm512_setzero_ps();
    for (int64_t i = 0; i < vec; i += 16) mv = _mm512_max_ps(mv, _mm512_abs_ps(Bf16Rows::load(xb + i)));
    float amax = _mm512_reduce_max_ps(mv);
    for (int64_t i = vec; i < in; ++i) amax = std::max(amax, std::abs(bf16_to_float(xb[i])));
    const float s = amax > 0 ? amax / 127.f : 1.f;
    sx[b] = s;
    const __m512 sv = _mm512_set1_ps(s);
    const __m512i lo = _mm512_set1_epi32(-127), hi = _mm512_set1_epi32(127), off = _mm512_set1_epi32(128);
    for (int64_t i = 0; i < vec; i += 16) {
      __m512i q = _mm512_cvtps_epi32(_mm512_div_ps(Bf16Rows::load(xb + i), sv));  // MXCSR: nearest even
      q = _mm512_add_epi32(_mm512_min_epi32(_mm512_max_epi32(q, lo), hi), off);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(xu + b * in + i), _mm512_cvtepi32_epi8(q));
    }
    for (int64_t i = vec; i < in; ++i)
      xu[b * in + i] = uint8_t(int(std::clamp(std::nearbyint(bf16_to_float(xb[i]) / s), -127.f, 127.f)) + 128);
  }
}

void quantize_inputs_scalar(const uint16_t* x, int64_t n, int64_t in, uint8_t* xu, float* sx) {
  for (int64_t b = 0; b < n; ++b) {
    float amax = 0;
    for (int64_t i = 0; i < in; ++i) amax = std::max(amax, std::abs(bf16_to_float(x[b * in + i])));
    const float s = amax > 0 ? amax / 127.f : 1.f;
    sx[b] = s;
    for (int64_t i = 0; i < in; ++i)
      xu[b * in + i] = uint8_t(int(std::clamp(std::nearbyint(bf16_to_float(x[b * in + i]) / s), -127.f, 127.f)) + 128);
  }
}

// Rows of several matrices with the same input, numbered one after another: a body call on
// [begin, end) runs each part's row kernel on its share, so one parallel region covers all.
struct PartsJob {
  const GemvPart* parts;
  int count;
  const void* x;
  int64_t in, n;
  bool bf16;
};

void parts_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<PartsJob*>(ctx);
  for_part_ranges(j.parts, j.count, begin, end, [&](const GemvPart& p, int64_t b, int64_t e) {
    if (j.bf16) {
      Bf16Job g{static_cast<const uint16_t*>(p.W), static_cast<const uint16_t*>(j.x),
                static_cast<const uint16_t*>(p.b), static_cast<uint16_t*>(p.y), j.in, j.n, p.out};
      bf16_rows(&g, b, e);
    } else {
      F32Job g{static_cast<const float*>(p.W), static_cast<const float*>(j.x), static_cast<const float*>(p.b),
               static_cast<float*>(p.y), j.in, j.n, p.out};
      fp32_rows(&g, b, e);
    }
  });
}

template <class R>
RowBody attend_kernel(int64_t width) {
  switch (width) {
    case 32: return attend_heads<R, 2>;
    case 64: return attend_heads<R, 4>;
    case 96: return attend_heads<R, 6>;
    case 128: return attend_heads<R, 8>;
    default: return attend_heads<R, 0>;
  }
}

}  // namespace

void attend_cached(const AttendCache& c, const int64_t* rows, const int64_t* lens, int64_t n, const float* q,
                   float* out, float* scratch, int64_t heads, int64_t len_stride, int64_t width, float scale,
                   RowSplitter split) {
  if (c.bf16) {
    AttendJob<Bf16Rows> j{static_cast<const uint16_t*>(c.K), static_cast<const uint16_t*>(c.V), c.slots, c.prefix,
                          c.tail_stride, rows, lens, n, q, out, scratch, heads, len_stride, width, scale};
    split(heads, &j, attend_kernel<Bf16Rows>(width));
  } else {
    AttendJob<F32Rows> j{static_cast<const float*>(c.K), static_cast<const float*>(c.V), c.slots, c.prefix,
                         c.tail_stride, rows, lens, n, q, out, scratch, heads, len_stride, width, scale};
    split(heads, &j, attend_kernel<F32Rows>(width));
  }
}

void softmax_rows_bf16(const uint16_t* in, uint16_t* out, int64_t rows, int64_t len, RowSplitter split) {
  SoftmaxJob j{in, out, len};
  if (gemv_available_fp32()) return split(rows, &j, softmax_bf16_rows);
  for (int64_t r = 0; r < rows; ++r) {  // the same arithmetic, one value at a time
    const uint16_t* x = in + r * len;
    float m = -INFINITY;
    for (int64_t t = 0; t < len; ++t) m = std::max(m, bf16_to_float(x[t]));
    if (m == -INFINITY) m = 0;
    double total = 0;
    std::vector<float> e(static_cast<size_t>(len));
    for (int64_t t = 0; t < len; ++t) total += (e[t] = std::exp(bf16_to_float(x[t]) - m));
    const float inv = total > 0 ? float(1.0 / total) : 0.f;
    for (int64_t t = 0; t < len; ++t) out[r * len + t] = float_to_bf16(e[t] * inv);
  }
}

void attend_one_fp32(const float* K, const float* V, const float* q, float* out, float* scratch, int64_t heads,
                     int64_t capacity, int64_t len, int64_t width, float scale, RowSplitter split) {
  const int64_t row = 0;
  attend_cached({K, V, false, capacity, 0, 0}, &row, &len, 1, q, out, scratch, heads, len, width, scale, split);
}

void attend_one_bf16(const uint16_t* K, const uint16_t* V, const float* q, float* out, float* scratch,
                     int64_t heads, int64_t capacity, int64_t len, int64_t width, float scale, RowSplitter split) {
  const int64_t row = 0;
  attend_cached({K, V, true, capacity, 0, 0}, &row, &len, 1, q, out, scratch, heads, len, width, scale, split);
}

void gemv_parts_reference(const GemvPart* parts, int count, const void* x, int64_t in, bool bf16, int64_t n) {
  for (int p = 0; p < count; ++p) {
    const GemvPart& g = parts[p];
    for (int64_t b = 0; b < n; ++b)
      for (int64_t r = 0; r < g.out; ++r) {
        float s = 0.f;
        if (bf16) {
          const auto* W = static_cast<const uint16_t*>(g.W) + r * in;
          const auto* xb = static_cast<const uint16_t*>(x) + b * in;
          for (int64_t i = 0; i < in; ++i) s += bf16_to_float(W[i]) * bf16_to_float(xb[i]);
          if (g.b) s += bf16_to_float(static_cast<const uint16_t*>(g.b)[r]);
          static_cast<uint16_t*>(g.y)[b * g.out + r] = float_to_bf16(s);
        } else {
          const auto* W = static_cast<const float*>(g.W) + r * in;
          const auto* xf = static_cast<const float*>(x) + b * in;
          for (int64_t i = 0; i < in; ++i) s += W[i] * xf[i];
          if (g.b) s += static_cast<const float*>(g.b)[r];
          static_cast<float*>(g.y)[b * g.out + r] = s;
        }
      }
  }
}

void gemv_parts(const GemvPart* parts, int count, const void* x, int64_t in, bool bf16, RowSplitter split,
                int64_t n) {
  if (!(bf16 ? gemv_available_bf16() : gemv_available_fp32()))
    return gemv_parts_reference(parts, count, x, in, bf16, n);
  int64_t rows = 0;
  for (int i = 0; i < count; ++i) rows += parts[i].out;
  PartsJob j{parts, count, x, in, n, bf16};
  split(rows, &j, parts_rows);
}

void gemv_int8_reference(const GemvInt8Part* parts, int count, const uint16_t* x, int64_t in, int64_t n) {
  std::vector<uint8_t> xu(static_cast<size_t>(n * in));
  std::vector<float> sx(static_cast<size_t>(n));
  quantize_inputs_scalar(x, n, in, xu.data(), sx.data());
  for (int p = 0; p < count; ++p) {
    const GemvInt8Part& g = parts[p];
    for (int64_t b = 0; b < n; ++b)
      for (int64_t r = 0; r < g.out; ++r) {
        int32_t s = 0;
        for (int64_t i = 0; i < in; ++i) s += int32_t(g.W[r * in + i]) * int32_t(xu[size_t(b * in + i)]);
        static_cast<uint16_t*>(g.y)[b * g.out + r] =
            int8_finish(s, g.row_sum[r], g.scale[r], sx[size_t(b)], static_cast<const uint16_t*>(g.b), r);
      }
  }
}

void gemv_int8_parts(const GemvInt8Part* parts, int count, const uint16_t* x, int64_t in, RowSplitter split,
                     int64_t n) {
  if (!gemv_available_int8()) return gemv_int8_reference(parts, count, x, in, n);
  thread_local std::vector<uint8_t> xu;
  thread_local std::vector<float> sx;
  xu.resize(static_cast<size_t>(n * in));
  sx.resize(static_cast<size_t>(n));
  quantize_inputs_avx512(x, n, in, xu.data(), sx.data());
  int64_t rows = 0;
  for (int i = 0; i < count; ++i) rows += parts[i].out;
  Int8PartsJob j{parts, count, xu.data(), sx.data(), in, n};
  split(rows, &j, int8_parts_rows);
}

void int8_row_sums(const int8_t* Wq, int64_t out, int64_t in, int32_t* sums) {
  for (int64_t r = 0; r < out; ++r) {
    int32_t s = 0;
    for (int64_t i = 0; i < in; ++i) s += Wq[r * in + i];
    sums[r] = s;
  }
}

void split_rows_parallel(int64_t rows, int threads, int64_t align, void* ctx, RowBody body) {
#ifdef _OPENMP
  const int64_t units = (rows + align - 1) / align;
  const int n = int(std::min<int64_t>(threads, units));
  if (n >= 2 && rows >= 2 * align && !omp_in_parallel()) {
#pragma omp parallel num_threads(n)
    {
      const int t = omp_get_thread_num(), m = omp_get_num_threads();
      // contiguous ranges of whole align-row units, as even as the units allow
      const int64_t b = std::min(rows, units * t / m * align), e = std::min(rows, units * (t + 1) / m * align);
      if (b < e) body(ctx, b, e);
    }
    return;
  }
#endif
  (void)threads;
  (void)align;
  body(ctx, 0, rows);
}

bool gemv_available_fp32() { return __builtin_cpu_supports("avx512f"); }
bool gemv_available_bf16() { return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bf16"); }
bool gemv_available_int8() {
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vnni");
}

}  // namespace treemesh
