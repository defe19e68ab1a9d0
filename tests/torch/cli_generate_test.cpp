// `treemesh generate` as a user runs it: the default model, outputs checked before any work,
// SIGTERM, --json, --save-points, --keep-frame, several inputs, --version presets, usage
// errors. Through the CLI (the light `treemesh`, which hands generate to treemesh-full).
#include <gtest/gtest.h>

#include <csignal>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "core/test_util.hpp"
#include "treemesh/mesh/io.hpp"

namespace fs = std::filesystem;
using namespace treemesh;

namespace {

const std::string kNut = test::fixtures_dir() + "/../../examples/objaverse_nut.obj";
const std::string kTiny = " --model random:tiny:5 --max-steps 60 -q";

// The last JSON object printed on stdout.
nlohmann::json last_json_line(const std::string& out) {
  std::istringstream lines(out);
  nlohmann::json j;
  for (std::string line; std::getline(lines, line);)
    if (!line.empty() && line[0] == '{') j = nlohmann::json::parse(line);
  return j;
}

}  // namespace

// No --model: the source tree's bundled model (this binary runs from its build folder), named
// once on stderr; $TREEMESH_MODEL wins over it.
TEST(CliGenerate, DefaultModelWithoutModelOption) {
  const std::string dir = test::temp_dir();
  std::string out;
  ASSERT_EQ(test::run("env -u TREEMESH_MODEL " + test::cli() + " generate " + kNut + " -o " + dir +
                          "/a.obj --max-steps 40 2>&1",
                      &out),
            0)
      << out;
  EXPECT_NE(out.find("models/default/model.tmw (source tree default)"), std::string::npos) << out;
  EXPECT_GT(read_mesh(dir + "/a.obj").F.size(), 0u);
  // provenance: the OBJ header names the model and its SHA-256 (as sha256sum gives it)
  std::string sum, obj;
  ASSERT_EQ(test::run("sha256sum " + test::fixtures_dir() + "/../../models/default/model.tmw", &sum), 0);
  ASSERT_EQ(test::run("head -12 " + dir + "/a.obj", &obj), 0);
  EXPECT_NE(obj.find("# model_sha256: " + sum.substr(0, 64)), std::string::npos) << obj;
  EXPECT_NE(obj.find("# seed: 0"), std::string::npos) << obj;
  EXPECT_NE(obj.find("# settings: {"), std::string::npos) << obj;
  ASSERT_EQ(test::run("TREEMESH_MODEL=random:tiny:5 " + test::cli() + " generate " + kNut + " -o " + dir +
                          "/b.obj --max-steps 40 2>&1",
                      &out),
            0)
      << out;
  EXPECT_NE(out.find("model: random:tiny:5 ($TREEMESH_MODEL)"), std::string::npos) << out;
  // a published name that is not there says where to put it and where to get it (offline:
  // it is fetched otherwise, tests/core/ckpt_model_store_test.cpp)
  EXPECT_EQ(test::run("TREEMESH_OFFLINE=1 TREEMESH_MODEL_DIR=" + dir + " " + test::cli() + " generate " + kNut + " -o " + dir +
                          "/c.obj --model 9bit 2>&1",
                      &out),
            1);
  EXPECT_NE(out.find("treemeshgpt_9bit.pt not found in $TREEMESH_MODEL_DIR"), std::string::npos) << out;
  EXPECT_NE(out.find("sail-sg/TreeMeshGPT"), std::string::npos) << out;
}

