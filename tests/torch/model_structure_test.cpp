// The module tree gives the reference state-dict keys and shapes; config JSON round trip.
#include <gtest/gtest.h>

#include <map>

#include <ATen/autocast_mode.h>

#include "treemesh/error.hpp"
#include "treemesh/model/model_config.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/nn/treemeshgpt.hpp"

namespace treemesh {
namespace {

using Shapes = std::map<std::string, std::vector<int64_t>>;

// The reference layout written out from spec section 4 (independently of the module code).
Shapes expected_layout(const ModelConfig& c) {
  const int64_t D = c.width, C = c.point_width, I = c.inner_width(), Q = c.num_classes();
  Shapes s;
  s["sos_emb"] = {D};
  s["sos_emb_2"] = {C};
  s["fc_edges.weight"] = {D, 2 * C};
  s["fc_edges.bias"] = {D};
  s["fc_edges_2.weight"] = {D, 2 * C};
  s["fc_edges_2.bias"] = {D};
  for (int64_t i = 0; i < c.depth; ++i) {
    std::string a = "decoder.layers." + std::to_string(2 * i) + ".";
    std::string f = "decoder.layers." + std::to_string(2 * i + 1) + ".";
    s[a + "0.0.gamma"] = {D};
    s[a + "1.to_q.weight"] = {I, D};
    s[a + "1.to_k.weight"] = {I, D};
    s[a + "1.to_v.weight"] = {I, D};
    s[a + "1.to_out.weight"] = {D, I};
    s[f + "0.0.gamma"] = {D};
    s[f + "1.ff.0.proj.weight"] = {8 * D, D};
    s[f + "1.ff.0.proj.bias"] = {8 * D};
    s[f + "1.ff.2.weight"] = {D, 4 * D};
    s[f + "1.ff.2.bias"] = {D};
  }
  s["decoder.final_norm.gamma"] = {D};
  auto head = [&](const std::string& n, int64_t in, int64_t out) {
    s[n + ".0.weight"] = {D, in};
    s[n + ".0.bias"] = {D};
    s[n + ".2.weight"] = {D, D};
    s[n + ".2.bias"] = {D};
    s[n + ".4.weight"] = {out, D};
    s[n + ".4.bias"] = {out};
  };
  head("head_coord1", D, Q + 2);
  head("head_coord2", 2 * D, Q);
  head("head_coord3", 3 * D, Q);
  s["coord1_emb.weight"] = {Q, D};
  s["coord2_emb.weight"] = {Q, D};
  s["pc_adapter.weight"] = {D, c.latent_dim};
  s["pc_adapter.bias"] = {D};
  const std::string e = "pc_encoder.";
  s[e + "point_embed.basis"] = {3, 24};
  s[e + "point_embed.mlp.weight"] = {C, 51};
  s[e + "point_embed.mlp.bias"] = {C};
  s[e + "Q"] = {c.latent_queries, C};
  s[e + "cross_attend_blocks.0.norm.weight"] = {C};
  s[e + "cross_attend_blocks.0.norm.bias"] = {C};
  s[e + "cross_attend_blocks.0.norm_context.weight"] = {C};
  s[e + "cross_attend_blocks.0.norm_context.bias"] = {C};
  s[e + "cross_attend_blocks.0.fn.to_q.weight"] = {C, C};
  s[e + "cross_attend_blocks.0.fn.to_kv.weight"] = {2 * C, C};
  s[e + "cross_attend_blocks.0.fn.to_out.weight"] = {C, C};
  s[e + "cross_attend_blocks.0.fn.to_out.bias"] = {C};
  s[e + "cross_attend_blocks.1.norm.weight"] = {C};
  s[e + "cross_attend_blocks.1.norm.bias"] = {C};
  s[e + "cross_attend_blocks.1.fn.net.0.weight"] = {8 * C, C};
  s[e + "cross_attend_blocks.1.fn.net.0.bias"] = {8 * C};
  s[e + "cross_attend_blocks.1.fn.net.2.weight"] = {C, 4 * C};
  s[e + "cross_attend_blocks.1.fn.net.2.bias"] = {C};
  s[e + "to_latent.0.weight"] = {C};
  s[e + "to_latent.0.bias"] = {C};
  s[e + "to_latent.1.weight"] = {c.latent_dim, C};
  s[e + "to_latent.1.bias"] = {c.latent_dim};
  return s;
}

Shapes model_layout(TreeMeshGPTImpl& m) {
  Shapes s;
  for (auto& [k, t] : model_state(m)) s[k] = t.sizes().vec();
  return s;
}

TEST(ModelStructure, ReferenceKeysAtPaperDepthWithSmallWidths) {
  // paper-7bit depth and heads, narrow widths: same 291 keys, shapes by the same formulas
  ModelConfig c = model_preset("paper-7bit");
  c.width = 64; c.head_dim = 8; c.point_width = 32; c.latent_queries = 16; c.latent_dim = 8;
  TreeMeshGPT m(c);
  auto got = model_layout(*m);
  auto want = expected_layout(c);
  EXPECT_EQ(got.size(), 291u);
  for (auto& [k, shape] : want) {
    auto it = got.find(k);
    ASSERT_NE(it, got.end()) << "missing " << k;
    EXPECT_EQ(it->second, shape) << k;
  }
  for (auto& [k, shape] : got) EXPECT_TRUE(want.count(k)) << "unexpected " << k;
}

TEST(ModelStructure, PaperShapesAndParameterCount) {
  auto c = model_preset("paper-7bit");
  auto want = expected_layout(c);
  ASSERT_EQ(want.size(), 291u);
  int64_t n = 0;
  for (auto& [k, shape] : want) {
    if (k == "pc_encoder.point_embed.basis") continue;
    int64_t e = 1;
    for (auto d : shape) e *= d;
    n += e;
  }
  EXPECT_EQ(n, parameter_count(c));
  // the spec: about 420 M parameters, about 1.6 GiB in fp32
  EXPECT_GT(n, 400'000'000);
  EXPECT_LT(n, 440'000'000);
  EXPECT_EQ(want["head_coord1.4.weight"], (std::vector<int64_t>{130, 1024}));
  EXPECT_EQ(expected_layout(model_preset("paper-9bit"))["head_coord1.4.weight"], (std::vector<int64_t>{514, 1024}));
}

TEST(ModelStructure, PointEmbedBasisIsBlockDiagonalPowersOfTwoPi) {
  TreeMeshGPT m(model_preset("tiny"));
  auto check = [&](const char* when) {
    auto b = m->pc_encoder->point_embed->basis;
    ASSERT_EQ(b.scalar_type(), torch::kFloat) << when;
    for (int a = 0; a < 3; ++a)
      for (int j = 0; j < 24; ++j) {
        float want = (j / 8 == a) ? float(M_PI) * float(1 << (j % 8)) : 0.f;
        EXPECT_EQ(b[a][j].item<float>(), want) << when << " [" << a << ", " << j << "]";
      }
  };
  check("built");
  m->to_dtype(torch::kBFloat16);  // weights to bf16: the basis must not pass through bf16
  check("after to_dtype(bf16)");
  m->to_dtype(torch::kFloat);
  check("after to_dtype(fp32)");
}

// The training forward runs under bf16 autocast, which would turn the projection matmul into
// a bf16 one (the basis and the points rounded: up to 0.4 rad off at 201 rad); the features
// must be the fp32 ones generation computes.
TEST(ModelStructure, PointEmbedFeaturesAreFp32UnderAutocast) {
  TreeMeshGPT m(model_preset("tiny"));
  torch::NoGradGuard g;
  torch::manual_seed(5);
  auto xyz = torch::rand({2, 300, 3}) - 0.5;
  auto plain = m->pc_encoder->point_embed->features(xyz);
  torch::Tensor under, bf16_matmul;
  {
    AutocastScope autocast(true, torch::kCPU);
    under = m->pc_encoder->point_embed->features(xyz);
    bf16_matmul = torch::matmul(xyz, m->pc_encoder->point_embed->basis);  // what autocast does to it
  }
  EXPECT_EQ(under.scalar_type(), torch::kFloat);
  EXPECT_TRUE(torch::equal(plain, under));
  ASSERT_EQ(bf16_matmul.scalar_type(), torch::kBFloat16);  // the hazard is real
  auto exact = torch::matmul(xyz, m->pc_encoder->point_embed->basis);
  EXPECT_GT((bf16_matmul.to(torch::kFloat) - exact).abs().max().item<float>(), 0.05f);
}

// The one layout function (core) and the LibTorch modules agree, key by key and in order,
// and so do the parameter counts - on presets and on configs whose attention width differs
// from the decoder width (where a second, hand-kept layout once disagreed).
TEST(ModelStructure, ModulesBuildExactlyExpectedStateDict) {
  std::vector<ModelConfig> configs = {model_preset("tiny"), model_preset("small")};
  ModelConfig wide = model_preset("paper-7bit");  // I = 16 x 8 = 128 > D = 64
  wide.width = 64; wide.head_dim = 8; wide.point_width = 32; wide.latent_queries = 16; wide.latent_dim = 8;
  configs.push_back(wide);
  ModelConfig narrow = model_preset("tiny");  // I = 3 x 16 = 48 < D = 96, 5 bits
  narrow.width = 96; narrow.heads = 3; narrow.head_dim = 16; narrow.depth = 3; narrow.quant_bits = 5;
  configs.push_back(narrow);
  for (const ModelConfig& c : configs) {
    TreeMeshGPT m(c);
    // model_state lists parameters before buffers; state_dict() order is checked against
    // the Python fixture in the core tests, so compare by name here.
    Shapes want, got;
    for (const auto& e : expected_state_dict(c)) want[e.name] = e.shape;
    for (const auto& [k, t] : model_state(*m)) got[k] = t.sizes().vec();
    EXPECT_EQ(got.size(), model_state(*m).size()) << describe(c) << ": duplicate keys";
    EXPECT_EQ(got, want) << describe(c);
    int64_t params = 0;
    for (const auto& p : m->parameters()) params += p.numel();
    EXPECT_EQ(params, parameter_count(c)) << describe(c);
  }
}

}  // namespace
}  // namespace treemesh
