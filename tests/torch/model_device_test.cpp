// Device names and autocast (device.hpp): bad names and CUDA where none is present are
// one-line errors; bf16 autocast on the CPU casts matmuls and ends with its scope; the run
// config keeps the device; Slurm's and torchrun's variables give rank, world and local rank.
#include <gtest/gtest.h>

#include <cstdlib>

#include "treemesh/error.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/train/distributed.hpp"
#include "treemesh/train/train_config.hpp"

namespace treemesh {
namespace {

std::string error_of(const std::string& name) {
  try {
    parse_device(name);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ModelDevice, NamesAreParsedAndBadOnesRefused) {
  EXPECT_TRUE(parse_device("cpu").is_cpu());
  EXPECT_NE(error_of("tpu").find("expected cpu or cuda[:N]"), std::string::npos) << error_of("tpu");
  EXPECT_NE(error_of("cuda:x").find("expected cpu or cuda[:N]"), std::string::npos) << error_of("cuda:x");
  EXPECT_NE(error_of("").find("expected cpu or cuda[:N]"), std::string::npos);
  if (cuda_available()) {
    EXPECT_EQ(parse_device("cuda").index(), 0);
    EXPECT_NE(error_of("cuda:99").find("CUDA device(s)"), std::string::npos) << error_of("cuda:99");
  } else {
    EXPECT_NE(error_of("cuda").find("no usable CUDA device"), std::string::npos) << error_of("cuda");
    EXPECT_NE(error_of("cuda:1").find("no usable CUDA device"), std::string::npos);
  }
}

TEST(ModelDevice, CpuAutocastCastsMatmulsOnlyInsideItsScope) {
  auto a = torch::randn({4, 8}), b = torch::randn({8, 3});
  {
    AutocastScope on(true, torch::kCPU);
    EXPECT_EQ(torch::matmul(a, b).scalar_type(), torch::kBFloat16);
    AutocastScope off(false, torch::kCPU);  // an off scope changes nothing
    EXPECT_EQ(torch::matmul(a, b).scalar_type(), torch::kBFloat16);
    {
      AutocastScope inner(true, torch::kCPU);
    }
    EXPECT_EQ(torch::matmul(a, b).scalar_type(), torch::kBFloat16);  // the inner scope restored the outer
  }
  EXPECT_EQ(torch::matmul(a, b).scalar_type(), torch::kFloat);
  EXPECT_THROW(AutocastScope(true, torch::kCPU, torch::kHalf), Error);
}

TEST(ModelDevice, TrainConfigKeepsTheDevice) {
  TrainConfig c;
  c.device = "cuda:1";
  const TrainConfig back = train_config_from_json(train_config_to_json(c), "test");
  EXPECT_EQ(back.device, "cuda:1");
  EXPECT_THROW(validate(train_config_from_json(R"({"device": "tpu"})", "test")), Error);
  EXPECT_THROW(train_config_from_json(R"({"device": 3})", "test"), Error);
}

// precision: auto by default, kept by the config file, older files' "bf16" read; auto on the
// CPU is whichever GEMM measured faster here (either answer is right, but it names the rates),
// and a fixed precision stays as asked.
TEST(ModelDevice, PrecisionAutoIsMeasuredAndOldConfigsRead) {
  TrainConfig c;
  EXPECT_EQ(c.precision, "auto");
  c.precision = "fp32";
  EXPECT_EQ(train_config_from_json(train_config_to_json(c), "test").precision, "fp32");
  EXPECT_EQ(train_config_from_json(R"({"bf16": false})", "test").precision, "fp32");
  EXPECT_EQ(train_config_from_json(R"({"bf16": true})", "test").precision, "bf16");
  EXPECT_THROW(validate(train_config_from_json(R"({"precision": "fp8"})", "test")), Error);
  EXPECT_THROW(train_config_from_json(R"({"bf16": "yes"})", "test"), Error);
  const torch::Device cpu(torch::kCPU);
  std::string why;
  const std::string pick = resolve_precision("auto", cpu, &why);
  EXPECT_TRUE(pick == "bf16" || pick == "fp32") << pick;
  EXPECT_NE(why.find("GFLOP/s"), std::string::npos) << why;
  EXPECT_EQ(resolve_precision("auto", cpu), pick);  // measured once per process
  EXPECT_EQ(resolve_precision("bf16", cpu), "bf16");
  EXPECT_EQ(resolve_precision("fp32", cpu), "fp32");
  EXPECT_THROW(resolve_precision("half", cpu), Error);
  EXPECT_GT(measure_gemm_rate(64, 64, 64, torch::kFloat, cpu, 0.01), 0.0);
}

// Sets environment variables for a scope and restores what was there.
class EnvScope {
 public:
  EnvScope(std::initializer_list<std::pair<const char*, const char*>> vars) {
    for (auto [k, v] : vars) {
      const char* old = std::getenv(k);
      saved_.push_back({k, old ? std::optional<std::string>(old) : std::nullopt});
      if (v) setenv(k, v, 1);
      else unsetenv(k);
    }
  }
  ~EnvScope() {
    for (auto& [k, v] : saved_) {
      if (v) setenv(k.c_str(), v->c_str(), 1);
      else unsetenv(k.c_str());
    }
  }

 private:
  std::vector<std::pair<std::string, std::optional<std::string>>> saved_;
};

TEST(ModelDevice, DistributedEnvironmentOfTorchrunAndSlurm) {
  {
    EnvScope e({{"WORLD_SIZE", "4"}, {"RANK", "3"}, {"LOCAL_RANK", "1"}, {"SLURM_STEP_NUM_TASKS", "8"},
                {"SLURM_PROCID", "5"}});
    const DistributedEnv d = distributed_env_from_environment();
    EXPECT_EQ(d.world, 4);  // torchrun's variables win over srun's
    EXPECT_EQ(d.rank, 3);
    EXPECT_EQ(d.local_rank, 1);
  }
  {
    EnvScope e({{"WORLD_SIZE", nullptr}, {"RANK", nullptr}, {"LOCAL_RANK", nullptr}, {"SLURM_STEP_NUM_TASKS", "8"},
                {"SLURM_PROCID", "5"}, {"SLURM_LOCALID", "1"}});
    const DistributedEnv d = distributed_env_from_environment();
    EXPECT_EQ(d.world, 8);
    EXPECT_EQ(d.rank, 5);
    EXPECT_EQ(d.local_rank, 1);
  }
  {
    EnvScope e({{"WORLD_SIZE", "2"}, {"RANK", "1"}, {"LOCAL_RANK", nullptr}, {"SLURM_STEP_NUM_TASKS", nullptr}});
    EXPECT_EQ(distributed_env_from_environment().local_rank, 1);  // one node: the rank
  }
  {
    EnvScope e({{"WORLD_SIZE", nullptr}, {"RANK", nullptr}, {"SLURM_STEP_NUM_TASKS", "2"}, {"SLURM_PROCID", "2"}});
    try {
      distributed_env_from_environment();
      FAIL();
    } catch (const Error& err) {
      EXPECT_NE(std::string(err.what()).find("SLURM_PROCID=2 must be < SLURM_STEP_NUM_TASKS=2"), std::string::npos)
          << err.what();
    }
  }
  {
    // one process inside an sbatch allocation of 8 tasks, no srun step: not a rank of a group
    EnvScope e({{"WORLD_SIZE", nullptr}, {"RANK", nullptr}, {"SLURM_STEP_NUM_TASKS", nullptr}, {"SLURM_NTASKS", "8"},
                {"SLURM_PROCID", "0"}});
    EXPECT_EQ(distributed_env_from_environment().world, 1);
  }
  {
    EnvScope e({{"WORLD_SIZE", "2"}, {"RANK", "0"}, {"LOCAL_RANK", "x"}});
    EXPECT_THROW(distributed_env_from_environment(), Error);
  }
}

}  // namespace
}  // namespace treemesh