// A bad output is found before the model loads: unknown extensions list the supported ones
// (usage error, exit 2), a missing folder is named (exit 1), and nothing is written.
TEST(CliGenerate, OutputCheckedBeforeAnyWork) {
  const std::string dir = test::temp_dir();
  std::string out;
  EXPECT_EQ(test::run(test::cli() + " generate " + kNut + " -o " + dir + "/out.stl" + kTiny + " 2>&1", &out), 2);
  EXPECT_NE(out.find("treemesh: error: "), std::string::npos) << out;
  EXPECT_NE(out.find("unknown output format '.stl' (supported: .obj, .ply, .glb)"), std::string::npos) << out;
  EXPECT_EQ(test::run(test::cli() + " generate " + kNut + " -o " + dir + "/missing/out.obj" + kTiny + " 2>&1", &out),
            1);
  EXPECT_NE(out.find("does not exist"), std::string::npos) << out;
  EXPECT_EQ(out.find("model:"), std::string::npos) << "the model was loaded before the check: " << out;
  EXPECT_TRUE(fs::is_empty(dir));
  // CLI11's own usage errors: the same prefix, exit 2
  EXPECT_EQ(test::run(test::cli() + " generate " + kNut + " --no-such-flag -o " + dir + "/x.obj 2>&1", &out), 2);
  EXPECT_EQ(out.rfind("treemesh: error: ", 0), 0u) << out;
  EXPECT_EQ(test::run(test::cli() + " inspect 2>&1", &out), 2);
  EXPECT_EQ(out.rfind("treemesh: error: ", 0), 0u) << out;
}

// SIGTERM (what `timeout` and job schedulers send) writes the mesh generated so far,
// atomically, and exits 143. Sent once the first progress line says a face exists, however
// slow the machine is to get there.
TEST(CliGenerate, SigtermWritesThePartialMesh) {
  const std::string dir = test::temp_dir();
  std::string out;
  const int status = test::run_and_signal_at_line(test::cli() + " generate " + kNut + " -o " + dir +
                                                      "/partial.obj --model random:small:1 --ignore-eos --max-steps 20000",
                                                  "faces ", SIGTERM, 300, &out);
  ASSERT_EQ(status, 143) << out;
  const Mesh m = read_mesh(dir + "/partial.obj");
  EXPECT_GT(m.F.size(), 0u);
  EXPECT_NE(out.find("stopped by interrupted"), std::string::npos) << out;
  for (auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path().filename(), "partial.obj");  // no temporary left
}

// --json: one summary per input on stdout; --save-points: the exact points the model saw;
// the provenance of a PLY.
TEST(CliGenerate, JsonSavePointsAndProvenance) {
  const std::string dir = test::temp_dir();
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " generate " + kNut + " -o " + dir + "/n.ply --json --points 1000 --save-points " +
                          dir + "/pts.xyz --keep-frame" + kTiny,
                      &out),
            0)
      << out;
  const nlohmann::json j = last_json_line(out);
  ASSERT_FALSE(j.is_null()) << out;
  EXPECT_EQ(j["output"], dir + "/n.ply");
  EXPECT_GT(j["faces"].get<int>(), 0);
  EXPECT_EQ(j["seed"], 0);
  EXPECT_EQ(j["model"], "random:tiny:5");
  EXPECT_EQ(j["settings"]["points"], 1000);
  EXPECT_TRUE(j["settings"]["keep_frame"].get<bool>());
  for (const char* k : {"steps", "seconds", "tokens_per_s", "stop_reason", "vertices", "input_faces"})
    EXPECT_TRUE(j.contains(k)) << k;
  std::ifstream pts(dir + "/pts.xyz");
  int lines = 0;
  double lo = 1e9, hi = -1e9;
  for (double x, y, z; pts >> x >> y >> z; ++lines) lo = std::min({lo, x, y, z}), hi = std::max({hi, x, y, z});
  EXPECT_EQ(lines, 1000);
  EXPECT_GE(lo, -0.5);
  EXPECT_LE(hi, 0.5);
  EXPECT_EQ(read_mesh(dir + "/n.ply").F.size(), j["faces"].get<size_t>());
  std::string header;
  ASSERT_EQ(test::run("head -c 2000 " + dir + "/n.ply | grep -a '^comment'", &header), 0);
  EXPECT_NE(header.find("comment model: random:tiny:5"), std::string::npos) << header;
  EXPECT_NE(header.find("comment model_sha256: none (not a file)"), std::string::npos) << header;
}

