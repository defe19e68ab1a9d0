#pragma once
// Helpers of the decode-kernel tests (tests/core/kernels_test.cpp, and the LibTorch side in
// tests/torch/model_gemv_test.cpp): exact bf16 conversions and row splitters that cut a
// kernel's rows as other thread counts would. Header-only: the AArch64 build of the kernels
// test (scripts/test-arm.sh) compiles nothing else of tests/.
#include <algorithm>
#include <cstdint>
#include <cstring>

#include "treemesh/kernels/gemv.hpp"

namespace treemesh::test {

// fp32 -> bf16 bits, nearest even; the test values are finite. [O(1)]
inline uint16_t to_bf16(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  u += 0x7fffu + ((u >> 16) & 1u);
  return uint16_t(u >> 16);
}

// bf16 bits -> fp32, exact. [O(1)]
inline float from_bf16(uint16_t v) {
  uint32_t u = uint32_t(v) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

// Body calls on ragged ranges [0, 1), [1, 4), [4, 11), ...: a part's rows and the row blocks
// get cut anywhere, as a splitter with other thread counts would cut them. [O(log rows) calls]
inline void split_ragged(int64_t rows, void* ctx, void (*body)(void*, int64_t, int64_t)) {
  int64_t b = 0, len = 1;
  while (b < rows) {
    const int64_t e = std::min(rows, b + len);
    body(ctx, b, e);
    b = e;
    len = len * 2 + 1;
  }
}

// Two OpenMP threads over 8-row units, as decoding splits. [O(1) + the body]
inline void split_two_threads(int64_t rows, void* ctx, void (*body)(void*, int64_t, int64_t)) {
  split_rows_parallel(rows, 2, 8, ctx, body);
}

}  // namespace treemesh::test
