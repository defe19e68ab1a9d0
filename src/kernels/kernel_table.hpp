#pragma once
// The contract between the dispatcher (gemv.cpp, portable) and the per-ISA kernel files
// (kernels_<isa>.cpp, each compiled with its ISA's flags): plain job structs handed through
// the RowSplitter's void* context, and one table of entry points per ISA. Only types and
// declarations live here: no inline code, so no function compiled with one ISA's flags can
// be picked by the linker for another file.
#include <cstdint>

namespace treemesh::kernels {

using RowBody = void (*)(void*, int64_t, int64_t);

// y [n, out] = W [out, in] x [n, in] + b for a RowBody's rows (bf16 bit patterns or fp32).
struct GemvJob {
  const void *W, *x, *b;
  void* y;
  int64_t in, n, out;
};

// The int8 form: xq holds each input quantized (plus the table's int8_x_offset), sx the
// inputs' scales.
struct Int8Job {
  const int8_t* W;
  const float* scale;
  const int32_t* row_sum;
  const uint8_t* xq;  // [n, in]
  const float* sx;    // [n]
  const uint16_t* b;
  uint16_t* y;
  int64_t in, n, out;
};

// attend_cached's arguments; the RowBody's rows are heads.
struct AttendJob {
  const void *K, *V;  // [heads, slots, width], fp32 or bf16
  int64_t slots, prefix, tail_stride;
  const int64_t* rows;  // [n] the queries' sequences
  const int64_t* lens;  // [n] the queries' slot counts
  int64_t n;
  const float* q;        // [n, heads * width]
  float *out, *scratch;  // out [n, heads * width], scratch [n, heads, len_stride]
  int64_t heads, len_stride, width;
  float scale;
};

struct SoftmaxJob {
  const uint16_t* in;
  uint16_t* out;
  int64_t len;
};

struct KernelTable {
  const char* name;  // gemv_kernel_name()
  bool vector;       // a SIMD kernel (false: the portable scalar one)
  RowBody fp32_rows, bf16_rows, int8_rows;  // ctx: GemvJob, GemvJob, Int8Job
  int int8_x_offset;  // quantize adds this to each xq (128: unsigned bytes for vpdpbusd)
  // Quantizes n inputs of width in: sx[b] = max |x_b| / 127 (1 for zeros), xq = round(x / sx)
  // to nearest even in -127..127, plus int8_x_offset, the same bytes on every ISA.
  void (*quantize)(const uint16_t* x, int64_t n, int64_t in, uint8_t* xq, float* sx);
  RowBody (*attend)(bool bf16, int64_t width);  // ctx: AttendJob
  RowBody softmax_rows;                         // ctx: SoftmaxJob
};

// Each defined in its ISA's file (a constant table, no static initialiser runs vector code).
const KernelTable& scalar_table();
#if defined(__x86_64__) || defined(__i386__)
const KernelTable& avx2_table();
// bf16 / vnni: whether the vdpbf16ps and vpdpbusd bodies replace the AVX-512F+BW ones.
const KernelTable& avx512_table(bool bf16, bool vnni);
#endif
#if defined(__aarch64__)
const KernelTable& neon_table(bool dotprod);
#endif

}  // namespace treemesh::kernels
