// Step-by-step decoding with the KV cache equals one full forward, at every position.
#include <gtest/gtest.h>

#include "model_test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/model/treemeshgpt.hpp"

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
  // the prefix is independent of the sequence: prefix rows of the full forward equal a
  // prefix-only forward
  auto only = m->decoder->forward(prefix, P);
  auto with = m->decoder->forward(torch::cat({prefix, emb}, 1), P).narrow(1, 0, P);
  EXPECT_LT((only - with).abs().max().item<double>(), 1e-4);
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
}

}  // namespace
}  // namespace treemesh

namespace treemesh {
namespace {

TEST(ModelGemv, DecodeLinearMatchesTorchLinear) {
  torch::NoGradGuard ng;
  torch::manual_seed(4);
  for (auto [in, out] : {std::pair<int64_t, int64_t>{1024, 130}, {51, 7}, {96, 33}}) {
    torch::nn::Linear lin(in, out);
    auto x = torch::randn({1, 1, in});
    auto want = lin->forward(x);
    auto got = decode_linear(lin, x);
    EXPECT_EQ(got.sizes(), want.sizes());
    EXPECT_LT((got - want).abs().max().item<double>(), 1e-4) << in << "x" << out;
    lin->to(torch::kBFloat16);
    auto xb = x.to(torch::kBFloat16);
    auto wantb = lin->forward(xb).to(torch::kFloat);
    auto gotb = decode_linear(lin, xb).to(torch::kFloat);
    EXPECT_EQ(gotb.scalar_type(), torch::kFloat);
    // both accumulate in fp32 and round once to bf16: within a couple of bf16 ulps
    EXPECT_LT((gotb - wantb).abs().max().item<double>(), 0.02 * (1.0 + wantb.abs().max().item<double>())) << in;
  }
}

}  // namespace
}  // namespace treemesh