// --keep-frame undoes exactly the normalization the input went through: on a nut moved to
// x + 100 and scaled by 10, the kept-frame result is the normalized one (same seed, same
// points, same tokens) times the input's bounding-box diagonal plus its center.
TEST(CliGenerate, KeepFrameUndoesTheNormalization) {
  const std::string dir = test::temp_dir();
  Mesh moved = read_mesh(kNut);
  for (auto& v : moved.V) v = {10 * v[0] + 100, 10 * v[1], 10 * v[2] - 3};
  write_mesh(moved, dir + "/moved.obj");
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " generate " + dir + "/moved.obj -o " + dir + "/norm.obj" + kTiny, &out), 0) << out;
  ASSERT_EQ(test::run(test::cli() + " generate " + dir + "/moved.obj -o " + dir + "/kept.obj --keep-frame" + kTiny, &out),
            0)
      << out;
  const Mesh norm = read_mesh(dir + "/norm.obj"), kept = read_mesh(dir + "/kept.obj");
  ASSERT_EQ(norm.V.size(), kept.V.size());
  ASSERT_GT(norm.V.size(), 3u);
  Vec3 lo = moved.V[0], hi = moved.V[0];
  for (auto& v : moved.V)
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], v[k]), hi[k] = std::max(hi[k], v[k]);
  double diag = 0;
  for (int k = 0; k < 3; ++k) diag += (hi[k] - lo[k]) * (hi[k] - lo[k]);
  const double scale = std::sqrt(diag) + 1e-6;
  for (size_t i = 0; i < norm.V.size(); ++i)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(kept.V[i][k], norm.V[i][k] * scale + 0.5 * (lo[k] + hi[k]), 1e-4 * scale) << i << " " << k;
}

// --up y on a Y-up input for a Z-up model: the input is turned Z up before anything else and
// the result turned back, so a Y-up copy of a cloud gives the Y-up copy of the result. The
// turn only swaps and negates coordinates, so the two runs see bit-identical points.
TEST(CliGenerate, UpAxisTurnsTheInputToTheModelsFrameAndBack) {
  const std::string dir = test::temp_dir();
  const Mesh nut = read_mesh(kNut);
  std::ofstream z_up(dir + "/z.xyz"), y_up(dir + "/y.xyz");
  z_up.precision(17), y_up.precision(17);
  for (const Vec3& v : nut.V) {
    const float x = float(v[0]), y = float(v[1]), z = float(v[2]);
    z_up << x << " " << y << " " << z << "\n";
    y_up << x << " " << z << " " << -y << "\n";  // Z up -> Y up
  }
  z_up.close(), y_up.close();
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " generate " + dir + "/z.xyz -o " + dir + "/z.obj --json" + kTiny, &out), 0) << out;
  EXPECT_TRUE(last_json_line(out)["settings"]["up"].is_null());
  ASSERT_EQ(test::run(test::cli() + " generate " + dir + "/y.xyz -o " + dir + "/y.obj --up y --json" + kTiny, &out), 0)
      << out;
  EXPECT_EQ(last_json_line(out)["settings"]["up"], "y");
  EXPECT_EQ(last_json_line(out)["settings"]["model_up"], "z");
  const Mesh a = read_mesh(dir + "/z.obj"), b = read_mesh(dir + "/y.obj");
  ASSERT_GT(a.F.size(), 0u);
  ASSERT_EQ(a.V.size(), b.V.size());
  ASSERT_EQ(a.F, b.F);
  for (size_t i = 0; i < a.V.size(); ++i) {
    EXPECT_NEAR(b.V[i][0], a.V[i][0], 1e-6) << i;
    EXPECT_NEAR(b.V[i][1], a.V[i][2], 1e-6) << i;
    EXPECT_NEAR(b.V[i][2], -a.V[i][1], 1e-6) << i;
  }
  // Without --up the Y-up cloud is taken as it is: another input, another result.
  ASSERT_EQ(test::run(test::cli() + " generate " + dir + "/y.xyz -o " + dir + "/as_is.obj" + kTiny, &out), 0) << out;
  EXPECT_NE(read_mesh(dir + "/as_is.obj").V, b.V);
  EXPECT_EQ(test::run(test::cli() + " generate " + kNut + " -o " + dir + "/x.obj --up x" + kTiny + " 2>&1", &out), 2);
}

