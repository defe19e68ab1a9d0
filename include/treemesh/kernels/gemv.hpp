#pragma once
// Matrix-vector products for decoding on the CPU (one sequence, or a few decoded together):
// y = W x + b with W [out, in] row-major (bf16, fp32, or int8 with per-row scales), streamed
// once, rows split over the caller's threads; the decode attention and the prefill's
// softmax. Decoding is one read of all weights per token, so this is the whole decode cost.
// Each entry point runs the kernel body of the active ISA (kernels/isa.hpp), picked at run
// time: AVX-512 (vdpbf16ps / VNNI vpdpbusd where present), AVX2+FMA+F16C, NEON, or portable
// scalar code. Torch-free; callers use torch::linear where gemv_available_*() is false.
#include <cstdint>

namespace treemesh {

// True when a vector kernel for the dtype exists on the active ISA (AVX2, AVX-512, NEON);
// false on scalar, where the kernels still run (portable code) but LibTorch is faster. [O(1)]
bool gemv_available_fp32();
bool gemv_available_bf16();
// The kernel set in use, e.g. "treemesh-avx2", "treemesh-avx512-bf16-vnni", "treemesh-scalar". [O(1)]
const char* gemv_kernel_name();

// The caller's splitter: runs body(ctx, begin, end) over ranges covering [0, rows).
using RowSplitter = void (*)(int64_t rows, void* ctx, void (*body)(void* ctx, int64_t begin, int64_t end));

// Several products with the same x (a layer's q, k and v) in one split: the parts' rows are
// numbered one after another, so one parallel region covers them all (one part: a plain
// GEMV). W: [out, in] row-major per part; bf16 selects uint16 bf16 bit patterns for W, b, x
// and y, else fp32. split: the caller's splitter over the rows.
//   n inputs at once (batched decoding): x [n, in] row-major and each part's y [n, out].
//   Every weight row is read from memory once for all n, and each (row, input) sum runs the
//   same instructions in the same order as with n = 1, so a batch gives each input bit for
//   bit what it would get alone.
struct GemvPart {
  const void* W;
  const void* b;  // may be null
  void* y;
  int64_t out;
};
void gemv_parts(const GemvPart* parts, int count, const void* x, int64_t in, bool bf16, RowSplitter split,
                int64_t n = 1);
// The definition the kernels are tested against, one scalar row at a time: y[r] = sum over i
// in index order of W[r][i] x[i], in fp32, plus b[r]; bf16 widens W, b and x exactly and rounds
// the sum once to bf16 (nearest even). [O(n * rows * in)]
void gemv_parts_reference(const GemvPart* parts, int count, const void* x, int64_t in, bool bf16, int64_t n = 1);

// Int8 weights for CPU decoding of a bf16 model (ckpt/int8_weights.hpp: W[r][i] ~ scale[r] *
// Wq[r][i], Wq in -127..127) times int8 inputs: each input row b is quantized once per call,
// as llama.cpp's Q8 activations are, with its own scale sx[b] = max |x_b| / 127 and xq =
// round(x_b / sx[b]) (nearest even). The integer sum over i of Wq[r][i] xq[i] is exact on
// every ISA (AVX-512 VNNI vpdpbusd feeds xq + 128 to the unsigned side and takes 128 *
// row_sum[r] off; AVX2 / AVX-512BW vpmaddubsw multiply |Wq| by xq carrying Wq's sign, pair
// sums below 2^15; NEON sdot or vmull + vpadal), then y = bf16(float(sum) * scale[r] * sx[b]
// + b[r]). Half the bytes of bf16 weights; the inputs' rounding is the quality cost (measured
// by `score`, docs/model.md). x, b, y: bf16 bit patterns; n inputs as gemv_parts (bit for bit
// the same as alone).
struct GemvInt8Part {
  const int8_t* W;         // [out, in]
  const float* scale;      // [out]
  const int32_t* row_sum;  // [out]: sum over i of W[r][i] (int8_row_sums)
  const void* b;           // bf16 [out] or null
  void* y;                 // bf16 [n, out]
  int64_t out;
};
// True when the active ISA has a vector int8 kernel; every ISA runs gemv_int8_parts.
bool gemv_available_int8();
void gemv_int8_parts(const GemvInt8Part* parts, int count, const uint16_t* x, int64_t in, RowSplitter split,
                     int64_t n = 1);
// The scalar definition, equal to the kernel bit for bit (the sums are exact integers).
// [O(n * rows * in)]
void gemv_int8_reference(const GemvInt8Part* parts, int count, const uint16_t* x, int64_t in, int64_t n = 1);
// row_sum for GemvInt8Part: sums[r] = sum over i of Wq[r][i]. [O(out * in)]
void int8_row_sums(const int8_t* Wq, int64_t out, int64_t in, int32_t* sums);
// quantize_rows_int8 (the per-row rule these kernels read) is in ckpt/int8_weights.hpp.

// A RowSplitter body over [0, rows) run as one contiguous range per thread, ranges made of
// whole `align`-row units, in one OpenMP parallel region (LibTorch's at::parallel_for costs
// about a third of the GEMV bandwidth here); serial without OpenMP, inside a parallel region
// or for fewer than 2 * align rows. [O(1) + the body]
void split_rows_parallel(int64_t rows, int threads, int64_t align, void* ctx, void (*body)(void*, int64_t, int64_t));

// A layer's K and V as the batched decode kernels read them: per head `slots` rows of
// `width` elements (fp32, or bf16 bit patterns widened exactly as they are read). Rows
// [0, prefix) are shared by every query (the point-cloud prefix, stored once); query b's row
// t >= prefix is row t + rows[b] * tail_stride (each sequence's own steps).
struct AttendCache {
  const void* K;
  const void* V;
  bool bf16;
  int64_t slots, prefix, tail_stride;
};
// Single-query attention of one layer for n queries (one per sequence of a batch), query b
// over its slots [0, lens[b]): per head hh, scores = K_hh q_hh * scale, softmax, out_hh =
// sum_j p_j V_hh[j]. q, out: [n, heads * width]; rows: [n] the queries' sequences; scratch:
// [n * heads * len_stride], len_stride >= every lens[b]. Heads split over the threads; a
// head's shared prefix rows are read once for a group of queries. Each query's result is bit for
// bit the same as alone (same instructions, same order). [O(heads * sum(lens) * width)]
void attend_cached(const AttendCache& cache, const int64_t* rows, const int64_t* lens, int64_t n, const float* q,
                   float* out, float* scratch, int64_t heads, int64_t len_stride, int64_t width, float scale,
                   RowSplitter split);
// Softmax of each row of a bf16 matrix (uint16 bit patterns) [rows, len] in fp32 (max, the
// vector exp, sum), written back rounded to bf16: the prefill's attention weights in one pass
// instead of LibTorch's widen / softmax / narrow. -inf entries get 0; a row of -inf gets zeros.
// in and out may be the same. Rows split over the threads. [O(rows * len)]
void softmax_rows_bf16(const uint16_t* in, uint16_t* out, int64_t rows, int64_t len, RowSplitter split);
// One query over a plain cache, K, V: [heads, capacity, width] (rows [0, len) used); q, out:
// [heads * width]; scratch: [heads * len]. [O(heads * len * width)]
void attend_one_fp32(const float* K, const float* V, const float* q, float* out, float* scratch, int64_t heads,
                     int64_t capacity, int64_t len, int64_t width, float scale, RowSplitter split);
// The same over a bf16 cache (uint16 bit patterns), widened exactly to fp32 as it is read:
// half the bytes of an fp32 cache, and the same result when the keys/values were bf16
// already (they are, with bf16 weights). [O(heads * len * width)]
void attend_one_bf16(const uint16_t* K, const uint16_t* V, const float* q, float* out, float* scratch,
                     int64_t heads, int64_t capacity, int64_t len, int64_t width, float scale, RowSplitter split);

}  // namespace treemesh
