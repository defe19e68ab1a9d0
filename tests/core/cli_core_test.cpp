// The core subcommands end to end, and their behaviour on bad input: one-line error,
// non-zero exit, no output file left behind.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_util.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/sequence_file.hpp"

using namespace treemesh;
namespace fs = std::filesystem;

namespace {

std::string nut() { return test::shared_dir() + "/meshes/objaverse_nut.obj"; }

void write_text(const std::string& path, const std::string& s) { std::ofstream(path, std::ios::binary) << s; }

// A failing command prints exactly one "treemesh: error:" line naming `where`.
void expect_one_line_error(const std::string& cmd, const std::string& where, const std::string& out_file = "") {
  std::string out;
  int rc = test::run(cmd, &out);
  EXPECT_NE(rc, 0) << cmd;
  EXPECT_LT(rc, 128) << "crashed: " << cmd << "\n" << out;
  EXPECT_EQ(out.rfind("treemesh: error: ", 0), 0u) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_NE(out.find(where), std::string::npos) << "error does not name " << where << ": " << out;
  if (!out_file.empty()) {
    EXPECT_FALSE(fs::exists(out_file)) << "partial output left: " << out_file;
    for (auto& e : fs::directory_iterator(fs::path(out_file).parent_path()))
      EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << "temp file left: " << e.path();
  }
}

TEST(Cli, TokenizeDetokenizeRoundTripThroughBothFormats) {
  const std::string dir = test::temp_dir();
  for (const char* ext : {".json", ".tmsq"}) {
    const std::string seq = dir + "/nut" + ext, mesh = dir + "/nut" + std::string(ext) + ".obj";
    ASSERT_EQ(test::run(test::cli() + " tokenize -q " + nut() + " -o " + seq), 0);
    ASSERT_EQ(test::run(test::cli() + " detokenize " + seq + " -o " + mesh), 0);
    // The decoded mesh, quantized again, has the same faces as the tokenized one: the same
    // corner positions with the same winding (the mesh file may number them differently).
    SequenceFile s = read_sequence_file(seq);
    EXPECT_EQ(s.traversal.size(), 1358);
    Mesh back = read_mesh(mesh);
    EXPECT_EQ(back.F.size(), 678u);
    std::vector<IVec3> grid(back.V.size());
    for (size_t i = 0; i < back.V.size(); ++i)
      for (int k = 0; k < 3; ++k) grid[i][k] = quantize_coord(back.V[i][k], s.mesh.bits);
    EXPECT_TRUE(test::position_faces(grid, back.F) == test::position_faces(s.mesh.V, s.mesh.F)) << ext;
  }
  // JSON and binary hold the same content.
  SequenceFile a = read_sequence_file(dir + "/nut.json"), b = read_sequence_file(dir + "/nut.tmsq");
  EXPECT_EQ(a.mesh.V, b.mesh.V);
  EXPECT_EQ(a.mesh.F, b.mesh.F);
  ASSERT_EQ(a.traversal.components.size(), b.traversal.components.size());
  EXPECT_EQ(a.traversal.components[0].inputs, b.traversal.components[0].inputs);
  EXPECT_EQ(a.traversal.components[0].targets, b.traversal.components[0].targets);
  EXPECT_LT(fs::file_size(dir + "/nut.tmsq"), fs::file_size(dir + "/nut.json") / 2);
}

TEST(Cli, GoldenFileTokenizesWithNoNormalize) {
  // The golden vertices, dequantized and written as OBJ, tokenize with --no-normalize to
  // exactly the golden traversal.
  const std::string dir = test::temp_dir();
  SequenceFile g = read_sequence_file(test::shared_dir() + "/golden/official_sequence_nut.json");
  write_mesh(dequantize(g.mesh), dir + "/golden.obj");
  ASSERT_EQ(test::run(test::cli() + " tokenize -q --no-normalize " + dir + "/golden.obj -o " + dir + "/g.json"), 0);
  SequenceFile s = read_sequence_file(dir + "/g.json");
  ASSERT_EQ(s.traversal.components.size(), 1u);
  EXPECT_EQ(s.traversal.components[0].targets, g.traversal.components[0].targets);
  EXPECT_EQ(s.traversal.components[0].inputs, g.traversal.components[0].inputs);
}

TEST(Cli, InspectJson) {
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " inspect --json " + nut() + " 2>/dev/null", &out), 0);
  auto j = nlohmann::json::parse(out);
  ASSERT_EQ(j.size(), 1u);
  EXPECT_EQ(j[0]["cleaned"]["faces"], 678);
  EXPECT_EQ(j[0]["tree_length"], 1358);
  EXPECT_EQ(j[0]["naive_length"], 678 * 9);
  EXPECT_EQ(j[0]["tokenizable"], true);
  EXPECT_EQ(j[0]["closed"], true);
}

TEST(Cli, BenchTokenizeJson) {
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " bench tokenize --repeats 3 --json " + nut() + " 2>/dev/null", &out), 0);
  auto j = nlohmann::json::parse(out);
  EXPECT_GT(j["encode_faces_per_s"].get<double>(), 0);
  EXPECT_GT(j["decode_faces_per_s"].get<double>(), 0);
}

