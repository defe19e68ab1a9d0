#pragma once
// The decode attention and the prefill's bf16 softmax once, as templates over the vector
// traits V (see kernel_gemv_body.hpp for the rules these files follow). Beyond the GEMV's
// needs V provides sub, mul, max, set1, store, round_even, pow2 (2^n for integer-valued n in
// [-126, 0] by an exponent-field add), zero_where_neg_inf, kRegs (vector registers),
// kAttendGroup (queries per prefix read) and kScoreRows (key rows per score block).
#include "kernel_gemv_body.hpp"

namespace treemesh::kernels {
namespace {

// e^x for x <= 0 (softmax after subtracting the maximum): 2^(x log2 e) split into an integer
// power n and 2^f, |f| <= 1/2, by its Taylor series to degree 7 (relative error below 1e-8,
// under fp32 rounding). Below -87 the result flushes towards 0 (2^n stays a normal number).
template <class V>
inline typename V::F exp_nonpositive(typename V::F x) {
  using F = typename V::F;
  x = V::max(x, V::set1(-87.0f));
  const F t = V::mul(x, V::set1(1.44269504088896341f));
  const F n = V::round_even(t);
  const F f = V::mul(V::sub(t, n), V::set1(0.693147180559945309f));  // f ln 2
  F r = V::set1(1.0f / 5040);
  r = V::fma(r, f, V::set1(1.0f / 720));
  r = V::fma(r, f, V::set1(1.0f / 120));
  r = V::fma(r, f, V::set1(1.0f / 24));
  r = V::fma(r, f, V::set1(1.0f / 6));
  r = V::fma(r, f, V::set1(0.5f));
  r = V::fma(r, f, V::set1(1.0f));
  r = V::fma(r, f, V::set1(1.0f));
  return V::mul(r, V::pow2(n));
}

// K/V row elements as fp32: fp32 itself, or bf16 widened exactly (<< 16).
template <class V>
struct F32Rows {
  using T = float;
  static typename V::F load(const float* p) { return V::load(p); }
  static float scalar(float v) { return v; }
};
template <class V>
struct Bf16Rows {
  using T = uint16_t;
  static typename V::F load(const uint16_t* p) { return V::load_bf16(p); }
  static float scalar(uint16_t v) { return bf16_to_float(v); }
};

// Slot t of query b: the shared prefix below `prefix`, else its own tail. [O(1)]
inline int64_t slot_of(const AttendJob& j, int64_t b, int64_t t) {
  return t < j.prefix ? t : t + j.rows[b] * j.tail_stride;
}

// Scores of T key rows from K (slot t on) against NB queries: p_b[t] = (K_t . q_b) * scale,
// one accumulator per (row, query), the same instructions for every row and query whatever
// T and NB are. [O(T NB width)]
template <class V, class R, int T, int NB>
inline void score_rows(const AttendJob& j, const typename R::T* K, const float* const* q, float* const* p,
                       int64_t t) {
  const int64_t W = j.width, vec = W / V::kLanes * V::kLanes;
  typename V::F acc[T][NB];
#pragma GCC unroll 16
  for (int r = 0; r < T; ++r)
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) acc[r][b] = V::zero();
  for (int64_t i = 0; i < vec; i += V::kLanes) {
    typename V::F qv[NB];
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) qv[b] = V::load(q[b] + i);
#pragma GCC unroll 16
    for (int r = 0; r < T; ++r) {
      const typename V::F kv = R::load(K + r * W + i);
#pragma GCC unroll 16
      for (int b = 0; b < NB; ++b) acc[r][b] = V::fma(kv, qv[b], acc[r][b]);
    }
  }
#pragma GCC unroll 16
  for (int r = 0; r < T; ++r)
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      float s = V::reduce_add(acc[r][b]);
      for (int64_t i = vec; i < W; ++i) s += R::scalar(K[r * W + i]) * q[b][i];
      p[b][t + r] = s * j.scale;
    }
}

// Scores of slots [t0, t1) of the row block starting at K (row t0) for NB queries.
template <class V, class R, int NB>
void score_range(const AttendJob& j, const typename R::T* K, const float* const* q, float* const* p, int64_t t0,
                 int64_t t1) {
  constexpr int T = V::kScoreRows;
  int64_t t = t0;
  for (; t + T <= t1; t += T) score_rows<V, R, T, NB>(j, K + (t - t0) * j.width, q, p, t);
  for (; t < t1; ++t) score_rows<V, R, 1, NB>(j, K + (t - t0) * j.width, q, p, t);
}

