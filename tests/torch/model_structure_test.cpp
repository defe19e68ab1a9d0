// The module tree gives the reference state-dict keys and shapes; config JSON round trip.
#include <gtest/gtest.h>

#include <map>

#include "treemesh/error.hpp"
#include "treemesh/model/model_config.hpp"
#include "treemesh/model/treemeshgpt.hpp"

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
  auto b = m->pc_encoder->point_embed->basis;
  for (int a = 0; a < 3; ++a)
    for (int j = 0; j < 24; ++j) {
      float want = (j / 8 == a) ? float(M_PI) * float(1 << (j % 8)) : 0.f;
      EXPECT_FLOAT_EQ(b[a][j].item<float>(), want);
    }
}

TEST(ModelConfigJson, RoundTripAndErrors) {
  for (auto& name : model_preset_names()) {
    auto c = model_preset(name);
    EXPECT_EQ(config_from_json(config_to_json(c), "t"), c) << name;
  }
  EXPECT_THROW(model_preset("huge"), Error);
  EXPECT_THROW(config_from_json("[1,2]", "x.json"), Error);
  EXPECT_THROW(config_from_json("{\"width\": \"big\"}", "x.json"), Error);
  EXPECT_THROW(config_from_json("{\"quant_bits\": 3}", "x.json"), Error);
  try {
    config_from_json("{\"depth\": 0}", "x.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("x.json"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("depth"), std::string::npos);
  }
}

}  // namespace
}  // namespace treemesh
