// Outputs that would destroy an input, or that carry the wrong extension, are refused before
// any work (exit 2) by every command that writes a file: `render x.obj -o x.obj` used to
// write a PNG over the mesh. And a sequence with no faces is not written as an empty mesh.
#include <gtest/gtest.h>

#include <filesystem>

#include "test_util.hpp"
#include "treemesh/mesh/io.hpp"

namespace treemesh {
namespace {

namespace fs = std::filesystem;

TEST(CliOutputs, TheInputIsNeverOverwrittenAndExtensionsMatch) {
  const std::string dir = test::temp_dir();
  const std::string nut = dir + "/nut.obj";
  fs::copy_file(test::fixtures_dir() + "/../../examples/objaverse_nut.obj", nut);
  const std::string before = read_file(nut);
  fs::create_symlink(nut, dir + "/alias.obj");
  std::string out;
  ASSERT_EQ(test::run(test::cli() + " tokenize " + nut + " -o " + dir + "/nut.json", &out), 0) << out;
  for (const std::string& cmd : {"render " + nut + " -o " + nut, "render " + nut + " -o " + dir + "/alias.obj",
                                "view " + nut + " -o " + nut, "tokenize " + nut + " -o " + nut,
                                "detokenize " + dir + "/nut.json -o " + dir + "/nut.json",
                                "convert-weights " + nut + " -o " + nut}) {
    EXPECT_EQ(test::run(test::cli() + " " + cmd + " 2>&1", &out), 2) << cmd << ": " << out;
    EXPECT_NE(out.find("treemesh: error: "), std::string::npos) << out;
    EXPECT_EQ(read_file(nut), before) << cmd;
  }
  EXPECT_EQ(test::run(test::cli() + " render " + nut + " -o " + dir + "/r.obj 2>&1", &out), 2) << out;
  EXPECT_NE(out.find("this command writes .png (got .obj)"), std::string::npos) << out;
  EXPECT_EQ(test::run(test::cli() + " view " + nut + " -o " + dir + "/v.png 2>&1", &out), 2) << out;
  EXPECT_FALSE(fs::exists(dir + "/r.obj"));
  EXPECT_FALSE(fs::exists(dir + "/v.png"));
  // The right extensions still work.
  EXPECT_EQ(test::run(test::cli() + " render " + nut + " -o " + dir + "/r.png --size 64", &out), 0) << out;
}

TEST(CliOutputs, ASequenceWithoutFacesIsNotWritten) {
  const std::string dir = test::temp_dir();
  write_file_atomic(dir + "/empty.json",
                    R"({"format":"treemesh-sequence","quant_bits":7,"vertices_q":[],"faces":[],"components":[]})");
  std::string out;
  EXPECT_EQ(test::run(test::cli() + " detokenize " + dir + "/empty.json -o " + dir + "/e.obj 2>&1", &out), 1) << out;
  EXPECT_NE(out.find("no faces"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir + "/e.obj"));
}

}  // namespace
}  // namespace treemesh
