// The sampler chain (model/sampler.hpp, no LibTorch): the EOS rule, top-k, temperature and
// its schedule, the presets, and the chains generation builds once per run.
#include <gtest/gtest.h>

#include "treemesh/error.hpp"
#include "treemesh/model/sampler.hpp"

namespace treemesh {
namespace {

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
  // a tiny temperature makes sampling greedy; the temperature comes with each draw
  SamplerChain cold;
  cold.transforms = {divide_by_temperature()};
  for (int i = 0; i < 50; ++i) EXPECT_EQ(cold.sample({0.f, 1.f, 0.9f}, rng, {.temperature = 1e-3, .forbid = {}}), 1);
  EXPECT_THROW(cold.sample({0.f, 1.f}, rng, {.temperature = 0, .forbid = {}}), Error);
}

TEST(ModelSampler, ChainsBuiltOnceReadEachDrawsContext) {
  Rng rng(7);
  const int eos = 3;
  SamplerChain z = z_chain(SamplingParams{}, eos, -999.f);
  // class 1 is forbidden at this draw, EOS is not the argmax: neither is ever drawn
  for (int i = 0; i < 200; ++i) {
    int s = z.sample({0.f, 5.f, 4.f, 2.f}, rng, {.forbid = {1}});
    EXPECT_TRUE(s == 0 || s == 2) << s;
  }
  // the same chain with an EOS bias that makes EOS the argmax: EOS
  EXPECT_EQ(z.sample({0.f, 5.f, 4.f, 2.f}, rng, {.eos_bias = 3.0, .forbid = {1}}), eos);
  // greedy: the forbidden classes, then argmax, whatever the temperature
  SamplingParams g;
  g.greedy = true;
  EXPECT_EQ(z_chain(g, eos, -999.f).sample({0.f, 5.f, 4.f, 2.f}, rng, {.temperature = 100, .forbid = {1}}), 2);
  // greedy keeps the EOS bias (the reference's n_eos): EOS once bias + logit is the argmax
  EXPECT_EQ(z_chain(g, eos, -999.f).sample({0.f, 5.f, 4.f, 3.8f}, rng, {.eos_bias = 0.25, .forbid = {1}}), eos);
  EXPECT_EQ(z_chain(g, eos, -999.f).sample({0.f, 5.f, 4.f, 3.8f}, rng, {.eos_bias = 0.0, .forbid = {1}}), 2);
  EXPECT_EQ(coordinate_chain(g).sample({0.f, 5.f, 4.f, 2.f}, rng, {.temperature = 100, .forbid = {}}), 1);
  // top-k 1: y and x draw the argmax
  SamplingParams k1;
  k1.top_k = 1;
  for (int i = 0; i < 50; ++i) EXPECT_EQ(coordinate_chain(k1).sample({0.f, 1.f, 3.f, 2.f}, rng), 2);
}

TEST(ModelSampler, TemperatureScheduleAndPresets) {
  // the reference code's schedule, by the stack size after the pop
  SamplingParams d;
  EXPECT_DOUBLE_EQ(d.temperature.start, 1.0);
  EXPECT_DOUBLE_EQ(d.temperature.at_pop(9), 0.7);
  EXPECT_DOUBLE_EQ(d.temperature.at_pop(10), 0.5);
  EXPECT_DOUBLE_EQ(d.temperature.at_pop(99), 0.5);
  EXPECT_DOUBLE_EQ(d.temperature.at_pop(100), 0.2);
  EXPECT_EQ(d.top_k, 10);
  // the paper's
  SamplingParams p = SamplingParams::paper();
  EXPECT_EQ(p.top_k, 5);
  EXPECT_DOUBLE_EQ(p.temperature.at_pop(9), 1.0);
  EXPECT_DOUBLE_EQ(p.temperature.at_pop(29), 0.4);
  EXPECT_DOUBLE_EQ(p.temperature.at_pop(30), 0.2);
  EXPECT_DOUBLE_EQ(p.eos_bias_per_component, d.eos_bias_per_component);
  // --temperature: one value everywhere
  auto t = TemperatureSchedule::constant(0.3);
  EXPECT_DOUBLE_EQ(t.start, 0.3);
  EXPECT_DOUBLE_EQ(t.at_pop(0), 0.3);
  EXPECT_DOUBLE_EQ(t.at_pop(1000), 0.3);
  EXPECT_NO_THROW(d.validate());
  d.top_k = -1;
  EXPECT_THROW(d.validate(), Error);
  p.temperature = TemperatureSchedule::constant(0);
  EXPECT_THROW(p.validate(), Error);
}

}  // namespace
}  // namespace treemesh