TEST(Cli, BadMeshInputs) {
  const std::string dir = test::temp_dir(), out = dir + "/out.json";
  expect_one_line_error(test::cli() + " tokenize " + dir + "/missing.obj -o " + out, "missing.obj", out);
  write_text(dir + "/empty.obj", "");
  expect_one_line_error(test::cli() + " tokenize " + dir + "/empty.obj -o " + out, "empty.obj", out);
  write_text(dir + "/garbage.ply", "ply\nformat ascii 1.0\nelement vertex 99999999999\nend_header\n1 2 3\n");
  expect_one_line_error(test::cli() + " tokenize " + dir + "/garbage.ply -o " + out, "garbage.ply", out);
  write_text(dir + "/nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
  expect_one_line_error(test::cli() + " tokenize " + dir + "/nan.obj -o " + out, "nan.obj", out);
  write_text(dir + "/flat.obj", "v 0 0 0\nv 1 0 0\nv 0 0 0\nf 1 2 3\n");  // degenerate only
  expect_one_line_error(test::cli() + " tokenize " + dir + "/flat.obj -o " + out, "flat.obj", out);
  // Two triangles sharing an edge with the same direction: inconsistent winding.
  write_text(dir + "/flip.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nf 1 2 3\nf 1 2 4\n");
  expect_one_line_error(test::cli() + " tokenize " + dir + "/flip.obj -o " + out, "directed edge", out);
  // Two fans meeting at one vertex.
  write_text(dir + "/bowtie.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv -1 0 1\nv 0 -1 1\nf 1 2 3\nf 1 4 5\n");
  expect_one_line_error(test::cli() + " tokenize " + dir + "/bowtie.obj -o " + out, "boundary fans", out);
}

// Counts a user types are bounded before any work: each once ran out of memory, ran for hours
// or did nothing with exit 0 (issue "hostile inputs, round two"). Exit 2, one line naming the
// option, nothing written.
TEST(Cli, CountOptionsAreBoundedBeforeAnyWork) {
  const std::string dir = test::temp_dir(), src = test::fixtures_dir() + "/dataset/corpus";
  const struct {
    std::string args, option, out;
  } cases[] = {
      {"view " + nut() + " --points " + nut() + " --sample 1000000000 -o " + dir + "/v.html", "--sample", dir + "/v.html"},
      {"dataset synth --count 1000000000000 -o " + dir + "/s", "--count", dir + "/s"},
      {"dataset synth --count -5 -o " + dir + "/s", "--count", dir + "/s"},
      {"dataset synth --gallery " + dir + "/g.png --columns 100000000", "--columns", dir + "/g.png"},
      {"dataset synth --gallery " + dir + "/g.png --columns -1", "--columns", dir + "/g.png"},
      {"dataset build " + src + " -o " + dir + "/b --min-faces -3", "--min-faces", dir + "/b"},
      {"dataset build " + src + " -o " + dir + "/b --max-faces -1", "--max-faces", dir + "/b"},
      {"dataset build " + src + " -o " + dir + "/b --threads 100000", "--threads", dir + "/b"},
      {"dataset export " + src + " -o " + dir + "/e --limit -1", "--limit", dir + "/e"},
  };
  for (const auto& c : cases) {
    std::string out;
    EXPECT_EQ(test::run(test::cli() + " " + c.args, &out), 2) << c.args << "\n" << out;
    EXPECT_EQ(out.rfind("treemesh: error: ", 0), 0u) << out;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
    EXPECT_NE(out.find(c.option), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(c.out)) << c.args;
  }
}

TEST(Cli, WrongBitDepthIsAUsageError) {
  std::string out;
  EXPECT_NE(test::run(test::cli() + " tokenize --bits 12 " + nut() + " -o /tmp/x.json", &out), 0);
  EXPECT_NE(out.find("bits"), std::string::npos) << out;
}

TEST(Cli, BadSequenceInputs) {
  const std::string dir = test::temp_dir(), out = dir + "/out.obj";
  ASSERT_EQ(test::run(test::cli() + " tokenize -q " + nut() + " -o " + dir + "/nut.tmsq"), 0);
  ASSERT_EQ(test::run(test::cli() + " tokenize -q " + nut() + " -o " + dir + "/nut.json"), 0);
  const std::string bin = read_file(dir + "/nut.tmsq"), js = read_file(dir + "/nut.json");
  write_text(dir + "/trunc.tmsq", bin.substr(0, bin.size() / 2));
  expect_one_line_error(test::cli() + " detokenize " + dir + "/trunc.tmsq -o " + out, "trunc.tmsq", out);
  write_text(dir + "/trunc.json", js.substr(0, js.size() / 2));
  expect_one_line_error(test::cli() + " detokenize " + dir + "/trunc.json -o " + out, "trunc.json", out);
  write_text(dir + "/noise.json", "hello");
  expect_one_line_error(test::cli() + " detokenize " + dir + "/noise.json -o " + out, "noise.json", out);
  // A well-formed file whose targets are garbage: refused, then written with --lenient.
  auto j = nlohmann::json::parse(js);
  auto& t = j["components"][0]["targets"];
  for (size_t i = 10; i < t.size(); i += 7) t[i] = 100000;
  write_text(dir + "/bad.json", j.dump());
  expect_one_line_error(test::cli() + " detokenize " + dir + "/bad.json -o " + out, "bad.json", out);
  EXPECT_EQ(test::run(test::cli() + " detokenize --lenient " + dir + "/bad.json -o " + out + " 2>/dev/null"), 0);
  EXPECT_TRUE(fs::exists(out));
}

}  // namespace
