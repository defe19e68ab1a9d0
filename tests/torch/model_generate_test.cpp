// Generation: deterministic for a seed, valid output, sampler rules.
#include <gtest/gtest.h>

#include "treemesh/error.hpp"
#include "treemesh/model/generate.hpp"
#include "treemesh/model/sampler.hpp"

namespace treemesh {
namespace {

TreeMeshGPT small_random_model(uint64_t seed) {
  torch::manual_seed(seed);
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 32;
  cfg.depth = 2;
  TreeMeshGPT m(cfg);
  m->eval();
  return m;
}

TEST(ModelGenerate, FixedSeedIsDeterministicAndSeedsDiffer) {
  init_torch_threads();
  auto m = small_random_model(11);
  torch::manual_seed(2);
  auto points = torch::rand({256, 3}) - 0.5;
  GenerateOptions o;
  o.max_steps = 120;
  o.seed = 42;
  auto a = generate_mesh(*m, points, o);
  auto b = generate_mesh(*m, points, o);
  EXPECT_EQ(a.targets, b.targets);
  EXPECT_EQ(a.mesh.F, b.mesh.F);
  EXPECT_EQ(a.mesh.V, b.mesh.V);
  ASSERT_GE(a.targets.size(), 3u);
  // the first component cannot start with STOP/EOS
  EXPECT_GE(a.targets[0], 0);
  EXPECT_GE(a.targets[1], 0);
  o.seed = 43;
  auto c = generate_mesh(*m, points, o);
  EXPECT_NE(a.targets, c.targets);
  // every face refers to generated vertices; the output has no degenerate faces
  for (auto& f : a.mesh.F)
    for (int k = 0; k < 3; ++k) EXPECT_LT(size_t(f[k]), a.mesh.V.size());
  auto out = assemble_output(a.mesh);
  for (auto& f : out.F) {
    EXPECT_NE(f[0], f[1]);
    EXPECT_NE(f[1], f[2]);
    EXPECT_NE(f[0], f[2]);
  }
}

TEST(ModelGenerate, GreedyIsDeterministicAndInterruptStops) {
  auto m = small_random_model(12);
  auto points = torch::rand({128, 3}) - 0.5;
  GenerateOptions o;
  o.greedy = true;
  o.max_steps = 60;
  o.seed = 1;
  auto a = generate_mesh(*m, points, o);
  o.seed = 2;  // greedy ignores the seed
  auto b = generate_mesh(*m, points, o);
  EXPECT_EQ(a.targets, b.targets);
  std::atomic<bool> stop{true};
  o.interrupt = &stop;
  auto c = generate_mesh(*m, points, o);
  EXPECT_TRUE(c.interrupted);
  EXPECT_EQ(c.steps, 0);
}

TEST(ModelGenerate, MaxFacesStopsGeneration) {
  auto m = small_random_model(13);
  auto points = torch::rand({128, 3}) - 0.5;
  GenerateOptions o;
  o.max_faces = 3;
  o.max_steps = 400;
  auto r = generate_mesh(*m, points, o);
  if (r.stop_reason == "max-faces") EXPECT_EQ(r.mesh.F.size(), 3u);
  EXPECT_LE(r.mesh.F.size(), 3u);
}

TEST(ModelSampler, EosRuleTopKAndTemperature) {
  Rng rng(5);
  // EOS (index 3) is the argmax: chosen
  EXPECT_EQ(choose_eos_rule(3)({0.f, 1.f, 2.f, 5.f}, rng), 3);
  // EOS not the argmax: never drawn
  for (int i = 0; i < 200; ++i) EXPECT_NE(choose_eos_rule(3)({0.f, 4.f, 2.f, 3.9f}, rng), 3);
  // top-2 keeps the two largest
  SamplerChain c;
  c.transforms = {keep_top_k(2)};
  for (int i = 0; i < 200; ++i) {
    int s = c.sample({0.f, 3.f, 1.f, 2.9f}, rng);
    EXPECT_TRUE(s == 1 || s == 3);
  }
  // a tiny temperature makes sampling greedy
  SamplerChain cold;
  cold.transforms = {divide_by_temperature(1e-3)};
  for (int i = 0; i < 50; ++i) EXPECT_EQ(cold.sample({0.f, 1.f, 0.9f}, rng), 1);
  EXPECT_THROW(divide_by_temperature(0), Error);
  // reference temperature schedule
  EXPECT_DOUBLE_EQ(stack_temperature(9, false), 0.7);
  EXPECT_DOUBLE_EQ(stack_temperature(99, false), 0.5);
  EXPECT_DOUBLE_EQ(stack_temperature(100, false), 0.2);
  EXPECT_DOUBLE_EQ(stack_temperature(29, true), 0.4);
  EXPECT_DOUBLE_EQ(stack_temperature(30, true), 0.2);
}

}  // namespace
}  // namespace treemesh
