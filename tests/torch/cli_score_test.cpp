// `treemesh score --by-target`: the by-kind NLL adds up to the whole, the other-cloud and
// zero-latent gains are reported, and bad calls are one-line errors.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "core/test_util.hpp"
#include "treemesh/mesh/io.hpp"

namespace treemesh {
namespace {

const std::string kModel = test::fixtures_dir() + "/../../models/default/model.tmw";

TEST(CliScore, ByTargetSplitsTheLossAndMeasuresThePointCloudGain) {
  const std::string nut = test::shared_dir() + "/meshes/objaverse_nut.obj";
  const std::string tire = test::real_game_meshes()[2];
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " score " + nut + " " + tire + " --model " + kModel + " --by-target --json", &out),
            0)
      << out;
  auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["examples"], 2);
  double n = 0, sum = 0;
  for (const char* k : {"stop", "eos", "copy", "new"}) {
    const auto& e = j["by_target"][k];
    n += e["positions"].get<double>();
    sum += e["nll"].get<double>() * e["positions"].get<double>();
  }
  EXPECT_EQ(j["by_target"]["eos"]["positions"], 2);  // one EOS per mesh
  EXPECT_EQ(j["by_target"]["stop"]["y"], 0.0);       // STOP places no vertex
  EXPECT_NEAR(sum / n, j["nll_per_position"].get<double>(), 1e-6);
  ASSERT_TRUE(j.contains("gain_other_cloud"));
  EXPECT_TRUE(std::isfinite(j["gain_other_cloud"].get<double>()));
  EXPECT_TRUE(std::isfinite(j["gain_zero_latents"].get<double>()));
  // the bundled model has learned where to stop far better than where vertices go
  EXPECT_LT(j["by_target"]["stop"]["nll"].get<double>(), j["by_target"]["new"]["nll"].get<double>());

  // plain score of one mesh: the per-position NLL matches the by-target total
  std::string plain;
  ASSERT_EQ(test::run(test::cli() + " score " + nut + " --model " + kModel + " --json", &plain), 0) << plain;
  std::string one;
  ASSERT_EQ(test::run(test::cli() + " score " + nut + " --model " + kModel + " --by-target --json", &one), 0) << one;
  EXPECT_NEAR(nlohmann::json::parse(plain)["nll_per_position"].get<double>(),
              nlohmann::json::parse(one)["nll_per_position"].get<double>(), 1e-4);
  EXPECT_FALSE(nlohmann::json::parse(one).contains("gain_other_cloud"));  // needs two meshes
}

TEST(CliScore, BadCallsAreOneLineErrors) {
  std::string out;
  EXPECT_NE(test::run(test::cli() + " score --model " + kModel + " 2>&1", &out), 0);
  EXPECT_NE(out.find("give mesh files or --data"), std::string::npos) << out;
  EXPECT_NE(test::run(test::cli() + " score /nonexistent.obj --model " + kModel + " 2>&1", &out), 0);
  EXPECT_NE(out.find("/nonexistent.obj"), std::string::npos) << out;
}

}  // namespace
}  // namespace treemesh