// p <- exp(p - max); returns 1 / sum. The same order for every query. [O(len)]
template <class V>
inline float softmax_in_place(float* p, int64_t len) {
  float m = -__builtin_inff();
  for (int64_t t = 0; t < len; ++t) m = p[t] > m ? p[t] : m;
  const typename V::F mv = V::set1(m);
  typename V::F sum = V::zero();
  int64_t t = 0;
  for (; t + V::kLanes <= len; t += V::kLanes) {
    const typename V::F e = exp_nonpositive<V>(V::sub(V::load(p + t), mv));
    V::store(p + t, e);
    sum = V::add(sum, e);
  }
  double total = V::reduce_add(sum);
  for (; t < len; ++t) total += (p[t] = __builtin_expf(p[t] - m));
  return float(1.0 / total);
}

// acc_b += sum over slots [t0, t1) of (p_b[t] * inv_b) V_t, NV registers per query.
template <class V, class R, int NV, int NB>
inline void weigh_range(const typename R::T* Vr, int64_t W, float* const* p, const float* inv,
                        typename V::F (*acc)[NV], int64_t t0, int64_t t1) {
  for (int64_t t = t0; t < t1; ++t) {
    const typename R::T* v = Vr + (t - t0) * W;
    typename V::F wv[NB];
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) wv[b] = V::set1(p[b][t] * inv[b]);
#pragma GCC unroll 16
    for (int c = 0; c < NV; ++c) {
      const typename V::F vv = R::load(v + V::kLanes * c);
#pragma GCC unroll 16
      for (int b = 0; b < NB; ++b) acc[b][c] = V::fma(wv[b], vv, acc[b][c]);
    }
  }
}

// NB queries of one head: the shared prefix rows are read once for all of them, each tail
// by its own query. The output stays in registers when NB * NV of them fit, else it is
// summed in memory: the same instructions in the same order either way. [O(NB len width)]
template <class V, class R, int NV, int NB>
void attend_group(const AttendJob& j, int64_t h, int64_t b0) {
  const int64_t W = j.width;
  const auto* K = static_cast<const typename R::T*>(j.K) + h * j.slots * W;
  const auto* Vr = static_cast<const typename R::T*>(j.V) + h * j.slots * W;
  const float* q[NB];
  float* p[NB];
  float inv[NB];
  int64_t len[NB], P = j.prefix;
#pragma GCC unroll 16
  for (int b = 0; b < NB; ++b) {
    q[b] = j.q + ((b0 + b) * j.heads + h) * W;
    p[b] = j.scratch + ((b0 + b) * j.heads + h) * j.len_stride;
    len[b] = j.lens[b0 + b];
    P = min64(P, len[b]);
  }
  score_range<V, R, NB>(j, K, q, p, 0, P);
#pragma GCC unroll 16
  for (int b = 0; b < NB; ++b) {  // the rest of the prefix (P < prefix when a query stops in it), the tail
    const int64_t mid = min64(len[b], j.prefix);
    score_range<V, R, 1>(j, K + P * W, &q[b], &p[b], P, mid);
    score_range<V, R, 1>(j, K + slot_of(j, b0 + b, mid) * W, &q[b], &p[b], mid, len[b]);
    inv[b] = softmax_in_place<V>(p[b], len[b]);
  }
  if constexpr (NV > 0 && NB * NV + NB + 1 <= V::kRegs) {
    typename V::F acc[NB][NV];
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b)
#pragma GCC unroll 16
      for (int c = 0; c < NV; ++c) acc[b][c] = V::zero();
    weigh_range<V, R, NV, NB>(Vr, W, p, inv, acc, 0, P);
#pragma GCC unroll 16
    for (int b = 0; b < NB; ++b) {
      const int64_t mid = min64(len[b], j.prefix);
      weigh_range<V, R, NV, 1>(Vr + P * W, W, &p[b], &inv[b], &acc[b], P, mid);
      weigh_range<V, R, NV, 1>(Vr + slot_of(j, b0 + b, mid) * W, W, &p[b], &inv[b], &acc[b], mid, len[b]);
      float* o = j.out + ((b0 + b) * j.heads + h) * W;
#pragma GCC unroll 16
      for (int c = 0; c < NV; ++c) V::store(o + V::kLanes * c, acc[b][c]);
    }
  } else {
    const int64_t vec = W / V::kLanes * V::kLanes;
    for (int b = 0; b < NB; ++b) {
      float* o = j.out + ((b0 + b) * j.heads + h) * W;
      for (int64_t d = 0; d < W; ++d) o[d] = 0.f;
      for (int64_t t = 0; t < len[b]; ++t) {
        const float w = p[b][t] * inv[b];
        const typename V::F wv = V::set1(w);
        const typename R::T* v = Vr + slot_of(j, b0 + b, t) * W;
        int64_t d = 0;
        for (; d < vec; d += V::kLanes) V::store(o + d, V::fma(wv, R::load(v + d), V::load(o + d)));
        for (; d < W; ++d) o[d] += w * R::scalar(v[d]);
      }
    }
  }
}

