// `treemesh score --by-target`: the by-kind NLL adds up to the whole, the other-cloud and
// zero-latent gains are reported, and bad calls are one-line errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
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

// --model X.safetensors: the bundled model's safetensors copy scores exactly as its .tmw
// (the same weights and config, found by content, no flags).
TEST(CliScore, SafetensorsModelScoresAsTheTmw) {
  const std::string nut = test::shared_dir() + "/meshes/objaverse_nut.obj";
  const std::string st = test::fixtures_dir() + "/../../models/default/model.safetensors";
  std::string a, b;
  ASSERT_EQ(test::run(test::cli() + " score " + nut + " --model " + kModel + " --json", &a), 0) << a;
  ASSERT_EQ(test::run(test::cli() + " score " + nut + " --model " + st + " --json", &b), 0) << b;
  EXPECT_EQ(nlohmann::json::parse(a)["nll_per_position"], nlohmann::json::parse(b)["nll_per_position"]);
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

namespace treemesh {
namespace {

// The safetensors header of a --dump file: name -> {dtype, shape, data_offsets}.
nlohmann::json dump_header(const std::string& bytes, std::string* data) {
  uint64_t len = 0;
  for (int i = 0; i < 8; ++i) len |= uint64_t(uint8_t(bytes[size_t(i)])) << (8 * i);
  *data = bytes.substr(8 + len);
  return nlohmann::json::parse(bytes.substr(8, len));
}

// A generation re-scored exactly: generate --save-points writes the cloud it used, and
// score --points CLOUD --no-normalize scores the output against it as the model saw it;
// --dump's log-softmax rows are distributions whose values at the targets give score's
// losses; generate --no-normalize feeds a cloud exactly as given.
TEST(CliScore, PointsDumpAndNoNormalizeReproduceWhatTheModelSaw) {
  const std::string nut = test::shared_dir() + "/meshes/objaverse_nut.obj";
  const std::string dir = test::temp_dir();
  std::string out;
  // A generated mesh need not be tokenizable (a vertex with two boundary fans, say), and which
  // one a seed gives depends on LibTorch's arithmetic: the first of a few seeds whose mesh
  // scores is re-scored.
  int status = -1;
  for (int seed = 0; seed < 6 && status != 0; ++seed) {
    ASSERT_EQ(test::run(test::cli() + " generate " + nut + " -o " + dir + "/g.obj --model " + kModel +
                            " --points 512 --max-faces 40 --seed " + std::to_string(seed) + " --save-points " + dir +
                            "/pts.xyz -q 2>&1",
                        &out),
              0)
        << out;
    status = test::run(test::cli() + " score " + dir + "/g.obj --points " + dir + "/pts.xyz --no-normalize --model " +
                           kModel + " --dump " + dir + "/d.safetensors --json",
                       &out);
    if (status != 0) {  // the only excuse
      EXPECT_NE(out.find("not tokenizable"), std::string::npos) << out;
    }
  }
  ASSERT_EQ(status, 0) << out;
  const auto j = nlohmann::json::parse(out);
  std::string data;
  const auto h = dump_header(read_file(dir + "/d.safetensors"), &data);
  const int64_t n = h["log_softmax_z"]["shape"][0];
  ASSERT_EQ(h["log_softmax_z"]["shape"][1], 130);  // 2^7 + STOP + EOS
  ASSERT_EQ(h["points"]["shape"][0], 512);          // the saved cloud, not a new sample
  auto f32_at = [&](const char* name, int64_t i) {
    float v;
    std::memcpy(&v, data.data() + h[name]["data_offsets"][0].get<int64_t>() + 4 * i, 4);
    return double(v);
  };
  auto i64_at = [&](const char* name, int64_t i) {
    int64_t v;
    std::memcpy(&v, data.data() + h[name]["data_offsets"][0].get<int64_t>() + 8 * i, 8);
    return v;
  };
  double z = 0, prob = 0;
  int64_t counted = 0;
  for (int64_t p = 0; p < n; ++p) {
    const int64_t t = i64_at("target_z", p);
    if (p == 0)
      for (int64_t c = 0; c < 130; ++c) prob += std::exp(f32_at("log_softmax_z", c));
    if (t < 0) continue;
    z -= f32_at("log_softmax_z", p * 130 + t);
    ++counted;
  }
  EXPECT_NEAR(prob, 1.0, 1e-4);
  EXPECT_EQ(counted, j["positions"].get<int64_t>());
  EXPECT_NEAR(z / double(counted), j["loss_z"].get<double>(), 1e-4);
  // the output is in the cloud's frame; scaled up it is not, and is refused
  Mesh g = read_mesh(dir + "/g.obj");
  for (auto& v : g.V) v = {v[0] * 10, v[1] * 10, v[2] * 10};
  write_mesh(g, dir + "/big.obj");
  EXPECT_EQ(test::run(test::cli() + " score " + dir + "/big.obj --points " + dir + "/pts.xyz --no-normalize --model " +
                          kModel + " 2>&1",
                      &out),
            1);
  EXPECT_NE(out.find("outside the cloud's normalized frame"), std::string::npos) << out;
  // generate --no-normalize: the cloud goes in exactly as given
  ASSERT_EQ(test::run(test::cli() + " generate " + dir + "/pts.xyz -o " + dir + "/h.obj --model " + kModel +
                          " --points 512 --max-faces 5 --no-normalize --save-points " + dir + "/again.xyz -q 2>&1",
                      &out),
            0)
      << out;
  EXPECT_EQ(read_file(dir + "/again.xyz"), read_file(dir + "/pts.xyz"));
  EXPECT_EQ(test::run(test::cli() + " score " + dir + "/g.obj --no-normalize --model " + kModel + " 2>&1", &out), 1);
  EXPECT_NE(out.find("--no-normalize needs --points"), std::string::npos) << out;
}

}  // namespace
}  // namespace treemesh

namespace treemesh {
namespace {

// --dtype int8 (int8 decode weights, their dequantized values everywhere else) costs the
// bundled model under 1% of its teacher-forced NLL on the nut; the paper-size random model
// likewise (measured on 64 held-out meshes: +0.02%).
TEST(CliScore, Int8WeightsKeepTheNllWithinOnePercent) {
  auto nll = [](const std::string& dtype) {
    std::string out;
    EXPECT_EQ(test::run(test::cli() + " score " + test::fixtures_dir() + "/../../examples/objaverse_nut.obj --dtype " +
                            dtype + " --json 2>/dev/null",
                        &out),
              0)
        << out;
    return nlohmann::json::parse(out)["nll_per_position"].get<double>();
  };
  const double bf16 = nll("bf16"), int8 = nll("int8");
  EXPECT_GT(bf16, 0);
  EXPECT_LT(std::abs(int8 - bf16), 0.01 * bf16) << "bf16 " << bf16 << ", int8 " << int8;
  EXPECT_NE(int8, bf16) << "int8 should change the weights";
}

// An int8 weights file (convert-weights --dtype int8) runs exactly what --dtype int8 runs on
// the bf16 file: the same NLL and the same generated mesh, its settings saying int8; fp32
// runs its dequantized weights.
TEST(CliScore, Int8WeightsFileEqualsQuantizingAtLoad) {
  const std::string dir = test::temp_dir(), bundled = kModel;
  const std::string nut = test::fixtures_dir() + "/../../examples/objaverse_nut.obj", q8 = dir + "/model_int8.safetensors";
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " convert-weights " + bundled + " -o " + q8 + " --dtype int8 2>&1", &out), 0) << out;
  auto nll = [&](const std::string& model, const std::string& dtype) {
    std::string js;
    EXPECT_EQ(test::run(test::cli() + " score " + nut + " --model " + model + " --dtype " + dtype + " --json 2>/dev/null", &js), 0)
        << js;
    return nlohmann::json::parse(js)["nll_per_position"].get<double>();
  };
  EXPECT_EQ(nll(q8, "bf16"), nll(bundled, "int8"));
  EXPECT_EQ(nll(q8, "int8"), nll(bundled, "int8"));
  EXPECT_NE(nll(q8, "fp32"), nll(bundled, "fp32"));
  auto geometry = [&](const std::string& model, const std::string& dtype, const std::string& name) {
    std::string log;
    EXPECT_EQ(test::run(test::cli() + " generate " + nut + " --model " + model + " --dtype " + dtype + " -o " + dir + "/" +
                            name + ".obj 2>&1",
                        &log),
              0)
        << log;
    std::ifstream f(dir + "/" + name + ".obj");
    std::stringstream ss;
    ss << f.rdbuf();
    std::string text = ss.str(), lines;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);)
      if (line.rfind("v ", 0) == 0 || line.rfind("f ", 0) == 0) lines += line + "\n";
    return std::make_pair(lines, text.find("\"dtype\":\"int8\"") != std::string::npos);
  };
  const auto from_file = geometry(q8, "bf16", "from_file"), at_load = geometry(bundled, "int8", "at_load");
  EXPECT_FALSE(from_file.first.empty());
  EXPECT_EQ(from_file.first, at_load.first);
  EXPECT_TRUE(from_file.second) << "the settings should record int8";
  EXPECT_TRUE(at_load.second);
}

}  // namespace
}  // namespace treemesh
