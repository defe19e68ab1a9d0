// The training forward with padding: a batch of two gives the token-weighted mean of the
// two examples' losses; bad targets are refused.
#include <gtest/gtest.h>

#include "model_test_util.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/error.hpp"

namespace treemesh {
namespace {

TEST(ModelTrainingForward, PaddedBatchMatchesSingleExamples) {
  init_torch_threads();
  auto j = test::read_json(test::model_fixture("tiny_expected.json"));
  auto a = test::fixture_example(j);
  auto b = test::shortened_example(a);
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

// The split attention (no masked block formed) gives the masked square's numbers (fp32):
// hidden states, loss and every gradient.
TEST(ModelTrainingForward, SplitAttentionMatchesTheMaskedSquare) {
  auto j = test::read_json(test::model_fixture("tiny_expected.json"));
  auto a = test::fixture_example(j);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 24;
  torch::manual_seed(11);
  TreeMeshGPT m(cfg);
  auto batch = make_training_batch({&a}, 7);
  {
    torch::NoGradGuard ng;
    auto x = torch::randn({2, 24 + 90, cfg.width});
    auto split = m->decoder->forward(x, 24), full = m->decoder->forward_full_mask(x, 24);
    EXPECT_LT((split - full).abs().max().item<double>(), 1e-4);
  }
  ForwardOptions full;
  full.attention = TrainingAttention::FullMask;
  auto grads = [&](const ForwardOptions& o, double* loss) {
    m->zero_grad();
    auto p = training_forward(*m, batch, o);
    p.total.backward();
    *loss = p.total.item<double>();
    std::vector<torch::Tensor> g;
    for (auto& q : m->parameters()) g.push_back(q.grad().clone());
    return g;
  };
  double l_split = 0, l_full = 0;
  auto g_split = grads({}, &l_split), g_full = grads(full, &l_full);
  EXPECT_NEAR(l_split, l_full, 1e-4);
  double worst = 0, scale = 0;
  for (size_t i = 0; i < g_split.size(); ++i) {
    worst = std::max(worst, (g_split[i] - g_full[i]).abs().max().item<double>());
    scale = std::max(scale, g_full[i].abs().max().item<double>());
  }
  EXPECT_LT(worst, 1e-4 * std::max(1.0, scale));
}

// Point-cloud inputs: rolling two copies of one example changes nothing, rolling two
// different clouds changes the loss, zero latents give latent_l2 = 0; the by-kind sums add
// up to the loss.
TEST(ModelTrainingForward, CloudInputsAndTargetKindSums) {
  auto j = test::read_json(test::model_fixture("tiny_expected.json"));
  auto a = test::fixture_example(j);
  auto b = a;
  for (auto& p : b.points) std::swap(p[0], p[2]);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 16;
  torch::manual_seed(12);
  TreeMeshGPT m(cfg);
  torch::NoGradGuard ng;
  ForwardOptions rolled, zero;
  rolled.cloud = CloudInput::Rolled;
  zero.cloud = CloudInput::Zero;
  auto same = make_training_batch({&a, &a}, 7), diff = make_training_batch({&a, &b}, 7);
  EXPECT_NEAR(training_forward(*m, same, rolled).ce.item<double>(), training_forward(*m, same).ce.item<double>(), 1e-6);
  // rolled: example 0 reads example 1's cloud and 1 reads 0's, as if the clouds were swapped
  auto a_on_b = a, b_on_a = b;
  a_on_b.points = b.points, b_on_a.points = a.points;
  auto swapped = make_training_batch({&a_on_b, &b_on_a}, 7);
  auto h_rolled = training_forward(*m, diff, rolled).hidden, h_swapped = training_forward(*m, swapped).hidden;
  EXPECT_LT((h_rolled - h_swapped).abs().max().item<double>(), 1e-5);
  EXPECT_GT((h_rolled - training_forward(*m, diff).hidden).abs().max().item<double>(), 1e-5);
  auto z = training_forward(*m, diff, zero);
  EXPECT_EQ(z.latent_l2.item<double>(), 0.0);
  EXPECT_THROW(training_forward(*m, make_training_batch({&a}, 7), rolled), Error);

  auto own = training_forward(*m, diff);
  TargetKindSums sums;
  sums.add(own, diff);
  double n = 0, zs = 0, ys = 0;
  for (int k = 0; k < kTargetKinds; ++k) n += sums.count[k], zs += sums.z[k], ys += sums.y[k];
  EXPECT_EQ(int64_t(n), own.positions);
  EXPECT_NEAR(zs / n, own.z.item<double>(), 1e-4);
  EXPECT_NEAR(ys / double(own.vertex_positions), own.y.item<double>(), 1e-4);
  EXPECT_EQ(sums.y[int(TargetKind::Stop)], 0.0);  // STOP has no vertex to place
  EXPECT_GT(sums.count[int(TargetKind::Copy)], 0.0);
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
