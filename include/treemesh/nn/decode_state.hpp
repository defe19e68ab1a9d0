#pragma once
// What one model holds for its CPU decode path: the options that pick kernels, and the int8
// copies of its decode weights. Every module of a TreeMeshGPT shares its model's state, so
// two models in one process never see each other's settings or weights.
#include <torch/torch.h>

#include <memory>
#include <shared_mutex>
#include <unordered_map>

#include "treemesh/kernels/gemv.hpp"

namespace treemesh {

// A bf16 model's many-row products on the CPU (the point encoder, the prefill, scoring):
// without AVX512-BF16, LibTorch's bf16 GEMM runs at 1-4 GFLOP/s against 100+ in fp32, so
// each product widens its operands to fp32 (one layer's weights at a time: the model stays
// bf16 in memory) and rounds the result to bf16 once. `automatic` widens exactly when the
// CPU lacks AVX512-BF16. Training (autograd on) is never widened.
enum class Bf16Matmul { automatic, native, widened };

struct DecodeOptions {
  bool fast_gemv = true;    // the GEMV kernels for a few rows (false: LibTorch's linear, to compare)
  bool fast_prefix = true;  // the prefill's blocked bf16 attention where bf16 GEMMs are native
  Bf16Matmul bf16_matmul = Bf16Matmul::automatic;
  // A kernel call reading fewer bytes runs on the calling thread alone: under the passive wait
  // policy, waking sleeping threads costs more than splitting a small read saves (on a 2-core
  // AMD EPYC the bundled model decodes the nut at 830-870 tokens/s with 2 MiB, 600 with 0;
  // paper-7bit's matrices are 2 MiB and more). The bits are the same either way.
  int64_t parallel_min_bytes = int64_t{2} << 20;

  // The defaults, with parallel_min_bytes from $TREEMESH_PARALLEL_MIN_KB when set. [O(1)]
  static DecodeOptions from_environment();
  // True when this model's bf16 products are widened now. [O(1)]
  bool bf16_widened() const;
};

// Int8 copies of a model's decode linears (`--dtype int8`, or an int8 weights file), looked
// up by the float weight they replace in decode steps.
struct Int8DecodeWeights {
  torch::Tensor Wq, scale, row_sum;  // int8 [out, in], float [out], int32 [out]
};

class DecodeState {
 public:
  DecodeOptions options = DecodeOptions::from_environment();

  // Makes the decode GEMVs of bf16 CPU weight W [out, in] read Wq (int8 [out, in]) and scale
  // (float [out]) instead. Throws Error for other shapes or a weight off the CPU. [O(out in)]
  void use_int8(const torch::Tensor& W, torch::Tensor Wq, torch::Tensor scale);
  // The int8 copy of W, or null. Safe beside other readers. [O(1)]
  const Int8DecodeWeights* int8_of(const torch::Tensor& W) const;
  bool has_int8(const torch::Tensor& W) const { return int8_of(W) != nullptr; }
  int64_t int8_count() const;

 private:
  struct Entry {
    // The weak reference keeps a freed weight's address from being reused while its entry
    // exists, so an entry can never apply to another tensor.
    c10::weak_intrusive_ptr<c10::TensorImpl, c10::UndefinedTensorImpl> weight;
    Int8DecodeWeights w;
  };
  mutable std::shared_mutex mutex_;  // registration (loading) against lookups (decoding)
  std::unordered_map<const c10::TensorImpl*, Entry> int8_;
};
using DecodeStatePtr = std::shared_ptr<DecodeState>;

// y = lin(x) for one position, or a few (a batch of decodes: up to kDecodeBatchRows rows), on
// the CPU with the GEMV kernels (kernels/gemv.hpp) when the state allows (no grad,
// contiguous, same dtype), with its int8 copy of the weight where it has one; else
// linear_forward. x [.., in]. A row's result does not depend on the others.
inline constexpr int64_t kDecodeBatchRows = 16;
torch::Tensor decode_linear(const DecodeState& s, torch::nn::Linear& lin, const torch::Tensor& x);
// Several linears of the same x (a layer's q, k, v) in one parallel region; each falls back
// to linear_forward unless all can use the GEMV kernels.
std::vector<torch::Tensor> decode_linears(const DecodeState& s, std::initializer_list<torch::nn::Linear*> lins,
                                          const torch::Tensor& x);
// lin(x), widened (Bf16Matmul) when x and the weight are bf16 and the state widens, else
// lin->forward(x). [O(rows in out)]
torch::Tensor linear_forward(const DecodeState& s, torch::nn::Linear& lin, const torch::Tensor& x);
// matmul(a, b), widened as above when both are bf16. [O(product)]
torch::Tensor matmul_bf16(const DecodeState& s, const torch::Tensor& a, const torch::Tensor& b);

// The row split of a kernel call reading `bytes`: the calling thread alone below the state's
// parallel_min_bytes, else rows in units of `align` (8: a GEMV's row block, 1: attention
// heads) over LibTorch's threads. [O(1)]
RowSplitter kernel_splitter(const DecodeState& s, int64_t bytes, int64_t align);

}  // namespace treemesh
