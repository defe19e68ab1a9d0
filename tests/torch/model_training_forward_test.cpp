// The training forward with padding: a batch of two gives the token-weighted mean of the
// two examples' losses; bad targets are refused.
#include <gtest/gtest.h>

#include "model_test_util.hpp"
#include "treemesh/error.hpp"

namespace treemesh {
namespace {

TEST(ModelTrainingForward, PaddedBatchMatchesSingleExamples) {
  init_torch_threads();
  auto j = test::read_json(test::model_fixture("tiny_expected.json"));
  auto a = test::fixture_example(j);
  auto b = a;
  b.sequence.inputs.resize(200);
  b.sequence.targets.resize(200);
  b.sequence.targets.back() = kEos;
  for (auto& p : b.points) p[0] *= 0.5f;
  torch::manual_seed(5);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 32;
  TreeMeshGPT m(cfg);
  torch::NoGradGuard ng;
  auto la = training_forward(*m, make_training_batch({&a}, 7));
  auto lb = training_forward(*m, make_training_batch({&b}, 7));
  auto lab = training_forward(*m, make_training_batch({&a, &b}, 7));
  auto wz = [&](const LossParts& x) { return x.z.item<double>() * double(x.positions); };
  EXPECT_NEAR(lab.z.item<double>(), (wz(la) + wz(lb)) / double(la.positions + lb.positions), 1e-4);
  auto wy = [&](const LossParts& x) { return x.y.item<double>() * double(x.vertex_positions); };
  EXPECT_NEAR(lab.y.item<double>(), (wy(la) + wy(lb)) / double(la.vertex_positions + lb.vertex_positions), 1e-4);
  EXPECT_NEAR(lab.latent_l2.item<double>(), 0.5 * (la.latent_l2.item<double>() + lb.latent_l2.item<double>()), 1e-4);
  EXPECT_NEAR(lab.total.item<double>(), lab.ce.item<double>() + 0.001 * lab.latent_l2.item<double>(), 1e-5);
  // a random model is near chance: ln(130) for z
  EXPECT_GT(la.z.item<double>(), 2.0);
}

TEST(ModelTrainingForward, GradientsReachEveryParameter) {
  auto j = test::read_json(test::model_fixture("tiny_expected.json"));
  auto a = test::fixture_example(j);
  a.sequence.inputs.resize(60);
  a.sequence.targets.resize(60);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 16;
  cfg.depth = 1;
  TreeMeshGPT m(cfg);
  auto loss = training_forward(*m, make_training_batch({&a}, 7));
  loss.total.backward();
  for (auto& p : m->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_GT(p.value().grad().abs().sum().item<double>(), 0.0) << p.key();
  }
}

TEST(ModelTrainingForward, OutOfRangeTargetIsRefused) {
  TrainingExample ex;
  ex.vertices = {{1, 2, 3}};
  ex.points = {{0.f, 0.f, 0.f}};
  ex.sequence.inputs = {{-1, -1}, {0, -1}};
  ex.sequence.targets = {0, 5};
  try {
    make_training_batch({&ex}, 7);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("position 1"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace treemesh
