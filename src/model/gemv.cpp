// AVX-512 GEMV kernels for batch-1 decoding.
#include "treemesh/model/gemv.hpp"

#include <immintrin.h>

// GCC 12 warns about the undefined upper half inside _mm512_reduce_add_ps itself
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include <algorithm>
#include <cmath>
#include <cstring>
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
  int64_t in;
};

// R rows from r: R accumulators over the shared x, each row stream prefetched 512 bytes
// ahead (8 rows with that distance measured best here: about 20% over 4 rows without).
template <int R>
__attribute__((target("avx512f,avx512bf16"))) inline void bf16_block(const Bf16Job& j, int64_t r, int64_t vec) {
  const int64_t in = j.in;
  const uint16_t* w0 = j.W + r * in;
  __m512 acc[R];
  for (int k = 0; k < R; ++k) acc[k] = _mm512_setzero_ps();
  for (int64_t i = 0; i < vec; i += 32) {
    const __m512bh xv = (__m512bh)_mm512_loadu_si512(j.x + i);
    for (int k = 0; k < R; ++k) {
      _mm_prefetch(reinterpret_cast<const char*>(w0 + k * in + i + 256), _MM_HINT_T0);
      acc[k] = _mm512_dpbf16_ps(acc[k], (__m512bh)_mm512_loadu_si512(w0 + k * in + i), xv);
    }
  }
  for (int k = 0; k < R; ++k) {
    float s = _mm512_reduce_add_ps(acc[k]);
    for (int64_t i = vec; i < in; ++i) s += bf16_to_float(w0[k * in + i]) * bf16_to_float(j.x[i]);
    if (j.b) s += bf16_to_float(j.b[r + k]);
    j.y[r + k] = float_to_bf16(s);
  }
}

__attribute__((target("avx512f,avx512bf16"))) void bf16_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<Bf16Job*>(ctx);
  const int64_t vec = j.in / 32 * 32;
  int64_t r = begin;
  for (; r + 8 <= end; r += 8) bf16_block<8>(j, r, vec);
  for (; r + 4 <= end; r += 4) bf16_block<4>(j, r, vec);
  for (; r < end; ++r) bf16_block<1>(j, r, vec);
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
  const typename R::T *K, *V;
  const float* q;
  float *out, *scratch;
  int64_t capacity, len, width;
  float scale;
};

// One head per call of the body: scores = K q, softmax, out = sum p_t V_t; fp32 arithmetic
// whatever the cache's element type. [O(len * width)]
template <class R, int NV>
__attribute__((target("avx512f"))) void attend_heads(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<AttendJob<R>*>(ctx);
  const int64_t W = j.width, vec = W / R::kLanes * R::kLanes;
  for (int64_t h = begin; h < end; ++h) {
    const typename R::T* K = j.K + h * j.capacity * W;
    const typename R::T* V = j.V + h * j.capacity * W;
    const float* q = j.q + h * W;
    float* p = j.scratch + h * j.len;
    float* o = j.out + h * W;
    float m = -INFINITY;
    int64_t t = 0;
    for (; t + 4 <= j.len; t += 4) {
      __m512 a0 = _mm512_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;
      const typename R::T* k0 = K + t * W;
      for (int64_t i = 0; i < vec; i += R::kLanes) {
        __m512 qv = _mm512_loadu_ps(q + i);
        a0 = _mm512_fmadd_ps(R::load(k0 + i), qv, a0);
        a1 = _mm512_fmadd_ps(R::load(k0 + W + i), qv, a1);
        a2 = _mm512_fmadd_ps(R::load(k0 + 2 * W + i), qv, a2);
        a3 = _mm512_fmadd_ps(R::load(k0 + 3 * W + i), qv, a3);
      }
      float s[4] = {_mm512_reduce_add_ps(a0), _mm512_reduce_add_ps(a1), _mm512_reduce_add_ps(a2),
                    _mm512_reduce_add_ps(a3)};
      for (int k = 0; k < 4; ++k) {
        for (int64_t i = vec; i < W; ++i) s[k] += R::scalar(k0[k * W + i]) * q[i];
        p[t + k] = s[k] * j.scale;
        m = std::max(m, p[t + k]);
      }
    }
    for (; t < j.len; ++t) {
      const typename R::T* k0 = K + t * W;
      __m512 a = _mm512_setzero_ps();
      for (int64_t i = 0; i < vec; i += R::kLanes) a = _mm512_fmadd_ps(R::load(k0 + i), _mm512_loadu_ps(q + i), a);
      float s = _mm512_reduce_add_ps(a);
      for (int64_t i = vec; i < W; ++i) s += R::scalar(k0[i]) * q[i];
      p[t] = s * j.scale;
      m = std::max(m, p[t]);
    }
    const __m512 mv = _mm512_set1_ps(m);
    __m512 sum = _mm512_setzero_ps();
    for (t = 0; t + 16 <= j.len; t += 16) {
      const __m512 e = exp_nonpositive(_mm512_sub_ps(_mm512_loadu_ps(p + t), mv));
      _mm512_storeu_ps(p + t, e);
      sum = _mm512_add_ps(sum, e);
    }
    double total = _mm512_reduce_add_ps(sum);
    for (; t < j.len; ++t) total += (p[t] = std::exp(p[t] - m));
    const float inv = float(1.0 / total);
    if (NV > 0) {  // the head's output stays in NV registers over the whole sum
      __m512 acc[NV > 0 ? NV : 1];
      for (int c = 0; c < NV; ++c) acc[c] = _mm512_setzero_ps();
      for (t = 0; t < j.len; ++t) {
        const __m512 wv = _mm512_set1_ps(p[t] * inv);
        const typename R::T* v = V + t * W;
        for (int c = 0; c < NV; ++c) acc[c] = _mm512_fmadd_ps(wv, R::load(v + 16 * c), acc[c]);
      }
      for (int c = 0; c < NV; ++c) _mm512_storeu_ps(o + 16 * c, acc[c]);
      continue;
    }
    for (int64_t d = 0; d < W; ++d) o[d] = 0.f;
    for (t = 0; t < j.len; ++t) {
      const float w = p[t] * inv;
      const __m512 wv = _mm512_set1_ps(w);
      const typename R::T* v = V + t * W;
      int64_t d = 0;
      for (; d < vec; d += R::kLanes)
        _mm512_storeu_ps(o + d, _mm512_fmadd_ps(wv, R::load(v + d), _mm512_loadu_ps(o + d)));
      for (; d < W; ++d) o[d] += w * R::scalar(v[d]);
    }
  }
}

