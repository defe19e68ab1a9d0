// CUDA checks (ctest label `cuda`): on a GPU, the training loss of a fixed batch is the CPU's
// (fp32, 1e-3 relative), greedy generation with a tiny model gives the CPU's sequence, bf16
// training steps lower the loss, and a CUDA run's checkpoint resumes on the GPU and on the
// CPU. Each test skips, saying why, where this LibTorch has no CUDA or no GPU is present.
#include <gtest/gtest.h>

#include <filesystem>

#include "core/test_util.hpp"
#include "torch/model_test_util.hpp"
#include "torch/train_test_util.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/nn/generate.hpp"
#include "treemesh/train/trainer.hpp"

namespace treemesh {
namespace {

namespace fs = std::filesystem;

class Cuda : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!cuda_available()) GTEST_SKIP() << "no CUDA device: this LibTorch has no CUDA, or no GPU is present";
  }
};

ModelConfig tiny_config() {
  auto cfg = model_preset("tiny");
  cfg.latent_queries = 32;
  cfg.depth = 2;
  return cfg;
}

// The same weights on the CPU and on the GPU (made on the CPU from one seed).
std::pair<TreeMeshGPT, TreeMeshGPT> twin_models(uint64_t seed) {
  torch::manual_seed(seed);
  TreeMeshGPT cpu(tiny_config());
  torch::manual_seed(seed);
  TreeMeshGPT gpu(tiny_config());
  gpu->to(torch::Device(torch::kCUDA, 0));
  cpu->eval();
  gpu->eval();
  return {cpu, gpu};
}

TEST_F(Cuda, LossOfAFixedBatchMatchesTheCpu) {
  auto j = test::read_json(test::model_fixture("tiny_expected.json"));
  auto a = test::fixture_example(j);
  auto b = test::shortened_example(a);
  auto [cpu, gpu] = twin_models(5);
  torch::NoGradGuard ng;
  const TrainingBatch batch = make_training_batch({&a, &b}, 7);
  const LossParts lc = training_forward(*cpu, batch), lg = training_forward(*gpu, batch);
  for (auto [name, c, g] : {std::tuple{"total", lc.total, lg.total}, std::tuple{"z", lc.z, lg.z},
                            std::tuple{"y", lc.y, lg.y}, std::tuple{"x", lc.x, lg.x}}) {
    const double vc = c.item<double>(), vg = g.item<double>();
    EXPECT_NEAR(vg, vc, 1e-3 * std::abs(vc)) << name;
  }
}

TEST_F(Cuda, GreedyGenerationMatchesTheCpu) {
  auto [cpu, gpu] = twin_models(12);
  torch::manual_seed(3);
  auto points = torch::rand({256, 3}) - 0.5;
  GenerateOptions o;
  o.sampling.greedy = true;
  o.max_steps = 80;
  const GenerateResult rc = generate_mesh(*cpu, points, o);
  const GenerateResult rg = generate_mesh(*gpu, points, o);
  ASSERT_GE(rc.targets.size(), 3u);
  EXPECT_EQ(rg.targets, rc.targets);
  EXPECT_EQ(rg.mesh.F, rc.mesh.F);
}

TEST_F(Cuda, Bf16TrainingStepsLowerTheLoss) {
  auto j = test::read_json(test::model_fixture("tiny_expected.json"));
  auto a = test::fixture_example(j);
  const torch::Device dev(torch::kCUDA, 0);
  torch::manual_seed(7);
  TreeMeshGPT m(tiny_config());
  m->to(dev);
  m->train();
  torch::optim::AdamW opt(m->parameters(), torch::optim::AdamWOptions(1e-3));
  const TrainingBatch batch = make_training_batch({&a}, 7);
  std::vector<double> losses;
  for (int step = 0; step < 6; ++step) {
    opt.zero_grad();
    LossParts parts;
    {
      AutocastScope autocast(true, dev);
      parts = training_forward(*m, batch);
    }
    parts.total.backward();
    opt.step();
    losses.push_back(parts.total.item<double>());
  }
  EXPECT_LT(losses.back(), 0.9 * losses.front()) << losses.front() << " -> " << losses.back();
}

// train_model on the GPU (bf16 autocast, real meshes, augmentation on) resumes from its own
// checkpoint, also on the CPU (a checkpoint resumes on any device).
TEST_F(Cuda, TrainingRunsAndResumesOnEitherDevice) {
  TrainConfig c = test::small_train_config();
  c.steps = 6, c.batch = 2, c.accumulate = 1, c.warmup = 1;
  c.val_every = 3;
  c.seed = 0;
  c.device = "cuda";
  test::RunData run(c);
  const TrainData& data = run.data;
  const std::string dir = test::temp_dir();
  TrainHooks stop;
  stop.stop_after = 2;
  const TrainResult first = train_model(c, data, dir, false, nullptr, stop);
  ASSERT_EQ(first.step, 2);
  TrainConfig more = c;
  more.steps = 4;
  const TrainResult gpu = train_model(more, data, dir, true);
  EXPECT_EQ(gpu.step, 4);
  TrainConfig on_cpu = c;
  on_cpu.device = "cpu";
  const TrainResult cpu = train_model(on_cpu, data, dir, true);
  EXPECT_EQ(cpu.step, 6);
  EXPECT_TRUE(cpu.finished);
  for (auto& r : cpu.steps) EXPECT_TRUE(std::isfinite(r.loss));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace treemesh