// Counts from the command line get ranges (exit 2 naming the range) instead of a bad_alloc
// (--points 2147483648), a hang (--max-steps -1) or silent acceptance (--points -5).
TEST(CliGenerate, OptionRangesAreChecked) {
  const std::string dir = test::temp_dir();
  for (const std::string bad : {"--points 2147483648", "--points 1e9", "--points -5", "--max-steps -1", "--max-faces -3",
                                "--decimate -1"}) {
    std::string out;
    EXPECT_EQ(test::run(test::cli() + " generate " + kNut + " -o " + dir + "/o.obj " + bad + kTiny + " 2>&1", &out), 2)
        << bad << ": " << out;
    EXPECT_NE(out.find("not in range"), std::string::npos) << bad << ": " << out;
    EXPECT_FALSE(fs::exists(dir + "/o.obj"));
  }
  std::string out;
  EXPECT_EQ(test::run(test::cli() + " eval " + kNut + " " + kNut + " --points 1000000000 2>&1", &out), 2) << out;
  EXPECT_NE(out.find("not in range"), std::string::npos) << out;
  EXPECT_EQ(test::run(test::cli() + " render " + kNut + " -o " + dir + "/r.png --size 100000 2>&1", &out), 2) << out;
  // The output may not be the input.
  fs::copy_file(kNut, dir + "/in.obj");
  const std::string before = read_file(dir + "/in.obj");
  EXPECT_EQ(test::run(test::cli() + " generate " + dir + "/in.obj -o " + dir + "/in.obj" + kTiny + " 2>&1", &out), 2) << out;
  EXPECT_NE(out.find("the output is the input"), std::string::npos) << out;
  EXPECT_EQ(read_file(dir + "/in.obj"), before);
}

// Several inputs and a folder in one run: one output per input in the output folder, one
// JSON line each; two inputs with one name are refused before any work.
TEST(CliGenerate, SeveralInputsAndFolders) {
  const std::string dir = test::temp_dir();
  fs::create_directories(dir + "/in");
  fs::copy_file(kNut, dir + "/in/first.obj");
  fs::copy_file(kNut, dir + "/in/second.obj");
  std::ofstream(dir + "/in/notes.txt") << "not a mesh\n";
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " generate " + dir + "/in " + kNut + " -o " + dir + "/out --json" + kTiny, &out), 0)
      << out;
  for (const char* n : {"first", "second", "objaverse_nut"})
    EXPECT_GT(read_mesh(dir + "/out/" + n + ".obj").F.size(), 0u) << n;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 3) << out;
  EXPECT_EQ(test::run(test::cli() + " generate " + kNut + " " + dir + "/in/first.obj " + kNut + " -o " + dir +
                          "/out2" + kTiny + " 2>&1",
                      &out),
            2);
  EXPECT_NE(out.find("would both write objaverse_nut.obj"), std::string::npos) << out;
  EXPECT_EQ(test::run(test::cli() + " generate " + kNut + " " + dir + "/in/first.obj -o " + dir + "/x.obj" + kTiny +
                          " 2>&1",
                      &out),
            2);
  EXPECT_NE(out.find("the output must be a folder"), std::string::npos) << out;
}

// --version 7bit / 9bit: the reference inference.py's input preparation; explicit options
// win; decimation says what it did.
TEST(CliGenerate, VersionPresets) {
  const std::string dir = test::temp_dir();
  const std::string cat = test::shared_dir() + "/meshes/luma_cat.glb";
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " generate " + cat + " -o " + dir + "/c.obj --version 9bit --json" +
                          " --model random:tiny:5 --max-steps 60 2>&1",
                      &out),
            0)
      << out;
  nlohmann::json j = last_json_line(out);
  EXPECT_EQ(j["settings"]["sampling"], "fps");
  EXPECT_EQ(j["settings"]["points"], 4096);
  EXPECT_EQ(j["settings"]["decimate"], 6000);
  EXPECT_TRUE(j["settings"]["keep_border"].get<bool>());
  EXPECT_GT(j["input_faces"].get<int>(), 6000);
  EXPECT_LE(j["decimated_faces"].get<int>(), 6000);
  EXPECT_NE(out.find("decimate: " + std::to_string(j["input_faces"].get<int>()) + " -> "), std::string::npos) << out;
  ASSERT_EQ(test::run(test::cli() + " generate " + cat + " -o " + dir + "/d.glb --version 7bit --sampling fps --json" +
                          kTiny,
                      &out),
            0)
      << out;
  j = last_json_line(out);
  EXPECT_EQ(j["settings"]["sampling"], "fps");  // explicit beats the preset
  EXPECT_FALSE(j["settings"]["keep_border"].get<bool>());
  std::string glb;
  ASSERT_EQ(test::run("head -c 3000 " + dir + "/d.glb | grep -a -o '\"extras\":{[^}]*}'", &glb), 0);
  EXPECT_NE(glb.find("\"seed\":\"0\""), std::string::npos) << glb;
  EXPECT_NE(glb.find("\"generator\":\"treemesh generate"), std::string::npos) << glb;
}

