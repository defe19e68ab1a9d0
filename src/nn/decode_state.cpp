// A model's CPU decode path: its options, its int8 decode weights, and the linears and
// products that the modules run through them (the GEMV kernels, or LibTorch, widened to fp32
// where bf16 GEMMs are slow).
#include "treemesh/nn/decode_state.hpp"

#include <algorithm>
#include <cstdlib>
#include <mutex>

#include "treemesh/util/dtype.hpp"
#include "treemesh/error.hpp"
#include "treemesh/kernels/isa.hpp"

namespace treemesh {

DecodeOptions DecodeOptions::from_environment() {
  DecodeOptions o;
  if (const char* env = std::getenv("TREEMESH_PARALLEL_MIN_KB"); env && *env)
    o.parallel_min_bytes = std::max<int64_t>(0, std::atoll(env)) * 1024;
  return o;
}

bool DecodeOptions::bf16_widened() const {
  if (bf16_matmul != Bf16Matmul::automatic) return bf16_matmul == Bf16Matmul::widened;
  static const bool slow = !cpu_has_avx512_bf16();  // LibTorch's bf16 GEMM: 1-4 GFLOP/s on AVX2
  return slow;
}

void DecodeState::use_int8(const torch::Tensor& W, torch::Tensor Wq, torch::Tensor scale) {
  if (W.scalar_type() != torch::kBFloat16 || !W.device().is_cpu())
    fail("int8 decoding: the model must be bf16 on the CPU");
  if (W.dim() != 2 || Wq.scalar_type() != torch::kInt8 || Wq.sizes() != W.sizes() ||
      scale.scalar_type() != torch::kFloat || scale.dim() != 1 || scale.size(0) != W.size(0))
    fail("int8 decoding: weights {} need int8 weights of that shape and float [{}] scales", shape_string(W.sizes().vec()),
         W.size(0));
  Wq = Wq.contiguous();
  auto row_sum = torch::empty({Wq.size(0)}, torch::kInt);
  int8_row_sums(Wq.data_ptr<int8_t>(), Wq.size(0), Wq.size(1), row_sum.data_ptr<int32_t>());
  std::unique_lock lock(mutex_);
  for (auto it = int8_.begin(); it != int8_.end();) it = it->second.weight.expired() ? int8_.erase(it) : std::next(it);
  int8_.insert_or_assign(W.unsafeGetTensorImpl(),
                         Entry{c10::weak_intrusive_ptr<c10::TensorImpl, c10::UndefinedTensorImpl>(W.getIntrusivePtr()),
                               Int8DecodeWeights{std::move(Wq), scale.contiguous(), std::move(row_sum)}});
}

const Int8DecodeWeights* DecodeState::int8_of(const torch::Tensor& W) const {
  std::shared_lock lock(mutex_);
  auto it = int8_.find(W.unsafeGetTensorImpl());
  return it != int8_.end() && !it->second.weight.expired() ? &it->second.w : nullptr;
}

int64_t DecodeState::int8_count() const {
  std::shared_lock lock(mutex_);
  return int64_t(int8_.size());
}

namespace {

void parallel_rows8(int64_t rows, void* ctx, void (*body)(void*, int64_t, int64_t)) {
  split_rows_parallel(rows, at::get_num_threads(), 8, ctx, body);
}
void parallel_rows1(int64_t rows, void* ctx, void (*body)(void*, int64_t, int64_t)) {
  split_rows_parallel(rows, at::get_num_threads(), 1, ctx, body);
}
void this_thread(int64_t rows, void* ctx, void (*body)(void*, int64_t, int64_t)) { body(ctx, 0, rows); }

// Both operands bf16 on the CPU, no autograd (training's autocast keeps LibTorch's own
// casts), and this state widens. [O(1)]
bool widen_applies(const DecodeState& s, const torch::Tensor& a, const torch::Tensor& b) {
  return a.scalar_type() == torch::kBFloat16 && b.scalar_type() == torch::kBFloat16 && a.device().is_cpu() &&
         !torch::GradMode::is_enabled() && s.options.bf16_widened();
}

// The GEMV kernels apply: CPU, a vector kernel for the dtype on the active ISA, contiguous,
// no autograd, at most kDecodeBatchRows rows (more go to LibTorch's GEMM).
bool fast_gemv_applies(const DecodeState& s, const torch::nn::Linear& lin, const torch::Tensor& x) {
  const auto& W = lin->weight;
  if (!s.options.fast_gemv || !x.device().is_cpu() || x.dim() == 0 || x.size(-1) != W.size(1) || x.numel() == 0 ||
      x.numel() / W.size(1) > kDecodeBatchRows || !W.is_contiguous() || !x.is_contiguous() ||
      x.scalar_type() != W.scalar_type() || torch::GradMode::is_enabled())
    return false;
  return (W.scalar_type() == torch::kBFloat16 && gemv_available_bf16()) ||
         (W.scalar_type() == torch::kFloat && gemv_available_fp32());
}

}  // namespace

RowSplitter kernel_splitter(const DecodeState& s, int64_t bytes, int64_t align) {
  if (bytes < s.options.parallel_min_bytes) return this_thread;
  return align == 8 ? parallel_rows8 : parallel_rows1;
}

torch::Tensor linear_forward(const DecodeState& s, torch::nn::Linear& lin, const torch::Tensor& x) {
  const auto& W = lin->weight;
  if (!widen_applies(s, x, W)) return lin->forward(x);
  const bool has_bias = lin->bias.defined() && lin->bias.numel() > 0;
  // one layer's weights widened at a time: a transient fp32 copy, never the whole model
  return torch::linear(x.to(torch::kFloat), W.to(torch::kFloat), has_bias ? lin->bias.to(torch::kFloat) : torch::Tensor())
      .to(x.scalar_type());
}

torch::Tensor matmul_bf16(const DecodeState& s, const torch::Tensor& a, const torch::Tensor& b) {
  if (!widen_applies(s, a, b)) return torch::matmul(a, b);
  return torch::matmul(a.to(torch::kFloat), b.to(torch::kFloat)).to(torch::kBFloat16);
}

std::vector<torch::Tensor> decode_linears(const DecodeState& s, std::initializer_list<torch::nn::Linear*> lins,
                                          const torch::Tensor& x) {
  std::vector<torch::Tensor> out;
  bool fast = true;
  for (auto* l : lins) fast = fast && fast_gemv_applies(s, *l, x);
  if (!fast) {
    for (auto* l : lins) out.push_back(linear_forward(s, *l, x));
    return out;
  }
  std::vector<const Int8DecodeWeights*> q8;
  for (auto* l : lins) q8.push_back(x.scalar_type() == torch::kBFloat16 ? s.int8_of((*l)->weight) : nullptr);
  const int64_t n = x.numel() / x.size(-1);
  if (std::all_of(q8.begin(), q8.end(), [](const Int8DecodeWeights* q) { return q != nullptr; })) {
    std::vector<GemvInt8Part> parts;
    int64_t bytes = 0;
    for (size_t i = 0; i < q8.size(); ++i) {
      auto& lin = *lins.begin()[i];
      const bool has_bias = lin->bias.defined() && lin->bias.numel() > 0;
      auto shape = x.sizes().vec();
      shape.back() = lin->weight.size(0);
      out.push_back(torch::empty(shape, x.options()));
      parts.push_back({q8[i]->Wq.data_ptr<int8_t>(), q8[i]->scale.data_ptr<float>(), q8[i]->row_sum.data_ptr<int32_t>(),
                       has_bias ? lin->bias.data_ptr() : nullptr, out.back().data_ptr(), lin->weight.size(0)});
      bytes += q8[i]->Wq.numel();
    }
    gemv_int8_parts(parts.data(), int(parts.size()), reinterpret_cast<const uint16_t*>(x.data_ptr()), x.size(-1),
                    kernel_splitter(s, bytes, 8), n);
    return out;
  }
  std::vector<GemvPart> parts;
  int64_t bytes = 0;
  for (auto* l : lins) {
    const auto& W = (*l)->weight;
    bytes += W.numel() * int64_t(W.element_size());
    const bool has_bias = (*l)->bias.defined() && (*l)->bias.numel() > 0;
    auto shape = x.sizes().vec();
    shape.back() = W.size(0);
    out.push_back(torch::empty(shape, x.options()));
    parts.push_back({W.data_ptr(), has_bias ? (*l)->bias.data_ptr() : nullptr, out.back().data_ptr(), W.size(0)});
  }
  gemv_parts(parts.data(), int(parts.size()), x.data_ptr(), x.size(-1), x.scalar_type() == torch::kBFloat16,
             kernel_splitter(s, bytes, 8), n);
  return out;
}

torch::Tensor decode_linear(const DecodeState& s, torch::nn::Linear& lin, const torch::Tensor& x) {
  return decode_linears(s, {&lin}, x)[0];
}

}  // namespace treemesh