// Rows of several matrices with the same input, numbered one after another: a body call on
// [begin, end) runs each part's row kernel on its share, so one parallel region covers all.
struct PartsJob {
  const GemvPart* parts;
  int count;
  const void* x;
  int64_t in;
  bool bf16;
};

void parts_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<PartsJob*>(ctx);
  int64_t offset = 0;
  for (int i = 0; i < j.count && offset < end; offset += j.parts[i].out, ++i) {
    const GemvPart& p = j.parts[i];
    const int64_t b = std::max(begin, offset), e = std::min(end, offset + p.out);
    if (b >= e) continue;
    if (j.bf16) {
      Bf16Job g{static_cast<const uint16_t*>(p.W), static_cast<const uint16_t*>(j.x),
                static_cast<const uint16_t*>(p.b), static_cast<uint16_t*>(p.y), j.in};
      bf16_rows(&g, b - offset, e - offset);
    } else {
      F32Job g{static_cast<const float*>(p.W), static_cast<const float*>(j.x), static_cast<const float*>(p.b),
               static_cast<float*>(p.y), j.in};
      fp32_rows(&g, b - offset, e - offset);
    }
  }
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

void attend_one_fp32(const float* K, const float* V, const float* q, float* out, float* scratch, int64_t heads,
                     int64_t capacity, int64_t len, int64_t width, float scale, RowSplitter split) {
  AttendJob<F32Rows> j{K, V, q, out, scratch, capacity, len, width, scale};
  split(heads, &j, attend_kernel<F32Rows>(width));
}

void attend_one_bf16(const uint16_t* K, const uint16_t* V, const float* q, float* out, float* scratch,
                     int64_t heads, int64_t capacity, int64_t len, int64_t width, float scale, RowSplitter split) {
  AttendJob<Bf16Rows> j{K, V, q, out, scratch, capacity, len, width, scale};
  split(heads, &j, attend_kernel<Bf16Rows>(width));
}

void gemv_parts_reference(const GemvPart* parts, int count, const void* x, int64_t in, bool bf16) {
  for (int p = 0; p < count; ++p) {
    const GemvPart& g = parts[p];
    for (int64_t r = 0; r < g.out; ++r) {
      float s = 0.f;
      if (bf16) {
        const auto* W = static_cast<const uint16_t*>(g.W) + r * in;
        const auto* xb = static_cast<const uint16_t*>(x);
        for (int64_t i = 0; i < in; ++i) s += bf16_to_float(W[i]) * bf16_to_float(xb[i]);
        if (g.b) s += bf16_to_float(static_cast<const uint16_t*>(g.b)[r]);
        static_cast<uint16_t*>(g.y)[r] = float_to_bf16(s);
      } else {
        const auto* W = static_cast<const float*>(g.W) + r * in;
        const auto* xf = static_cast<const float*>(x);
        for (int64_t i = 0; i < in; ++i) s += W[i] * xf[i];
        if (g.b) s += static_cast<const float*>(g.b)[r];
        static_cast<float*>(g.y)[r] = s;
      }
    }
  }
}

void gemv_parts(const GemvPart* parts, int count, const void* x, int64_t in, bool bf16, RowSplitter split) {
  if (!(bf16 ? gemv_available_bf16() : gemv_available_fp32())) return gemv_parts_reference(parts, count, x, in, bf16);
  int64_t rows = 0;
  for (int i = 0; i < count; ++i) rows += parts[i].out;
  PartsJob j{parts, count, x, in, bf16};
  split(rows, &j, parts_rows);
}

void split_rows_openmp(int64_t rows, int threads, int64_t align, void* ctx, RowBody body) {
#ifdef _OPENMP
  if (threads > 1 && rows >= 2 * align && !omp_in_parallel()) {
    const int64_t units = (rows + align - 1) / align;
    const int n = int(std::min<int64_t>(threads, units));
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

}  // namespace treemesh
