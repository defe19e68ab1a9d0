// `treemesh complete` and `treemesh remesh` as a user runs them (random weights: what is
// checked is what the commands promise whatever the model draws: the kept faces exactly, every
// sample written, the seam reported, bad partials and regions refused with one line).
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/test_util.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/region.hpp"

namespace fs = std::filesystem;
using namespace treemesh;

namespace {

const std::string kNut = test::fixtures_dir() + "/../../examples/objaverse_nut.obj";
const std::string kTiny = " --model random:tiny:5 -q";

std::vector<nlohmann::json> json_lines(const std::string& out) {
  std::istringstream lines(out);
  std::vector<nlohmann::json> js;
  for (std::string line; std::getline(lines, line);)
    if (!line.empty() && line[0] == '{') js.push_back(nlohmann::json::parse(line));
  return js;
}

// The faces of `m` whose centroid is above the middle of its z range.
std::vector<uint8_t> upper_half(const Mesh& m) {
  double lo = 1e300, hi = -1e300;
  for (const Vec3& v : m.V) lo = std::min(lo, v[2]), hi = std::max(hi, v[2]);
  return faces_in_box(m, {-1e300, -1e300, (lo + hi) / 2}, {1e300, 1e300, 1e300});
}

// out's first faces are `kept`'s, on the same positions, in the same order and winding.
void expect_starts_with(const Mesh& out, const Mesh& kept) {
  ASSERT_GE(out.F.size(), kept.F.size());
  for (size_t f = 0; f < kept.F.size(); ++f)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(out.V[out.F[f][c]], kept.V[kept.F[f][c]]) << "face " << f << " corner " << c;
}

}  // namespace

TEST(CliComplete, KeepsThePartialExactlyAndWritesEverySample) {
  const std::string dir = test::temp_dir();
  const Mesh nut = read_mesh(kNut);
  write_mesh(select_faces(nut, upper_half(nut), true), dir + "/half.obj");
  const Mesh half = read_mesh(dir + "/half.obj");
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " complete " + dir + "/half.obj --points " + kNut + " -o " + dir +
                          "/done.obj --samples 2 --max-steps 600 --json" + kTiny + " 2>&1",
                      &out),
            0)
      << out;
  const auto js = json_lines(out);
  ASSERT_EQ(js.size(), 2u) << out;
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(js[k]["kept_faces"], half.F.size());
    EXPECT_GT(js[k]["forced_steps"].get<int64_t>(), 0);
    EXPECT_TRUE(js[k]["seam"].contains("open_edges"));
    const Mesh done = read_mesh(dir + "/done_" + std::to_string(k) + ".obj");
    EXPECT_EQ(done.F.size(), half.F.size() + js[k]["new_faces"].get<size_t>());
    expect_starts_with(done, half);
  }
  EXPECT_FALSE(fs::exists(dir + "/done.obj"));
}

TEST(CliComplete, RefusesAPartialItCannotForceWithOneLine) {
  const std::string dir = test::temp_dir();
  {
    Mesh fan;  // three faces on one edge
    fan.V = {{0, 0, 0}, {0.3, 0, 0}, {0, 0.3, 0}, {0, -0.3, 0.1}, {0.1, 0.1, 0.3}};
    fan.F = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
    write_mesh(fan, dir + "/fan.obj");
  }
  std::string out;
  EXPECT_EQ(test::run(test::cli() + " complete " + dir + "/fan.obj --points " + kNut + " -o " + dir + "/a.obj" + kTiny +
                          " 2>&1",
                      &out),
            1)
      << out;
  EXPECT_NE(out.find("partial mesh:"), std::string::npos) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_FALSE(fs::exists(dir + "/a.obj"));
  // longer than the decoder positions allowed
  EXPECT_EQ(test::run(test::cli() + " complete " + kNut + " --points " + kNut + " -o " + dir + "/b.obj --max-steps 50" +
                          kTiny + " 2>&1",
                      &out),
            1)
      << out;
  EXPECT_NE(out.find("leaves no room"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir + "/b.obj"));
}

TEST(CliRemesh, KeepsEveryFaceOutsideTheRegionAndReportsTheSeam) {
  const std::string dir = test::temp_dir();
  const Mesh nut = read_mesh(kNut);
  const std::vector<uint8_t> region = upper_half(nut);
  std::string list;
  for (size_t f = 0; f < region.size(); ++f)
    if (region[f]) list += (list.empty() ? "" : ",") + std::to_string(f);
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " remesh " + kNut + " --region " + list + " -o " + dir + "/r.obj --max-steps 600" +
                          kTiny + " 2>&1",
                      &out),
            0)
      << out;
  EXPECT_NE(out.find("seam: "), std::string::npos) << out;
  // the kept faces as the writer keeps any mesh (OBJ: 9 significant digits)
  write_mesh(select_faces(nut, region, false), dir + "/kept.obj");
  const Mesh kept = read_mesh(dir + "/kept.obj"), done = read_mesh(dir + "/r.obj");
  expect_starts_with(done, kept);

  // the same region as a file of indices, and as a box; then regions that cannot be remeshed
  {
    std::string lines = list;
    std::replace(lines.begin(), lines.end(), ',', '\n');
    write_file_atomic(dir + "/faces.txt", lines + "\n");
  }
  EXPECT_EQ(test::run(test::cli() + " remesh " + kNut + " --region @" + dir + "/faces.txt -o " + dir +
                          "/f.obj --max-steps 600" + kTiny + " 2>&1",
                      &out),
            0)
      << out;
  expect_starts_with(read_mesh(dir + "/f.obj"), kept);
  EXPECT_EQ(test::run(test::cli() + " remesh " + kNut + " --region 0-999999 -o " + dir + "/x.obj" + kTiny + " 2>&1", &out), 1);
  EXPECT_NE(out.find("out of range"), std::string::npos) << out;
  EXPECT_EQ(test::run(test::cli() + " remesh " + kNut + " --box 9,9,9,10,10,10 -o " + dir + "/x.obj" + kTiny + " 2>&1", &out),
            1);
  EXPECT_NE(out.find("no faces"), std::string::npos) << out;
  EXPECT_EQ(test::run(test::cli() + " remesh " + kNut + " --box -9,-9,-9,9,9,9 -o " + dir + "/x.obj" + kTiny + " 2>&1", &out),
            1);
  EXPECT_NE(out.find("whole mesh"), std::string::npos) << out;
  EXPECT_EQ(test::run(test::cli() + " remesh " + kNut + " -o " + dir + "/x.obj" + kTiny + " 2>&1", &out), 2) << out;
  EXPECT_FALSE(fs::exists(dir + "/x.obj"));
}