// One head per row of the body, its queries in groups of V::kAttendGroup (each group reads
// the shared prefix once). [O(n len width) per head]
template <class V, class R, int NV>
void attend_heads(void* ctx, int64_t begin, int64_t end) {
  const auto& j = *static_cast<const AttendJob*>(ctx);
  constexpr int G = V::kAttendGroup;
  static_assert(G >= 1 && G <= 6);
  for (int64_t h = begin; h < end; ++h)
    for (int64_t b0 = 0; b0 < j.n; b0 += G) {
      switch (min64(G, j.n - b0)) {
        case 1: attend_group<V, R, NV, 1>(j, h, b0); break;
        case 2: if constexpr (G >= 2) attend_group<V, R, NV, 2>(j, h, b0); break;
        case 3: if constexpr (G >= 3) attend_group<V, R, NV, 3>(j, h, b0); break;
        case 4: if constexpr (G >= 4) attend_group<V, R, NV, 4>(j, h, b0); break;
        case 5: if constexpr (G >= 5) attend_group<V, R, NV, 5>(j, h, b0); break;
        default: if constexpr (G >= 6) attend_group<V, R, NV, 6>(j, h, b0); break;
      }
    }
}

// The body for a head width: the output in registers for the usual widths. [O(1)]
template <class V, class R>
RowBody attend_kernel_for(int64_t width) {
  constexpr int L = V::kLanes;
  if (width == 2 * L) return attend_heads<V, R, 2>;
  if (width == 4 * L) return attend_heads<V, R, 4>;
  if (width == 8 * L) return attend_heads<V, R, 8>;
  return attend_heads<V, R, 0>;
}
template <class V>
RowBody attend_kernel(bool bf16, int64_t width) {
  return bf16 ? attend_kernel_for<V, Bf16Rows<V>>(width) : attend_kernel_for<V, F32Rows<V>>(width);
}

// e^(x - m) of one bf16 row chunk, 0 where x is -inf. [O(kLanes)]
template <class V>
inline typename V::F masked_exp(const uint16_t* x, typename V::F mv) {
  const typename V::F in = V::load_bf16(x);  // masked (-inf) entries weigh exactly 0
  return V::zero_where_neg_inf(in, exp_nonpositive<V>(V::sub(in, mv)));
}

// Rows [begin, end): max, e^(x - max) (kLanes at a time, the libm exp for the tail), sum,
// then each value times 1 / sum rounded to bf16. Rows up to kKeep long keep their exps on
// the stack; longer rows compute them again in the last pass (same values). [O(rows len)]
template <class V>
void softmax_bf16_rows(void* ctx, int64_t begin, int64_t end) {
  const auto& j = *static_cast<const SoftmaxJob*>(ctx);
  constexpr int64_t kKeep = 2048;
  float e[kKeep];
  const int64_t len = j.len, vec = len / V::kLanes * V::kLanes;
  const bool keep = len <= kKeep;
  for (int64_t r = begin; r < end; ++r) {
    const uint16_t* x = j.in + r * len;
    uint16_t* y = j.out + r * len;
    typename V::F mv = V::set1(-__builtin_inff());
    for (int64_t t = 0; t < vec; t += V::kLanes) mv = V::max(mv, V::load_bf16(x + t));
    float m = V::reduce_max(mv);
    for (int64_t t = vec; t < len; ++t) m = bf16_to_float(x[t]) > m ? bf16_to_float(x[t]) : m;
    if (m == -__builtin_inff()) m = 0;  // a fully masked row: zeros, no NaN
    mv = V::set1(m);
    typename V::F sum = V::zero();
    for (int64_t t = 0; t < vec; t += V::kLanes) {
      const typename V::F v = masked_exp<V>(x + t, mv);
      if (keep) V::store(e + t, v);
      sum = V::add(sum, v);
    }
    double total = V::reduce_add(sum);
    for (int64_t t = vec; t < len; ++t) {
      const float v = __builtin_expf(bf16_to_float(x[t]) - m);
      if (keep) e[t] = v;
      total += v;
    }
    const float inv = total > 0 ? float(1.0 / total) : 0.f;
    if (keep) {
      for (int64_t t = 0; t < len; ++t) y[t] = float_to_bf16(e[t] * inv);
      continue;
    }
    for (int64_t t = 0; t < vec; t += V::kLanes) {  // in may be out: read x + t before writing it
      float c[V::kLanes];
      V::store(c, masked_exp<V>(x + t, mv));
      for (int l = 0; l < V::kLanes; ++l) y[t + l] = float_to_bf16(c[l] * inv);
    }
    for (int64_t t = vec; t < len; ++t) y[t] = float_to_bf16(__builtin_expf(bf16_to_float(x[t]) - m) * inv);
  }
}

}  // namespace
}  // namespace treemesh::kernels
