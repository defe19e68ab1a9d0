// Loading the Python-made reference-layout checkpoint gives the fixture's logits and loss.
#include <gtest/gtest.h>

#include "model_test_util.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/nn/model_weights.hpp"

namespace treemesh {
namespace {

TEST(ModelParity, TinyReferenceCheckpointGivesFixtureLossAndLogits) {
  init_torch_threads();
  auto j = test::read_json(test::model_fixture("tiny_expected.json"));
  auto loaded = load_model(test::model_fixture("tiny_reference.pt"));
  EXPECT_EQ(loaded.format, "torch");
  EXPECT_EQ(int64_t(model_state(*loaded.model).size()), j["num_keys"].get<int64_t>());
  auto& c = loaded.config;
  EXPECT_EQ(c.width, j["config"]["width"].get<int64_t>());
  EXPECT_EQ(c.depth, j["config"]["depth"].get<int64_t>());
  EXPECT_EQ(c.heads, j["config"]["heads"].get<int64_t>());
  EXPECT_EQ(c.latent_queries, j["config"]["latent_queries"].get<int64_t>());

  auto ex = test::fixture_example(j);
  torch::NoGradGuard ng;
  auto batch = make_training_batch({&ex}, c.quant_bits);
  auto loss = training_forward(*loaded.model, batch);
  auto& L = j["loss"];
  EXPECT_NEAR(loss.z.item<double>(), L["z"].get<double>(), 1e-4);
  EXPECT_NEAR(loss.y.item<double>(), L["y"].get<double>(), 1e-4);
  EXPECT_NEAR(loss.x.item<double>(), L["x"].get<double>(), 1e-4);
  EXPECT_NEAR(loss.latent_l2.item<double>(), L["latent_l2"].get<double>(), 1e-4);
  EXPECT_NEAR(loss.total.item<double>(), L["total"].get<double>(), 1e-4);

  auto h = loss.hidden[0];
  auto fz = batch.force_z[0], fy = batch.force_y[0];
  auto lz = loaded.model->logits_z(h), ly = loaded.model->logits_y(h, fz), lx = loaded.model->logits_x(h, fz, fy);
  auto probes = j["probe_positions"];
  double worst = 0;
  for (size_t i = 0; i < probes.size(); ++i) {
    int64_t p = probes[i].get<int64_t>();
    for (auto [got, key] : {std::pair{lz, "logits_z"}, std::pair{ly, "logits_y"}, std::pair{lx, "logits_x"}}) {
      auto want = j[key][i].get<std::vector<float>>();
      auto row = got[p];
      ASSERT_EQ(row.size(0), int64_t(want.size()));
      for (size_t k = 0; k < want.size(); ++k) worst = std::max(worst, std::abs(row[k].item<double>() - want[k]));
    }
  }
  EXPECT_LT(worst, 1e-4);
}

TEST(ModelParity, Bf16LoadStaysClose) {
  init_torch_threads();
  auto j = test::read_json(test::model_fixture("tiny_expected.json"));
  LoadOptions o;
  o.dtype = torch::kBFloat16;
  auto loaded = load_model(test::model_fixture("tiny_reference.pt"), o);
  EXPECT_EQ(loaded.model->dtype_probe().scalar_type(), torch::kBFloat16);
  EXPECT_EQ(loaded.model->pc_encoder->point_embed->basis.scalar_type(), torch::kFloat);
  auto ex = test::fixture_example(j);
  torch::NoGradGuard ng;
  auto loss = training_forward(*loaded.model, make_training_batch({&ex}, 7));
  EXPECT_NEAR(loss.ce.item<double>(), j["loss"]["ce"].get<double>(), 0.1);
}

}  // namespace
}  // namespace treemesh
