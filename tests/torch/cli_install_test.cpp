// `cmake --install` into a temporary prefix, the prefix moved elsewhere, and `generate` run
// from there without --model: the installed default model, found relative to the executable.
// Also what else the install promises: the core library, headers, CMake package, pkg-config
// file, docs and viewer bundle.
#include <gtest/gtest.h>

#include <filesystem>

#include "core/test_util.hpp"
#include "treemesh/mesh/io.hpp"

namespace fs = std::filesystem;
using namespace treemesh;

TEST(CliInstall, MovedPrefixGeneratesWithTheInstalledDefaultModel) {
  const std::string dir = test::temp_dir();
  std::string out;
  ASSERT_EQ(test::run("cmake --install " + treemesh::test::build_dir() + " --prefix " + dir + "/first > " + dir +
                          "/install.log 2>&1",
                      &out),
            0)
      << test::run("cat " + dir + "/install.log", &out) << out;
  fs::rename(dir + "/first", dir + "/moved");
  const std::string p = dir + "/moved";
  for (const char* f : {"bin/treemesh", "bin/treemesh-full", "share/treemesh/models/default/model.tmw",
                        "share/treemesh/models/default/model.safetensors",
                        "share/treemesh/models/default/MODEL.md", "include/treemesh/mesh/mesh.hpp",
                        "lib/libtreemesh_core.a", "lib/cmake/treemesh/treemeshConfig.cmake",
                        "lib/cmake/treemesh/treemeshTargets.cmake", "lib/pkgconfig/treemesh.pc",
                        "share/doc/treemesh/README.md", "share/doc/treemesh/docs/model.md"})
    EXPECT_TRUE(fs::exists(p + "/" + f)) << f;
  const std::string nut = test::fixtures_dir() + "/../../examples/objaverse_nut.obj";
  ASSERT_EQ(test::run("cd " + dir + " && env -u TREEMESH_MODEL " + p + "/bin/treemesh generate " + nut +
                          " -o gen.obj --max-steps 40 2>&1",
                      &out),
            0)
      << out;
  EXPECT_NE(out.find("model: " + p + "/share/treemesh/models/default/model.tmw (installed default)"), std::string::npos)
      << out;
  EXPECT_GT(read_mesh(dir + "/gen.obj").F.size(), 0u);
  // pkg-config finds the moved prefix through ${pcfiledir}
  ASSERT_EQ(test::run("PKG_CONFIG_PATH=" + p + "/lib/pkgconfig pkg-config --cflags treemesh", &out), 0) << out;
  EXPECT_NE(out.find("-I" + p + "/lib/pkgconfig/../../include"), std::string::npos) << out;
}
