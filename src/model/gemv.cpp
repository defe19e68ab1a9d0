// AVX-512 GEMV kernels for batch-1 decoding.
#include "treemesh/model/gemv.hpp"

#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace treemesh {

namespace {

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
  int64_t in;
};

__attribute__((target("avx512f,avx512bf16"))) void bf16_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<Bf16Job*>(ctx);
  const int64_t in = j.in, vec = in / 32 * 32;
  int64_t r = begin;
  for (; r + 4 <= end; r += 4) {
    __m512 a0 = _mm512_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;
    const uint16_t* w0 = j.W + r * in;
    for (int64_t i = 0; i < vec; i += 32) {
      __m512bh xv = (__m512bh)_mm512_loadu_si512(j.x + i);
      a0 = _mm512_dpbf16_ps(a0, (__m512bh)_mm512_loadu_si512(w0 + i), xv);
      a1 = _mm512_dpbf16_ps(a1, (__m512bh)_mm512_loadu_si512(w0 + in + i), xv);
      a2 = _mm512_dpbf16_ps(a2, (__m512bh)_mm512_loadu_si512(w0 + 2 * in + i), xv);
      a3 = _mm512_dpbf16_ps(a3, (__m512bh)_mm512_loadu_si512(w0 + 3 * in + i), xv);
    }
    float s[4] = {_mm512_reduce_add_ps(a0), _mm512_reduce_add_ps(a1), _mm512_reduce_add_ps(a2),
                  _mm512_reduce_add_ps(a3)};
    for (int k = 0; k < 4; ++k) {
      for (int64_t i = vec; i < in; ++i) s[k] += bf16_to_float(w0[k * in + i]) * bf16_to_float(j.x[i]);
      if (j.b) s[k] += bf16_to_float(j.b[r + k]);
      j.y[r + k] = float_to_bf16(s[k]);
    }
  }
  for (; r < end; ++r) {
    __m512 a = _mm512_setzero_ps();
    const uint16_t* w = j.W + r * in;
    for (int64_t i = 0; i < vec; i += 32)
      a = _mm512_dpbf16_ps(a, (__m512bh)_mm512_loadu_si512(w + i), (__m512bh)_mm512_loadu_si512(j.x + i));
    float s = _mm512_reduce_add_ps(a);
    for (int64_t i = vec; i < in; ++i) s += bf16_to_float(w[i]) * bf16_to_float(j.x[i]);
    if (j.b) s += bf16_to_float(j.b[r]);
    j.y[r] = float_to_bf16(s);
  }
}

struct F32Job {
  const float *W, *x, *b;
  float* y;
  int64_t in;
};

__attribute__((target("avx512f"))) void fp32_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<F32Job*>(ctx);
  const int64_t in = j.in, vec = in / 16 * 16;
  int64_t r = begin;
  for (; r + 4 <= end; r += 4) {
    __m512 a0 = _mm512_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;
    const float* w0 = j.W + r * in;
    for (int64_t i = 0; i < vec; i += 16) {
      __m512 xv = _mm512_loadu_ps(j.x + i);
      a0 = _mm512_fmadd_ps(_mm512_loadu_ps(w0 + i), xv, a0);
      a1 = _mm512_fmadd_ps(_mm512_loadu_ps(w0 + in + i), xv, a1);
      a2 = _mm512_fmadd_ps(_mm512_loadu_ps(w0 + 2 * in + i), xv, a2);
      a3 = _mm512_fmadd_ps(_mm512_loadu_ps(w0 + 3 * in + i), xv, a3);
    }
    float s[4] = {_mm512_reduce_add_ps(a0), _mm512_reduce_add_ps(a1), _mm512_reduce_add_ps(a2),
                  _mm512_reduce_add_ps(a3)};
    for (int k = 0; k < 4; ++k) {
      for (int64_t i = vec; i < in; ++i) s[k] += w0[k * in + i] * j.x[i];
      j.y[r + k] = s[k] + (j.b ? j.b[r + k] : 0.f);
    }
  }
  for (; r < end; ++r) {
    __m512 a = _mm512_setzero_ps();
    const float* w = j.W + r * in;
    for (int64_t i = 0; i < vec; i += 16) a = _mm512_fmadd_ps(_mm512_loadu_ps(w + i), _mm512_loadu_ps(j.x + i), a);
    float s = _mm512_reduce_add_ps(a);
    for (int64_t i = vec; i < in; ++i) s += w[i] * j.x[i];
    j.y[r] = s + (j.b ? j.b[r] : 0.f);
  }
}

struct AttendJob {
  const float *K, *V, *q;
  float *out, *scratch;
  int64_t capacity, len, width;
  float scale;
};

void attend_heads(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<AttendJob*>(ctx);
  for (int64_t h = begin; h < end; ++h) {
    const float* K = j.K + h * j.capacity * j.width;
    const float* V = j.V + h * j.capacity * j.width;
    const float* q = j.q + h * j.width;
    float* p = j.scratch + h * j.len;
    float* o = j.out + h * j.width;
    F32Job g{K, q, nullptr, p, j.width};
    fp32_rows(&g, 0, j.len);  // scores
    float m = -INFINITY;
    for (int64_t t = 0; t < j.len; ++t) m = std::max(m, p[t] *= j.scale);
    double total = 0;
    for (int64_t t = 0; t < j.len; ++t) total += (p[t] = std::exp(p[t] - m));
    const float inv = float(1.0 / total);
    for (int64_t d = 0; d < j.width; ++d) o[d] = 0.f;
    for (int64_t t = 0; t < j.len; ++t) {
      const float w = p[t] * inv;
      const float* v = V + t * j.width;
      for (int64_t d = 0; d < j.width; ++d) o[d] += w * v[d];  // vectorized by the compiler
    }
  }
}

}  // namespace

void attend_one_fp32(const float* K, const float* V, const float* q, float* out, float* scratch, int64_t heads,
                     int64_t capacity, int64_t len, int64_t width, float scale, RowSplitter split) {
  AttendJob j{K, V, q, out, scratch, capacity, len, width, scale};
  split(heads, &j, attend_heads);
}

bool gemv_available_fp32() { return __builtin_cpu_supports("avx512f"); }
bool gemv_available_bf16() { return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bf16"); }

void gemv_bf16(const uint16_t* W, const uint16_t* x, const uint16_t* b, uint16_t* y, int64_t out, int64_t in,
               RowSplitter split) {
  Bf16Job j{W, x, b, y, in};
  split(out, &j, bf16_rows);
}

void gemv_fp32(const float* W, const float* x, const float* b, float* y, int64_t out, int64_t in, RowSplitter split) {
  F32Job j{W, x, b, y, in};
  split(out, &j, fp32_rows);
}

}  // namespace treemesh
