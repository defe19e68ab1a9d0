#pragma once
// Matrix-vector products for batch-1 decoding on the CPU: y = W x + b with W [out, in]
// row-major, streamed once with AVX-512 (bf16 pairs via vdpbf16ps, or fp32 FMA), rows split
// over the intra-op threads. LibTorch's bf16/fp32 GEMV reaches a fraction of the memory
// bandwidth on small core counts; decoding is one read of all weights per token, so this is
// the whole decode cost. Torch-free; callers fall back to torch::linear when
// gemv_available() is false.
#include <cstdint>

namespace treemesh {

// True when the CPU has AVX-512F (fp32 kernel) and AVX512-BF16 (bf16 kernel). [O(1)]
bool gemv_available_fp32();
bool gemv_available_bf16();

// W, x, b, y as raw arrays; bf16 values are uint16 bit patterns. b may be null.
// parallel_for: the caller's splitter over [0, out) rows (at::parallel_for in practice).
using RowSplitter = void (*)(int64_t rows, void* ctx, void (*body)(void* ctx, int64_t begin, int64_t end));
void gemv_bf16(const uint16_t* W, const uint16_t* x, const uint16_t* b, uint16_t* y, int64_t out, int64_t in,
               RowSplitter split);
void gemv_fp32(const float* W, const float* x, const float* b, float* y, int64_t out, int64_t in, RowSplitter split);

// Single-query attention of one layer over an fp32 cache: per head hh, scores = K_hh q_hh *
// scale, softmax, out_hh = sum_j p_j V_hh[j]. K, V: [heads, capacity, width] (rows [0, len)
// used); q, out: [heads * width]; scratch: [heads * len]. Heads split over the threads.
// [O(heads * len * width)]
void attend_one_fp32(const float* K, const float* V, const float* q, float* out, float* scratch, int64_t heads,
                     int64_t capacity, int64_t len, int64_t width, float scale, RowSplitter split);

}  // namespace treemesh