// --samples N writes OUT_k for seeds SEED+k of one point cloud, each the file --seed SEED+k
// gives for those points alone; --best-of N writes one of them (the closest to the points,
// named in --json); --trace writes one JSON line per step; wrong uses are one-line errors.
TEST(CliGenerate, SamplesBestOfAndTrace) {
  const std::string dir = test::temp_dir();
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " generate " + kNut + " -o " + dir + "/p.obj --save-points " + dir + "/pts.ply" +
                          kTiny + " > /dev/null 2>&1"),
            0);
  const std::string cloud = dir + "/pts.ply";
  ASSERT_EQ(test::run(test::cli() + " generate " + cloud + " -o " + dir + "/s.obj --samples 3 --seed 4" + kTiny +
                          " --json 2>&1",
                      &out),
            0)
      << out;
  auto body = [](const std::string& path) {  // the mesh lines, without the provenance header
    std::ifstream f(path);
    std::string all, line;
    while (std::getline(f, line))
      if (!line.empty() && line[0] != '#') all += line + "\n";
    return all;
  };
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(fs::exists(dir + "/s_" + std::to_string(k) + ".obj")) << out;
    const std::string alone = dir + "/alone" + std::to_string(k) + ".obj";
    ASSERT_EQ(test::run(test::cli() + " generate " + cloud + " -o " + alone + " --seed " + std::to_string(4 + k) + kTiny),
              0);
    EXPECT_EQ(body(dir + "/s_" + std::to_string(k) + ".obj"), body(alone)) << "sample " << k;
  }
  EXPECT_FALSE(fs::exists(dir + "/s.obj"));
  ASSERT_EQ(test::run(test::cli() + " generate " + cloud + " -o " + dir + "/best.obj --best-of 3 --seed 4" + kTiny +
                          " --json --trace " + dir + "/t.jsonl 2>&1",
                      &out),
            0)
      << out;
  const nlohmann::json j = last_json_line(out);
  ASSERT_TRUE(j.contains("sample")) << out;
  const int best = j["sample"].get<int>();
  EXPECT_GT(j["chamfer_to_points"].get<double>(), 0);
  EXPECT_EQ(body(dir + "/best.obj"), body(dir + "/s_" + std::to_string(best) + ".obj"));
  std::ifstream trace(dir + "/t.jsonl");
  int lines = 0, of_best = 0;
  for (std::string line; std::getline(trace, line); ++lines) {
    const auto t = nlohmann::json::parse(line);
    ASSERT_TRUE(t.contains("z_top") && t.contains("target") && t.contains("stop_logit")) << line;
    of_best += t["sample"].get<int>() == best;
  }
  EXPECT_EQ(of_best, j["steps"].get<int>());
  EXPECT_GE(lines, 3 * 3);
  // usage errors
  EXPECT_EQ(test::run(test::cli() + " generate " + cloud + " -o " + dir + "/x.obj --samples 2 --best-of 2" + kTiny +
                          " 2>&1",
                      &out),
            2)
      << out;
  EXPECT_NE(test::run(test::cli() + " generate " + cloud + " " + kNut + " -o " + dir + "/many --trace " + dir +
                          "/t2.jsonl" + kTiny + " 2>&1",
                      &out),
            0);
  EXPECT_NE(out.find("--trace"), std::string::npos) << out;
  EXPECT_NE(test::run(test::cli() + " generate " + cloud + " -o " + dir + "/x.obj --samples 17" + kTiny + " 2>&1", &out), 0);
}
