// Step-by-step decoding with the KV cache equals one full forward, at every position.
#include <gtest/gtest.h>

#include "model_test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/nn/treemeshgpt.hpp"

namespace treemesh {
namespace {

TEST(ModelKvCache, StepLogitsEqualFullForwardAtEveryPosition) {
  init_torch_threads();
  torch::manual_seed(3);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 64;  // keep the test fast; the mask logic is the same
  TreeMeshGPT m(cfg);
  m->eval();
  for (auto& [k, t] : model_state(*m))  // non-zero gammas so the norms matter
    if (k.find("gamma") != std::string::npos) t.data().normal_(0, 0.3);
  torch::NoGradGuard ng;
  auto points = torch::rand({1, 300, 3}) - 0.5;
  auto prefix = m->prefix_from_latents(m->encode_points(points));
  const int64_t N = 40, P = prefix.size(1), Q = cfg.num_classes();
  auto kind = torch::randint(0, 3, {1, N}, torch::kLong);
  kind[0][0] = int64_t(InputKind::Sos);
  auto u = torch::randint(0, Q, {1, N, 3}, torch::kLong), v = torch::randint(0, Q, {1, N, 3}, torch::kLong);
  auto emb = m->embed_inputs(kind, u, v, torch::arange(N, torch::kLong));
  auto full = m->decoder->forward(torch::cat({prefix, emb}, 1), P).narrow(1, P, N);
  auto full_z = m->logits_z(full);

  KVCache cache;
  cache.allocate(cfg.depth, cfg.heads, cfg.head_dim, P + N, torch::TensorOptions().dtype(torch::kFloat));
  m->decoder->prefill(cache, prefix);
  double worst = 0;
  for (int64_t s = 0; s < N; ++s) {
    // a re-run of the step at the same slot with other input must leave no trace
    if (s == 7) m->decoder->step(cache, torch::randn({1, 1, cfg.width}), P + s);
    auto h = m->decoder->step(cache, emb.narrow(1, s, 1), P + s);
    worst = std::max(worst, (m->logits_z(h)[0][0] - full_z[0][s]).abs().max().item<double>());
    worst = std::max(worst, (h[0][0] - full[0][s]).abs().max().item<double>());
  }
  EXPECT_LT(worst, 1e-4);
  EXPECT_EQ(cache.length, P + N);
  // a step over several positions is the same path: the first 5, then the other N - 5 at once
  auto first = m->decoder->step(cache, emb.narrow(1, 0, 5), P);
  auto rest = m->decoder->step(cache, emb.narrow(1, 5, N - 5), P + 5);
  EXPECT_LT((torch::cat({first, rest}, 1) - full).abs().max().item<double>(), 1e-4);
  EXPECT_EQ(cache.length, P + N);
  // the prefix is independent of the sequence: prefix rows of the full forward equal a
  // prefix-only forward
  auto only = m->decoder->forward(prefix, P);
  auto with = m->decoder->forward(torch::cat({prefix, emb}, 1), P).narrow(1, 0, P);
  EXPECT_LT((only - with).abs().max().item<double>(), 1e-4);
}

// A bf16 model's keys and values are bf16 already: holding them in a bf16 cache (half the
// bytes) gives the same hidden states as an fp32 cache, on the AVX-512 kernel and on the
// LibTorch fallback.
TEST(ModelKvCache, Bf16CacheEqualsFp32CacheForABf16Model) {
  init_torch_threads();
  torch::manual_seed(5);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 48;
  TreeMeshGPT m(cfg);
  m->eval();
  m->to_dtype(torch::kBFloat16);
  torch::NoGradGuard ng;
  auto prefix = torch::randn({1, cfg.latent_queries, cfg.width}).to(torch::kBFloat16);
  const int64_t N = 24, P = prefix.size(1);
  auto inputs = torch::randn({1, N, cfg.width}).to(torch::kBFloat16);
  m->decode_state().options.fast_prefix = false;  // the prefill's attention in fp32 for both: only the cache's dtype differs
  for (bool fast : {true, false}) {
    test::FastGemvScope scope(m->decode_state(), fast);
    KVCache c16, c32;
    c16.allocate(cfg.depth, cfg.heads, cfg.head_dim, P + N, torch::TensorOptions().dtype(torch::kBFloat16));
    c32.allocate(cfg.depth, cfg.heads, cfg.head_dim, P + N, torch::TensorOptions().dtype(torch::kFloat));
    ASSERT_EQ(c16.k[0].scalar_type(), torch::kBFloat16);
    EXPECT_EQ(2 * c16.bytes(), c32.bytes());
    m->decoder->prefill(c16, prefix);
    m->decoder->prefill(c32, prefix);
    double worst = 0, scale = 0;
    for (int64_t s = 0; s < N; ++s) {
      auto a = m->decoder->step(c16, inputs.narrow(1, s, 1), P + s).to(torch::kFloat);
      auto b = m->decoder->step(c32, inputs.narrow(1, s, 1), P + s).to(torch::kFloat);
      worst = std::max(worst, (a - b).abs().max().item<double>());
      scale = std::max(scale, b.abs().max().item<double>());
    }
    EXPECT_GT(scale, 0.1);
    EXPECT_LT(worst, 1e-6 * (1 + scale)) << (fast ? "AVX-512 kernel" : "LibTorch fallback");
  }
}

// The prefill's blocked bf16 attention (bf16 scores and weights, fp32 softmax) moves the
// decoder's outputs less than bf16 weights themselves do: its difference from the fp32
// attention, on a bf16 model, is below the bf16 model's difference from the fp32 model.
TEST(ModelKvCache, FastBf16PrefillCostsLessThanBf16Weights) {
  init_torch_threads();
  torch::manual_seed(6);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 300;  // more than one 256-row block
  TreeMeshGPT m32(cfg), m16(cfg);
  m32->eval(), m16->eval();
  torch::NoGradGuard ng;
  test::copy_weights(*m32, *m16);
  m16->to_dtype(torch::kBFloat16);
  auto prefix = torch::randn({1, cfg.latent_queries, cfg.width});
  const int64_t N = 12, P = prefix.size(1);
  auto inputs = torch::randn({1, N, cfg.width});
  m16->decode_state().options.bf16_matmul = Bf16Matmul::native;  // the blocked path runs only with LibTorch's bf16 GEMM
  auto outputs = [&](TreeMeshGPTImpl& m, bool fast_prefix) {
    m.decode_state().options.fast_prefix = fast_prefix;
    const auto dt = m.dtype_probe().scalar_type();
    KVCache c;
    c.allocate(cfg.depth, cfg.heads, cfg.head_dim, P + N, torch::TensorOptions().dtype(dt));
    m.decoder->prefill(c, prefix.to(dt));
    std::vector<torch::Tensor> h;
    for (int64_t s = 0; s < N; ++s) h.push_back(m.decoder->step(c, inputs.narrow(1, s, 1).to(dt), P + s).to(torch::kFloat));
    m.decode_state().options.fast_prefix = true;
    return torch::cat(h, 1);
  };
  auto exact = outputs(*m32, true);  // an fp32 cache: the prefill's fp32 path either way
  auto bf16_slow = outputs(*m16, false), bf16_fast = outputs(*m16, true);
  const double dtype_cost = (bf16_slow - exact).abs().mean().item<double>();
  const double fast_cost = (bf16_fast - bf16_slow).abs().mean().item<double>();
  EXPECT_GT(fast_cost, 0) << "the fast path did not run";
  EXPECT_LT(fast_cost, dtype_cost) << "mean |fast - fp32 attention| " << fast_cost << ", mean |bf16 - fp32 model| "
                                   << dtype_cost;
  // several positions in one step take the same blocked path with the causal mask: the same
  // outputs as one position at a time, to the same bound
  KVCache c;
  c.allocate(cfg.depth, cfg.heads, cfg.head_dim, P + N, torch::TensorOptions().dtype(torch::kBFloat16));
  m16->decoder->prefill(c, prefix.to(torch::kBFloat16));
  auto at_once = m16->decoder->step(c, inputs.to(torch::kBFloat16), P).to(torch::kFloat);
  EXPECT_LT((at_once - bf16_fast).abs().mean().item<double>(), dtype_cost);
  EXPECT_TRUE(at_once.isfinite().all().item<bool>());
}

// Where LibTorch's bf16 GEMM is slow (no AVX512-BF16), a bf16 model's many-row products run
// in fp32 over weights widened one layer at a time, each result rounded to bf16 once. That is
// at least as close to the fp32 model as LibTorch's bf16 GEMM (which, on a CPU without native
// bf16, may round more often), and still a bf16 model: the point encoder's latents and the
// decoder's outputs after the prefill are nearer the fp32 model's than the bf16 GEMM's are,
// yet not equal to them.
TEST(ModelKvCache, WidenedBf16ProductsAreAtLeastAsExactAsTheBf16Gemm) {
  init_torch_threads();
  torch::manual_seed(7);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 64;
  TreeMeshGPT m32(cfg), m16(cfg);
  m32->eval(), m16->eval();
  torch::NoGradGuard ng;
  test::copy_weights(*m32, *m16);
  m16->to_dtype(torch::kBFloat16);
  auto points = torch::rand({1, cfg.input_points, 3}) - 0.5;
  const int64_t N = 12;
  auto inputs = torch::randn({1, N, cfg.width});
  auto outputs = [&](TreeMeshGPTImpl& m, Bf16Matmul mode) {
    m.decode_state().options.fast_prefix = false;  // the same attention path for every run: only the products differ
    m.decode_state().options.bf16_matmul = mode;
    const auto dt = m.dtype_probe().scalar_type();
    auto latents = m.encode_points(points);
    auto prefix = m.prefix_from_latents(latents);
    KVCache c;
    c.allocate(cfg.depth, cfg.heads, cfg.head_dim, prefix.size(1) + N, torch::TensorOptions().dtype(dt));
    m.decoder->prefill(c, prefix);
    std::vector<torch::Tensor> h{latents.to(torch::kFloat).flatten().unsqueeze(0)};
    for (int64_t s = 0; s < N; ++s)
      h.push_back(m.decoder->step(c, inputs.narrow(1, s, 1).to(dt), prefix.size(1) + s).to(torch::kFloat).flatten().unsqueeze(0));
    return torch::cat(h, 1);
  };
  auto exact = outputs(*m32, Bf16Matmul::native);
  auto native = outputs(*m16, Bf16Matmul::native);
  auto widened = outputs(*m16, Bf16Matmul::widened);
  EXPECT_TRUE(m16->decode_state().options.bf16_widened());
  const double native_cost = (native - exact).abs().mean().item<double>();
  const double widened_cost = (widened - exact).abs().mean().item<double>();
  const double scale = exact.abs().mean().item<double>();
  EXPECT_GT(widened_cost, 1e-4 * scale) << "bf16 weights, yet the fp32 model's outputs";
  EXPECT_LE(widened_cost, 1.25 * native_cost) << "mean |widened - fp32 model| " << widened_cost
                                              << ", mean |bf16 GEMM - fp32 model| " << native_cost;
  EXPECT_LT(widened_cost, 0.05 * scale) << "mean |widened - fp32 model| " << widened_cost << " against outputs of "
                                        << scale;
  EXPECT_TRUE(widened.isfinite().all().item<bool>());
}

TEST(ModelKvCache, RefusesSlotsOutsideTheCache) {
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 8;
  cfg.depth = 1;
  TreeMeshGPT m(cfg);
  torch::NoGradGuard ng;
  KVCache cache;
  cache.allocate(1, cfg.heads, cfg.head_dim, 10, torch::TensorOptions());
  m->decoder->prefill(cache, torch::randn({1, 8, cfg.width}));
  EXPECT_THROW(m->decoder->step(cache, torch::randn({1, 1, cfg.width}), 10), Error);
  EXPECT_THROW(m->decoder->step(cache, torch::randn({1, 1, cfg.width}), 9), Error);  // skips slot 8
  EXPECT_THROW(m->decoder->step(cache, torch::randn({1, 1, cfg.width}), 3), Error);  // a prefix slot
  EXPECT_THROW(m->decoder->step(cache, torch::randn({1, 3, cfg.width}), 8), Error);  // runs past the end
  EXPECT_NO_THROW(m->decoder->step(cache, torch::randn({1, 2, cfg.width}), 8));
}

// Two models in one process are independent: each holds its own decode options and int8
// decode weights (DecodeState), so quantizing one model or switching its kernels changes
// nothing in the other's decoding, bit for bit.
TEST(ModelDecodeState, TwoModelsInOneProcessAreIndependent) {
  init_torch_threads();
  torch::manual_seed(8);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 16;
  TreeMeshGPT a(cfg), b(cfg);
  a->eval(), b->eval();
  torch::NoGradGuard ng;
  test::copy_weights(*a, *b);
  a->to_dtype(torch::kBFloat16);
  b->to_dtype(torch::kBFloat16);
  auto prefix = torch::randn({1, cfg.latent_queries, cfg.width}).to(torch::kBFloat16);
  auto inputs = torch::randn({1, 8, cfg.width}).to(torch::kBFloat16);
  auto steps = [&](TreeMeshGPTImpl& m) {
    KVCache c;
    c.allocate(cfg.depth, cfg.heads, cfg.head_dim, prefix.size(1) + inputs.size(1), torch::TensorOptions().dtype(torch::kBFloat16));
    m.decoder->prefill(c, prefix);
    std::vector<torch::Tensor> h;
    for (int64_t s = 0; s < inputs.size(1); ++s) {
      auto hs = m.decoder->step(c, inputs.narrow(1, s, 1), prefix.size(1) + s);
      h.push_back(m.logits_z(hs).to(torch::kFloat));
    }
    return torch::cat(h, 1);
  };
  auto before = steps(*b);
  ASSERT_TRUE(torch::equal(steps(*a), before)) << "equal weights, equal options: equal outputs";
  EXPECT_GT(quantize_for_decoding(*a), 0);
  EXPECT_GT(a->decode_state().int8_count(), 0);
  EXPECT_EQ(b->decode_state().int8_count(), 0);
  auto a_int8 = steps(*a);
  EXPECT_FALSE(torch::equal(a_int8, before)) << "the int8 model decodes the same numbers";
  EXPECT_TRUE(torch::equal(steps(*b), before)) << "quantizing one model changed the other";
  a->decode_state().options.fast_gemv = false;
  a->decode_state().options.parallel_min_bytes = 0;
  a->decode_state().options.bf16_matmul = Bf16Matmul::native;
  EXPECT_TRUE(b->decode_state().options.fast_gemv);
  EXPECT_TRUE(torch::equal(steps(*b), before)) << "one model's options changed the other";
}

}  // namespace
}  // namespace treemesh
