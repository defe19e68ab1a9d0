// Garbage model files and mismatched configs are refused with a clear message.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "model_test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/ckpt/state_dict_layout.hpp"
#include "treemesh/ckpt/weights_file.hpp"
#include "treemesh/ckpt/weights_source.hpp"
#include "treemesh/nn/model_weights.hpp"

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
  const ModelConfig c = model_preset("tiny");
  TreeMeshGPT m(c);
  auto file = layout_of(*m);
  file.erase(file.begin());                                       // sos_emb missing
  file.push_back({"module.extra", {3}});                           // unexpected
  for (auto& e : file)
    if (e.name == "pc_adapter.weight") e.shape = {7, 7};           // wrong shape
  auto msg = error_of([&] { require_state_dict(file, c, "f.pt"); });
  EXPECT_NE(msg.find("1 missing (sos_emb)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("1 unexpected (module.extra)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("pc_adapter.weight: expected [128, 32] got [7, 7]"), std::string::npos) << msg;
  EXPECT_NO_THROW(require_state_dict(layout_of(*m), c, "f.pt"));
}

TEST(ModelWeights, InferConfigFromABuiltModel) {
  for (auto name : {"tiny", "small", "paper-9bit"}) {
    ModelConfig c = model_preset(name);
    c.width = 64; c.point_width = 32; c.latent_queries = 16;  // small to build; shapes scale
    TreeMeshGPT m(c);
    ModelConfig got = infer_model_config(layout_of(*m), c.heads);
    got.input_points = c.input_points;
    EXPECT_EQ(got, c) << name;
  }
  EXPECT_NE(error_of([] { infer_model_config({}); }).find("no 'sos_emb'"), std::string::npos);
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

// The point latents and the z logits over the prefix for a fixed cloud: every weight of the
// encoder (the PointEmbed basis included) and the heads takes part.
torch::Tensor outputs(TreeMeshGPTImpl& m) {
  torch::NoGradGuard g;
  torch::manual_seed(3);
  auto points = torch::rand({1, 64, 3}) - 0.5;
  auto latents = m.encode_points(points);
  return torch::cat({latents.flatten(), m.logits_z(m.prefix_from_latents(latents)).flatten()});
}

TEST(ModelWeights, ReferenceCheckpointConvertsToTmwWithSameOutputs) {
  auto ref = load_model(test::model_fixture("tiny_reference.pt"));
  std::string path = ::testing::TempDir() + "/tiny_converted.tmw";
  save_model(*ref.model, path);
  auto tmw = load_model(path);
  EXPECT_EQ(tmw.config, ref.config);
  const auto a = outputs(*ref.model), b = outputs(*tmw.model);
  EXPECT_GT(a.numel(), 1000);
  EXPECT_TRUE(torch::equal(a, b));
  // A weight changed on the way would show: the same outputs are not a constant.
  tmw.model->pc_adapter->bias.data().add_(1e-3);
  EXPECT_FALSE(torch::equal(a, outputs(*tmw.model)));
  std::remove(path.c_str());
}

// The PointEmbed basis is a fixed function of nothing: every writer stores it in fp32 and
// every loader keeps the exact values, also from a file that stored it narrowed (the bundled
// model of treemesh 0.1 stored 402.0 for pi * 2^7 = 402.124).
TEST(ModelWeights, PointEmbedBasisIsExactThroughEveryWriterAndLoader) {
  const auto exact = torch::from_blob(point_embed_basis().data(), {3, 24}).clone();
  auto basis_of = [](const LoadedModel& l) { return l.model->pc_encoder->point_embed->basis; };
  // export as bf16: weights narrowed, basis fp32 and exact
  torch::manual_seed(4);
  TreeMeshGPT m(model_preset("tiny"));
  const std::string bf16 = ::testing::TempDir() + "/basis_bf16.tmw";
  save_model(*m, bf16, {}, DType::BFloat16);
  {
    auto src = WeightsSource::open(bf16);
    EXPECT_EQ(src.find(kPointEmbedBasisKey)->dtype, DType::Float32);
    EXPECT_EQ(src.find("sos_emb")->dtype, DType::BFloat16);
  }
  EXPECT_TRUE(torch::equal(basis_of(load_model(bf16)), exact));
  // a file whose basis was narrowed to bf16 (as treemesh 0.1 wrote): loads with the exact one
  const std::string old = ::testing::TempDir() + "/basis_narrowed.tmw";
  auto write_with_basis = [&](const std::string& path, const std::vector<float>& basis, DType as) {
    auto state = model_state(*m);
    std::vector<WeightsTensor> table;
    for (auto& [k, t] : state) table.push_back({k, k == kPointEmbedBasisKey ? as : DType::Float32, t.sizes().vec()});
    nlohmann::json cfg = {{"model_config", nlohmann::json::parse(config_to_json(m->config()))}};
    WeightsWriter w(path, cfg, table);
    for (auto& [k, t] : state) {
      if (k != kPointEmbedBasisKey) {
        w.write_next(t.contiguous().data_ptr(), size_t(t.numel()) * 4);
        continue;
      }
      std::vector<uint16_t> half(basis.size());
      for (size_t i = 0; i < basis.size(); ++i) half[i] = float_to_bfloat16(basis[i]);
      if (as == DType::BFloat16) w.write_next(half.data(), half.size() * 2);
      else w.write_next(basis.data(), basis.size() * 4);
    }
    w.finish();
  };
  write_with_basis(old, point_embed_basis(), DType::BFloat16);
  {
    auto src = WeightsSource::open(old);
    std::vector<float> stored(72);
    src.read_as(*src.find(kPointEmbedBasisKey), DType::Float32, stored.data(), stored.size() * 4);
    EXPECT_EQ(stored[7], 402.0f);  // what the narrowed file holds
  }
  auto loaded = load_model(old);
  EXPECT_TRUE(torch::equal(basis_of(loaded), exact));
  EXPECT_TRUE(torch::equal(outputs(*loaded.model), outputs(*m)));
  // a basis that is not the fixed one is refused, naming the entry
  std::vector<float> wrong = point_embed_basis();
  wrong[3] = 5.0f;
  const std::string bad = ::testing::TempDir() + "/basis_wrong.tmw";
  write_with_basis(bad, wrong, DType::Float32);
  const std::string msg = error_of([&] { load_model(bad); });
  EXPECT_NE(msg.find("pc_encoder.point_embed.basis [0, 3] is 5"), std::string::npos) << msg;
  for (const auto& p : {bf16, old, bad}) std::remove(p.c_str());
}

// The bundled model loads with the exact basis.
TEST(ModelWeights, BundledModelHasTheExactBasis) {
  const std::string bundled = treemesh::test::fixtures_dir() + "/../../models/default/model.tmw";
  const auto exact = torch::from_blob(point_embed_basis().data(), {3, 24}).clone();
  auto l = load_model(bundled);
  EXPECT_TRUE(torch::equal(l.model->pc_encoder->point_embed->basis, exact));
  auto src = WeightsSource::open(bundled);
  EXPECT_EQ(src.find(kPointEmbedBasisKey)->dtype, DType::Float32);
}

// The bundled model ships as safetensors beside model.tmw: the same config (stored in
// __metadata__, so no flags) and the same weights, parameter for parameter, in bf16 as loaded
// for generation.
TEST(ModelWeights, BundledSafetensorsIsTheSameModel) {
  const std::string dir = treemesh::test::fixtures_dir() + "/../../models/default/";
  LoadOptions o;
  o.dtype = torch::kBFloat16;
  auto a = load_model(dir + "model.tmw", o);
  auto b = load_model(dir + "model.safetensors", o);
  EXPECT_EQ(b.format, "safetensors");
  EXPECT_EQ(config_to_json(a.config), config_to_json(b.config));
  EXPECT_EQ(b.file_config.at("source_format"), "treemesh-tmw");
  auto pa = model_state(*a.model), pb = model_state(*b.model);
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i) {
    ASSERT_EQ(pa[i].first, pb[i].first);
    EXPECT_TRUE(torch::equal(pa[i].second, pb[i].second)) << pa[i].first;
  }
}

}  // namespace
}  // namespace treemesh
