// The format table: one row per extension, lookups by path, and the rows that read_mesh,
// the dataset build and point-cloud detection depend on.
#include <gtest/gtest.h>

#include <set>

#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/formats/game_formats.hpp"

using namespace treemesh;

namespace {

TEST(FormatTable, OneLowerCaseRowPerExtension) {
  std::set<std::string_view> seen;
  for (const MeshFormat& f : mesh_formats()) {
    EXPECT_TRUE(seen.insert(f.extension).second) << f.extension;
    for (char c : f.extension) EXPECT_FALSE(c >= 'A' && c <= 'Z') << f.extension;
    EXPECT_TRUE(f.surfaces || f.read_points) << f.extension << " reads nothing";
    if (f.read_mesh) { EXPECT_EQ(f.up, UpAxis::Z) << f.extension << ": our readers return Z up"; }
  }
  EXPECT_GE(seen.size(), 15u);
}

TEST(FormatTable, LookupByPath) {
  ASSERT_NE(format_of("A/B.G3D"), nullptr);
  EXPECT_EQ(format_of("A/B.G3D")->read_mesh, parse_g3d);
  ASSERT_NE(format_of("dir.pmd/model.glb"), nullptr);  // a dot in a folder is no extension
  EXPECT_EQ(format_of("dir.pmd/model.glb")->extension, "glb");
  EXPECT_EQ(format_of("dir.pmd/model"), nullptr);
  EXPECT_EQ(format_of("model.blend"), nullptr);
  EXPECT_EQ(extension_of("/a/b/Model.OBJ"), "obj");
  EXPECT_EQ(extension_of("/a/b.c/model"), "");
}

TEST(FormatTable, RowsTheCallersRelyOn) {
  EXPECT_EQ(format_of("x.obj")->read_mesh, nullptr);  // assimp
  EXPECT_EQ(format_of("x.obj")->up, UpAxis::Y);
  EXPECT_EQ(format_of("x.stl")->up, UpAxis::Z);
  EXPECT_EQ(format_of("x.spm")->read_mesh, parse_spm);
  EXPECT_EQ(format_of("x.pmd")->read_mesh, parse_pmd);
  EXPECT_TRUE(format_of("x.ply")->surfaces);
  EXPECT_NE(format_of("x.ply")->is_point_cloud, nullptr);  // a PLY is one only without faces
  EXPECT_FALSE(format_of("x.xyz")->surfaces);              // the build does not collect it
  EXPECT_EQ(format_of("x.xyz")->is_point_cloud, nullptr);  // every .xyz is one
}

}  // namespace
