// Generation: deterministic for a seed, valid output, the CLI's sampling options (the sampler
// chain itself: tests/core/model_sampler_test.cpp).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "treemesh/nn/device.hpp"
#include "treemesh/error.hpp"
#include "treemesh/kernels/gemv.hpp"
#include "treemesh/nn/generate.hpp"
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

}  // namespace
}  // namespace treemesh
