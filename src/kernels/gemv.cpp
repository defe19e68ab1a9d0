// The decode kernels' entry points: each picks the kernel table of the active ISA
// (isa.hpp) at run time; the scalar references and the row splitter. Portable code only:
// the vector bodies live in the kernels_<isa>.cpp files.
#include "treemesh/kernels/gemv.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "kernel_table.hpp"
#include "treemesh/kernels/isa.hpp"
#ifdef _OPENMP
#include <omp.h>
#endif

namespace treemesh {

namespace {

using kernels::KernelTable;
using RowBody = kernels::RowBody;

// The table of the active ISA, with its sub-features. [O(1)]
const KernelTable& table() {
  switch (active_isa()) {
#if defined(__x86_64__) || defined(__i386__)
    case Isa::avx512: return kernels::avx512_table(cpu_has_avx512_bf16(), cpu_has_avx512_vnni());
    case Isa::avx2: return kernels::avx2_table();
#endif
#if defined(__aarch64__)
    case Isa::neon: return kernels::neon_table(cpu_has_neon_dotprod());
#endif
    default: return kernels::scalar_table();
  }
}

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
  u += 0x7fffu + ((u >> 16) & 1u);                                           // round to nearest even
  return uint16_t(u >> 16);
}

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

struct PartsJob {
  const KernelTable* t;
  const GemvPart* parts;
  int count;
  const void* x;
  int64_t in, n;
  bool bf16;
};

// A body call on [begin, end) runs each part's row kernel on its share. [O(rows n in)]
void parts_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<PartsJob*>(ctx);
  for_part_ranges(j.parts, j.count, begin, end, [&](const GemvPart& p, int64_t b, int64_t e) {
    kernels::GemvJob g{p.W, j.x, p.b, p.y, j.in, j.n, p.out};
    (j.bf16 ? j.t->bf16_rows : j.t->fp32_rows)(&g, b, e);
  });
}

struct Int8PartsJob {
  const KernelTable* t;
  const GemvInt8Part* parts;
  int count;
  const uint8_t* xq;
  const float* sx;
  int64_t in, n;
};

// The int8 form of parts_rows. [O(rows n in)]
void int8_parts_rows(void* ctx, int64_t begin, int64_t end) {
  auto& j = *static_cast<Int8PartsJob*>(ctx);
  for_part_ranges(j.parts, j.count, begin, end, [&](const GemvInt8Part& p, int64_t b, int64_t e) {
    kernels::Int8Job g{p.W, p.scale, p.row_sum, j.xq, j.sx, static_cast<const uint16_t*>(p.b),
                       static_cast<uint16_t*>(p.y), j.in, j.n, p.out};
    j.t->int8_rows(&g, b, e);
  });
}

// The reference's input quantization: the rule of GemvInt8Part, one value at a time, signed
// bytes. [O(n in)]
void quantize_inputs_reference(const uint16_t* x, int64_t n, int64_t in, int8_t* xq, float* sx) {
  for (int64_t b = 0; b < n; ++b) {
    float amax = 0;
    for (int64_t i = 0; i < in; ++i) amax = std::max(amax, std::abs(bf16_to_float(x[b * in + i])));
    const float s = amax > 0 ? amax / 127.f : 1.f;
    sx[b] = s;
    for (int64_t i = 0; i < in; ++i)
      xq[b * in + i] = int8_t(std::clamp(std::nearbyint(bf16_to_float(x[b * in + i]) / s), -127.f, 127.f));
  }
}

int64_t total_rows(const auto* parts, int count) {
  int64_t rows = 0;
  for (int i = 0; i < count; ++i) rows += parts[i].out;
  return rows;
}

}  // namespace

bool gemv_available_fp32() { return table().vector; }
bool gemv_available_bf16() { return table().vector; }
bool gemv_available_int8() { return table().vector; }
const char* gemv_kernel_name() { return table().name; }

void gemv_parts(const GemvPart* parts, int count, const void* x, int64_t in, bool bf16, RowSplitter split,
                int64_t n) {
  PartsJob j{&table(), parts, count, x, in, n, bf16};
  split(total_rows(parts, count), &j, parts_rows);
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

void gemv_int8_parts(const GemvInt8Part* parts, int count, const uint16_t* x, int64_t in, RowSplitter split,
                     int64_t n) {
  const KernelTable& t = table();
  thread_local std::vector<uint8_t> xq;
  thread_local std::vector<float> sx;
  xq.resize(static_cast<size_t>(n * in));
  sx.resize(static_cast<size_t>(n));
  t.quantize(x, n, in, xq.data(), sx.data());
  Int8PartsJob j{&t, parts, count, xq.data(), sx.data(), in, n};
  split(total_rows(parts, count), &j, int8_parts_rows);
}

void gemv_int8_reference(const GemvInt8Part* parts, int count, const uint16_t* x, int64_t in, int64_t n) {
  std::vector<int8_t> xq(static_cast<size_t>(n * in));
  std::vector<float> sx(static_cast<size_t>(n));
  quantize_inputs_reference(x, n, in, xq.data(), sx.data());
  for (int p = 0; p < count; ++p) {
    const GemvInt8Part& g = parts[p];
    for (int64_t b = 0; b < n; ++b)
      for (int64_t r = 0; r < g.out; ++r) {
        int32_t s = 0;
        for (int64_t i = 0; i < in; ++i) s += int32_t(g.W[r * in + i]) * int32_t(xq[size_t(b * in + i)]);
        float f = float(s) * g.scale[r];
        f *= sx[size_t(b)];
        if (g.b) f += bf16_to_float(static_cast<const uint16_t*>(g.b)[r]);
        static_cast<uint16_t*>(g.y)[b * g.out + r] = float_to_bf16(f);
      }
  }
}

void int8_row_sums(const int8_t* Wq, int64_t out, int64_t in, int32_t* sums) {
  for (int64_t r = 0; r < out; ++r) {
    int32_t s = 0;
    for (int64_t i = 0; i < in; ++i) s += Wq[r * in + i];
    sums[r] = s;
  }
}

void attend_cached(const AttendCache& c, const int64_t* rows, const int64_t* lens, int64_t n, const float* q,
                   float* out, float* scratch, int64_t heads, int64_t len_stride, int64_t width, float scale,
                   RowSplitter split) {
  kernels::AttendJob j{c.K, c.V, c.slots, c.prefix, c.tail_stride, rows, lens, n, q, out, scratch,
                       heads, len_stride, width, scale};
  split(heads, &j, table().attend(c.bf16, width));
}

void softmax_rows_bf16(const uint16_t* in, uint16_t* out, int64_t rows, int64_t len, RowSplitter split) {
  kernels::SoftmaxJob j{in, out, len};
  split(rows, &j, table().softmax_rows);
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

}  // namespace treemesh
