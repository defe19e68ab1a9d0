// Mesh reading and writing: OBJ / PLY / GLB round trips, the game formats through
// read_mesh, and atomic writes.
#include <gtest/gtest.h>

#include <filesystem>

#include "test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"

using namespace treemesh;

namespace {

TEST(MeshIo, WrittenFormatsReadBackTheSameMesh) {
  Mesh m = read_mesh(test::shared_dir() + "/meshes/objaverse_nut.obj");
  validate(m);
  const std::string dir = test::temp_dir();
  for (const char* ext : {".obj", ".ply", ".glb"}) {
    const std::string path = dir + "/nut" + ext;
    write_mesh(m, path);
    Mesh back = read_mesh(path);
    validate(back);
    ASSERT_EQ(back.F.size(), m.F.size()) << ext;
    ASSERT_EQ(back.V.size(), m.V.size()) << ext;
    for (size_t f = 0; f < m.F.size(); f += 37)
      for (int k = 0; k < 3; ++k)
        for (int c = 0; c < 3; ++c)
          EXPECT_NEAR(back.V[back.F[f][k]][c], m.V[m.F[f][k]][c], 1e-6) << ext << " face " << f;
  }
  for (auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos);
}

TEST(MeshIo, GameFormatsGoThroughReadMesh) {
  for (const char* name : {"0ad_kart_s_wall_s.pmd", "megaglest_stone3.g3d", "stk_tire.spm"}) {
    Mesh m = read_mesh(test::fixtures_dir() + "/dataset/real/" + name);
    validate(m);
    EXPECT_GT(m.F.size(), 10u) << name;
  }
}

TEST(MeshIo, UnknownOutputFormatIsRefused) {
  Mesh m = read_mesh(test::shared_dir() + "/meshes/objaverse_nut.obj");
  EXPECT_THROW(write_mesh(m, test::temp_dir() + "/x.stl"), Error);
}

TEST(MeshIo, HostileHeaderCountsFailFast) {
  // assimp's own test file declares 3.5 billion vertices in 309 bytes.
  const std::string f = "/usr/share/assimp/models/invalid/OutOfMemory.off";
  if (!std::filesystem::exists(f)) GTEST_SKIP();
  EXPECT_THROW(read_mesh(f), Error);
}

}  // namespace
