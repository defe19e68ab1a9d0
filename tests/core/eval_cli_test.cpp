// The eval CLI on the real nut mesh: itself gives CD 0 and NC 1, a halved decimation is close
// but not identical, a missing file is a one-line error with exit status 1.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/test_util.hpp"

namespace fs = std::filesystem;

namespace {
using treemesh::test::run;
const std::string kNut = treemesh::test::shared_dir() + "/meshes/objaverse_nut.obj";
}  // namespace

TEST(EvalCli, RealMeshAgainstItselfAndItsDecimation) {
  std::string cli = treemesh::test::cli(), out;
  ASSERT_EQ(run(cli + " eval --json --points 20000 " + kNut + " " + kNut, &out), 0) << out;
  auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["pairs"][0]["chamfer"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j["pairs"][0]["nc"].get<double>(), 1.0);
  EXPECT_EQ(j["pairs"][0]["pred"]["faces"].get<int>(), 678);

  fs::path dec = fs::temp_directory_path() / ("treemesh_nut_" + std::to_string(getpid()) + ".obj");
  out.clear();
  ASSERT_EQ(run(cli + " baseline decimate " + kNut + " -o " + dec.string() + " --faces 339", &out), 0) << out;
  out.clear();
  ASSERT_EQ(run(cli + " eval --json --points 20000 " + dec.string() + " " + kNut, &out), 0) << out;
  fs::remove(dec);
  j = nlohmann::json::parse(out);
  EXPECT_LE(j["pairs"][0]["pred"]["faces"].get<int>(), 339);
  EXPECT_GT(j["pairs"][0]["chamfer_surface"].get<double>(), 0.0);
  EXPECT_LT(j["pairs"][0]["chamfer_surface"].get<double>(), 0.01);
  EXPECT_GT(j["pairs"][0]["nc"].get<double>(), 0.8);
  EXPECT_LT(j["pairs"][0]["nc"].get<double>(), 1.0);
}

TEST(EvalCli, MissingFileIsOneLineError) {
  std::string out;
  EXPECT_EQ(run(treemesh::test::cli() + " eval /nonexistent/a.obj " + kNut, &out), 1);
  EXPECT_NE(out.find("treemesh: error: "), std::string::npos) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
}

// One pair, one number: the view page's CD legend is `treemesh eval`'s CD for the same pair
// (the same default sample count, seed and normalization).
TEST(EvalCli, ViewPageShowsTheNumbersOfEval) {
  const std::string cli = treemesh::test::cli(), dir = treemesh::test::temp_dir();
  std::string out;
  ASSERT_EQ(run(cli + " baseline hull " + kNut + " -o " + dir + "/hull.obj --faces 100", &out), 0) << out;
  ASSERT_EQ(run(cli + " eval --json " + dir + "/hull.obj " + kNut, &out), 0) << out;
  const double cd = nlohmann::json::parse(out)["pairs"][0]["chamfer"].get<double>();
  ASSERT_EQ(run(cli + " view " + dir + "/hull.obj --ref " + kNut + " -o " + dir + "/page.html", &out), 0) << out;
  std::string page;
  ASSERT_EQ(run("grep -o '\"CD\":[0-9.e+-]*' " + dir + "/page.html", &page), 0);
  ASSERT_GT(page.size(), 5u);
  EXPECT_DOUBLE_EQ(std::stod(page.substr(5)), cd) << page;
}

// view --points reads point clouds with the readers `generate` uses (it went to assimp,
// unguarded: a PLY header without end_header hung it); a mesh is sampled by area.
TEST(EvalCli, ViewPointsUsesTheProjectsPointReaders) {
  const std::string cli = treemesh::test::cli(), dir = treemesh::test::temp_dir();
  std::string out;
  {
    std::FILE* f = std::fopen((dir + "/cloud.xyz").c_str(), "w");
    for (int i = 0; i < 100; ++i) std::fprintf(f, "%g %g %g\n", 0.01 * i, 0.5 - 0.01 * i, 0.1);
    std::fclose(f);
    f = std::fopen((dir + "/bad.ply").c_str(), "w");
    std::fputs("ply\nformat ascii 1.0\ncomment x\n", f);
    std::fclose(f);
  }
  ASSERT_EQ(run(cli + " view " + kNut + " --points " + dir + "/cloud.xyz -o " + dir + "/a.html 2>&1", &out), 0) << out;
  ASSERT_EQ(run(cli + " view " + kNut + " --points " + kNut + " --sample 500 -o " + dir + "/b.html 2>&1", &out), 0) << out;
  EXPECT_EQ(run("timeout 20 " + cli + " view " + kNut + " --points " + dir + "/bad.ply -o " + dir + "/c.html 2>&1", &out), 1)
      << out;
  EXPECT_NE(out.find("end_header"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir + "/c.html"));
}
