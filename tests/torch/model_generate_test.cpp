// Generation: deterministic for a seed, valid output, sampler rules.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "treemesh/model/device.hpp"
#include "treemesh/error.hpp"
#include "treemesh/kernels/gemv.hpp"
#include "treemesh/model/generate.hpp"
#include "treemesh/model/sampler.hpp"
#include "core/test_util.hpp"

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
  o.sampling.greedy = true;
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
  const int64_t Q = m->config().num_classes();
  {  // STOP and EOS never drawn: every pop adds a vertex, so faces keep coming
    torch::NoGradGuard ng;
    auto& bias = m->head_coord1->ptr<torch::nn::LinearImpl>(4)->bias;
    bias[Q] = -1e4;
    bias[Q + 1] = -1e4;
  }
  auto points = torch::rand({128, 3}) - 0.5;
  GenerateOptions o;
  o.max_steps = 120;
  o.seed = 4;
  auto free_run = generate_mesh(*m, points, o);
  ASSERT_GT(free_run.mesh.F.size(), 3u) << "stopped by " << free_run.stop_reason;
  o.max_faces = 3;
  auto r = generate_mesh(*m, points, o);
  EXPECT_EQ(r.stop_reason, "max-faces");
  ASSERT_EQ(r.mesh.F.size(), 3u);
  // the same draws up to the limit
  EXPECT_EQ(r.mesh.F, std::vector<Face>(free_run.mesh.F.begin(), free_run.mesh.F.begin() + 3));
  EXPECT_LT(r.steps, free_run.steps);
}

// Several seeds decoded together: each sample is bit for bit the same seed decoded alone
// (targets, vertices, faces, steps, stop reason), in fp32, bf16 and int8, with samples that stop
// at different steps (EOS, max-steps) leaving the batch while the others go on.
TEST(ModelGenerate, BatchedSamplesAreBitIdenticalToEachSeedAlone) {
  init_torch_threads();
  for (const char* mode : {"fp32", "bf16", "int8"}) {
    const auto dtype = std::string(mode) == "fp32" ? torch::kFloat : torch::kBFloat16;
    auto m = small_random_model(31);
    {  // EOS near the top: these seeds end at different steps (fp32: 63, 64, 103 and 150)
      torch::NoGradGuard ng;
      m->head_coord1->ptr<torch::nn::LinearImpl>(4)->bias[m->config().num_classes() + 1] += 0.2;
    }
    m->to_dtype(dtype);
    if (std::string(mode) == "int8") {
      ASSERT_GT(quantize_for_decoding(*m), 0);
    }
    torch::manual_seed(3);
    auto points = torch::rand({256, 3}) - 0.5;
    GenerateOptions o;
    o.max_steps = 150;
    o.seed = 100;
    o.samples = 6;
    auto batch = generate_meshes(*m, points, o);
    ASSERT_EQ(batch.size(), 6u);
    std::set<int64_t> stop_steps;
    for (int64_t k = 0; k < o.samples; ++k) {
      GenerateOptions one = o;
      one.samples = 1;
      one.seed = o.seed + uint64_t(k);
      auto alone = generate_mesh(*m, points, one);
      const auto& b = batch[size_t(k)];
      EXPECT_EQ(b.targets, alone.targets) << "sample " << k << " " << mode;
      EXPECT_EQ(b.mesh.V, alone.mesh.V) << "sample " << k;
      EXPECT_EQ(b.mesh.F, alone.mesh.F) << "sample " << k;
      EXPECT_EQ(b.steps, alone.steps) << "sample " << k;
      EXPECT_EQ(b.stop_reason, alone.stop_reason) << "sample " << k;
      stop_steps.insert(b.steps);
    }
    EXPECT_GE(stop_steps.size(), 2u) << "the samples should stop at different steps";
  }
}

// --trace: one record per step, the accepted targets in order, the raw z logits' top k.
// The reference's re-sampling (a duplicate face with an empty stack decoded again on the
// cache) changes nothing before its first re-run, and each re-run takes one more cache slot.
TEST(ModelGenerate, TraceAndReferenceResampling) {
  auto m = small_random_model(15);  // greedy: a duplicate face with an empty stack at step 7
  torch::manual_seed(5);
  auto points = torch::rand({256, 3}) - 0.5;
  GenerateOptions o;
  o.max_steps = 400;
  o.sampling.greedy = true;
  std::vector<TraceStep> ours, theirs;
  o.trace = [&](const TraceStep& t) { ours.push_back(t); };
  auto a = generate_mesh(*m, points, o);
  ASSERT_EQ(int64_t(ours.size()), a.steps);
  for (size_t i = 0; i < ours.size(); ++i) {
    EXPECT_EQ(ours[i].step, int64_t(i));
    EXPECT_EQ(ours[i].target, a.targets[i]);
    EXPECT_EQ(ours[i].z_top.size(), size_t(o.sampling.top_k));
    EXPECT_GE(ours[i].z_top.front().second, ours[i].z_top.back().second);
  }
  o.reference_resampling = true;
  o.trace = [&](const TraceStep& t) { theirs.push_back(t); };
  auto b = generate_mesh(*m, points, o);
  size_t first = 0;
  while (first < ours.size() && ours[first].resamples == 0) ++first;
  ASSERT_LT(first, ours.size()) << "no duplicate face with an empty stack in 400 steps: pick another model seed";
  ASSERT_GT(theirs.size(), first);
  for (size_t i = 0; i < first; ++i) EXPECT_EQ(theirs[i].target, ours[i].target) << "step " << i;
  EXPECT_TRUE(theirs[first].rerun);
  int64_t reruns = 0;
  for (const TraceStep& t : theirs) {
    EXPECT_EQ(t.slot, m->config().latent_queries + t.step + reruns) << "step " << t.step;
    reruns += t.rerun;
  }
  EXPECT_GE(reruns, 1);
}

// The CLI's sampling options write into SamplingParams: --paper is top-k 5 wherever --top-k
// stands, --top-k changes the draws, and out-of-range values are refused before loading.
TEST(ModelGenerate, CliSamplingOptionsBindIntoTheParams) {
  const std::string dir = ::testing::TempDir() + "cli_sampling_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  auto generate = [&](const std::string& name, const std::string& extra) {
    const std::string cmd = treemesh::test::cli() + " generate " + treemesh::test::fixtures_dir() +
                            "/../../examples/objaverse_nut.obj -o " + dir + "/" + name +
                            ".obj --model random:tiny:5 --max-steps 90 --seed 3 -q " + extra + " > /dev/null 2>&1";
    return std::system(cmd.c_str());
  };
  auto read = [&](const std::string& name) {
    std::ifstream f(dir + "/" + name + ".obj");
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  };
  ASSERT_EQ(generate("paper", "--paper"), 0);
  ASSERT_EQ(generate("paper_k5_first", "--top-k 5 --paper"), 0);
  ASSERT_EQ(generate("paper_k10", "--paper --top-k 10"), 0);
  ASSERT_FALSE(read("paper").empty());
  EXPECT_EQ(read("paper"), read("paper_k5_first"));
  EXPECT_NE(read("paper"), read("paper_k10"));
  ASSERT_EQ(generate("t1", "--temperature 1"), 0);
  ASSERT_EQ(generate("t01", "--temperature 0.1"), 0);
  EXPECT_NE(read("t1"), read("t01"));
  EXPECT_NE(generate("bad_t", "--temperature 0"), 0);
  EXPECT_NE(generate("bad_k", "--top-k -1"), 0);
  std::filesystem::remove_all(dir);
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
