// `treemesh bench train` on a dataset built here: it runs with the default thread count
// (it refused every run without --threads), on --device cpu, and reports tokens/s and the
// fraction of the GEMM peak it measured; a missing GPU is a one-line error.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "core/test_util.hpp"

namespace treemesh {
namespace {

TEST(CliBenchTrain, RunsWithDefaultThreadsAndReportsThePeakFraction) {
  const std::string dir = test::temp_dir();
  const std::string corpus = test::fixtures_dir() + "/dataset/corpus/gamepack";
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " dataset build " + corpus + " -o " + dir + "/ds --max-faces 1000 --min-faces 50 " +
                          "--val-permille 0 -q 2>&1",
                      &out),
            0)
      << out;
  const std::string bench = test::cli() + " bench train --data " + dir +
                            "/ds --preset tiny --steps 1 --warmup 0 --batch 1 --accumulate 1 --max-faces 1000";
  ASSERT_EQ(test::run(bench + " --json 2>/dev/null", &out), 0) << out;
  const auto j = nlohmann::json::parse(out.substr(out.find('{')));
  EXPECT_EQ(j["device"], "cpu");
  // bf16 autocast and fp32 side by side, each against its own GEMM peak, and auto's pick
  ASSERT_EQ(j["variants"].size(), 2u);
  EXPECT_EQ(j["variants"][0]["precision"], "bf16");
  EXPECT_EQ(j["variants"][1]["precision"], "fp32");
  // The measured peak bounds the precision `train` picks here. The other one's may not be a
  // bound: LibTorch 2.11 on an AVX2 CPU multiplies plain bf16 matrices at 1 GFLOP/s, slower
  // than its autocast path (measured: 308% of that "peak").
  for (const auto& v : j["variants"]) {
    EXPECT_GT(v["tokens_per_s"].get<double>(), 0);
    const double f = v["fraction_of_peak"].get<double>();
    EXPECT_GT(f, 0);
    if (v["precision"] == j["precision_auto"]) {
      EXPECT_LT(f, 1.5) << v["precision"];
    }
  }
  EXPECT_GT(j["gemm_peak_gflops_bf16"].get<double>(), 0);
  EXPECT_GT(j["gemm_peak_gflops_fp32"].get<double>(), 0);
  EXPECT_TRUE(j["precision_auto"] == "bf16" || j["precision_auto"] == "fp32") << j["precision_auto"];
  ASSERT_EQ(test::run(bench + " --precision fp32 --json 2>/dev/null", &out), 0) << out;
  const auto one = nlohmann::json::parse(out.substr(out.find('{')));
  ASSERT_EQ(one["variants"].size(), 1u);
  EXPECT_EQ(one["variants"][0]["precision"], "fp32");
  EXPECT_EQ(test::run(bench + " --device cuda:7 2>&1", &out), 1);
  EXPECT_NE(out.find("--device cuda:7"), std::string::npos) << out;
}

}  // namespace
}  // namespace treemesh
