// Garbage model files and mismatched configs are refused with a clear message.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "model_test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/model/model_weights.hpp"

namespace treemesh {
namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ModelWeights, GarbageFileIsRefused) {
  std::string path = ::testing::TempDir() + "/garbage_model.pt";
  {
    std::ofstream f(path, std::ios::binary);
    f << "this is not a checkpoint at all, just some bytes " << std::string(300, 'x');
  }
  auto msg = error_of([&] { load_model(path); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  EXPECT_FALSE(error_of([] { load_model("/nonexistent/model.pt"); }).empty());
  std::remove(path.c_str());
}

TEST(ModelWeights, MismatchedConfigIsRefused) {
  ModelConfig tiny = model_preset("tiny");
  LoadOptions o;
  o.expect = &tiny;
  auto msg = error_of([&] { load_model(test::model_fixture("tiny_reference.pt"), o); });
  EXPECT_NE(msg.find("does not match"), std::string::npos) << msg;
}

TEST(ModelWeights, LayoutCheckNamesMissingUnexpectedAndWrongShapeKeys) {
  TreeMeshGPT m(model_preset("tiny"));
  auto model = layout_of(*m);
  auto file = model;
  file.erase(file.begin());                                       // sos_emb missing
  file.push_back({"module.extra", {3}});                           // unexpected
  for (auto& [k, s] : file)
    if (k == "pc_adapter.weight") s = {7, 7};                      // wrong shape
  auto msg = error_of([&] { check_layout(file, model, "f.pt"); });
  EXPECT_NE(msg.find("1 missing: sos_emb"), std::string::npos) << msg;
  EXPECT_NE(msg.find("1 unexpected: module.extra"), std::string::npos) << msg;
  EXPECT_NE(msg.find("pc_adapter.weight [7, 7]"), std::string::npos) << msg;
  EXPECT_NO_THROW(check_layout(model, model, "f.pt"));
}

TEST(ModelWeights, InferConfigFromShapes) {
  for (auto name : {"tiny", "small", "paper-9bit"}) {
    ModelConfig c = model_preset(name);
    c.width = 64; c.point_width = 32; c.latent_queries = 16;  // small to build; shapes scale
    TreeMeshGPT m(c);
    auto got = infer_config(layout_of(*m), "x");
    EXPECT_EQ(got.width, c.width);
    EXPECT_EQ(got.depth, c.depth);
    EXPECT_EQ(got.heads, c.heads);
    EXPECT_EQ(got.quant_bits, c.quant_bits);
    EXPECT_EQ(got.latent_dim, c.latent_dim);
  }
  EXPECT_NE(error_of([] { infer_config({}, "x.pt"); }).find("missing sos_emb"), std::string::npos);
}

}  // namespace
}  // namespace treemesh

namespace treemesh {
namespace {

TEST(ModelWeights, TmwRoundTripKeepsWeightsAndExactConfig) {
  auto cfg = model_preset("tiny");
  cfg.heads = 4;          // not inferable from shapes: must come back from the stored config
  cfg.head_dim = 16;
  cfg.latent_queries = 16;
  torch::manual_seed(9);
  TreeMeshGPT m(cfg);
  std::string path = ::testing::TempDir() + "/model_roundtrip.tmw";
  save_model(*m, path, {{"step", 17}});
  auto back = load_model(path);
  EXPECT_EQ(back.format, "tmw");
  EXPECT_EQ(back.config, cfg);
  EXPECT_EQ(back.file_config["step"].get<int>(), 17);
  auto a = model_state(*m), b = model_state(*back.model);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].first, b[i].first);
    EXPECT_TRUE(torch::equal(a[i].second, b[i].second)) << a[i].first;
  }
  // bf16 file: half the size, loads as fp32 within bf16 rounding
  m->to_dtype(torch::kBFloat16);
  std::string path16 = ::testing::TempDir() + "/model_roundtrip_bf16.tmw";
  save_model(*m, path16);
  auto back16 = load_model(path16);
  EXPECT_EQ(back16.model->dtype_probe().scalar_type(), torch::kFloat);
  EXPECT_TRUE(torch::allclose(back16.model->sos_emb, m->sos_emb.to(torch::kFloat)));
  ModelConfig other = cfg;
  other.depth = 3;
  LoadOptions o;
  o.expect = &other;
  EXPECT_NE(error_of([&] { load_model(path, o); }).find("does not match"), std::string::npos);
  std::remove(path.c_str());
  std::remove(path16.c_str());
}

TEST(ModelWeights, ReferenceCheckpointConvertsToTmwWithSameOutputs) {
  auto ref = load_model(test::model_fixture("tiny_reference.pt"));
  std::string path = ::testing::TempDir() + "/tiny_converted.tmw";
  save_model(*ref.model, path);
  auto tmw = load_model(path);
  EXPECT_EQ(tmw.config, ref.config);
  for (auto& [k, t] : model_state(*tmw.model)) {
    auto want = ref.model->named_parameters(true).find(k);
    if (want) EXPECT_TRUE(torch::equal(*want, t)) << k;
  }
  std::remove(path.c_str());
}

}  // namespace
}  // namespace treemesh
