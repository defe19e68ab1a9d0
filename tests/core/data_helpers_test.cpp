// Families, DEP-5 matching, orientation repairs and silhouettes.
#include <gtest/gtest.h>

#include "treemesh/data/debian_copyright.hpp"
#include "treemesh/data/family.hpp"
#include "treemesh/data/repair.hpp"
#include "treemesh/data/silhouette.hpp"
#include "treemesh/mesh/halfedge.hpp"
#include "treemesh/mesh/orient.hpp"
#include "treemesh/mesh/quantize.hpp"

namespace treemesh {
namespace {

TEST(DatasetFamily, StemsDropVariantSuffixes) {
  EXPECT_EQ(family_stem("kart_s_wall_s.dae.cached.pmd"), "kart_s_wall");
  EXPECT_EQ(family_stem("stone3.g3d"), "stone");
  EXPECT_EQ(family_stem("Tree_B_LOD2.obj"), "tree");
  EXPECT_EQ(family_stem("wheel-front-left.spm"), "wheel");
  EXPECT_EQ(family_stem("house.obj"), "house");
  EXPECT_EQ(family_stem("42.obj"), "42");  // nothing left to cut
}

TEST(DatasetFamily, PackageRules) {
  Family u = family_of("megaglest-data", "usr/share/games/megaglest/techs/megapack/factions/tech/units/archer/models/archer_standing.g3d");
  EXPECT_EQ(u.key, "megaglest-data:tech/units/archer");
  EXPECT_TRUE(u.one_per_family);
  EXPECT_EQ(u.preference, 0);
  EXPECT_EQ(family_of("megaglest-data", "x/factions/tech/units/archer/models/archer_attacking.g3d").preference, 1);
  EXPECT_EQ(family_of("supertuxkart-data", "usr/share/games/supertuxkart/data/karts/tux/wheel-rear-right.spm").key,
            "supertuxkart-data:karts/tux");
  EXPECT_EQ(family_of("0ad-data", "public/art/meshes/structural/hele_wall_b.dae.cached.pmd").key,
            "0ad-data:structural/hele_wall");
  EXPECT_NE(family_of("p", "a/tree_1.obj").key, family_of("p", "b/tree_1.obj").key);
}

TEST(DatasetCopyright, LastMatchingStanzaWins) {
  auto c = DebianCopyright::parse(
      "Format: https://www.debian.org/doc/packaging-manuals/copyright-format/1.0/\n\n"
      "Files: *\nCopyright: 2020 Team\nLicense: GPL-3+\n\n"
      "Files: data/models/*.spm\n data/karts/wilber/*\nCopyright: 2011 A\n 2012 B\nLicense: CC-BY-SA-3.0\n"
      " full text of the licence\n\n"
      "Files: data/models/tire.spm\nCopyright: 2013 C\nLicense: CC0\n\n"
      "License: GPL-3+\n text\n");
  ASSERT_EQ(c.stanzas().size(), 3u);
  EXPECT_EQ(c.main_license(), "GPL-3+");
  EXPECT_EQ(c.find("usr/share/games/supertuxkart/data/models/banana.spm")->license, "CC-BY-SA-3.0");
  EXPECT_EQ(c.find("usr/share/games/supertuxkart/data/models/banana.spm")->copyright, "2011 A\n2012 B");
  EXPECT_EQ(c.find("usr/share/games/supertuxkart/data/models/tire.spm")->license, "CC0");
  EXPECT_EQ(c.find("usr/share/games/supertuxkart/data/karts/wilber/w.spm")->license, "CC-BY-SA-3.0");
  EXPECT_EQ(c.find("usr/share/games/supertuxkart/data/tracks/x.spm")->license, "GPL-3+");
  EXPECT_TRUE(dep5_glob_match("a/*/c?.txt", "a/b/d/c1.txt"));
  EXPECT_FALSE(dep5_glob_match("a/*.txt", "a/b.png"));
  EXPECT_TRUE(DebianCopyright::parse("not a copyright file").stanzas().empty());
}

QuantMesh octahedron() {
  QuantMesh q;
  q.bits = 7;
  q.V = {{63, 63, 0}, {126, 63, 63}, {63, 126, 63}, {0, 63, 63}, {63, 0, 63}, {63, 63, 126}};
  q.F = {{0, 2, 1}, {0, 3, 2}, {0, 4, 3}, {0, 1, 4}, {5, 1, 2}, {5, 2, 3}, {5, 3, 4}, {5, 4, 1}};
  return q;
}

TEST(DatasetRepair, OrientConsistentlyFlipsTheMinority) {
  QuantMesh q = octahedron();
  ASSERT_TRUE(analyze_topology(clean_and_sort(q)).tokenizable());
  QuantMesh bad = q;
  std::swap(bad.F[2][1], bad.F[2][2]);
  std::swap(bad.F[6][1], bad.F[6][2]);
  EXPECT_FALSE(analyze_topology(clean_and_sort(bad)).tokenizable());
  EXPECT_EQ(fix_winding(bad, WindingPolicy::MajorityOrRefuse), 2);
  EXPECT_EQ(bad.F, q.F);
  EXPECT_EQ(fix_winding(bad, WindingPolicy::MajorityOrRefuse), 0);
  QuantMesh fin = q;  // a third face on edge (0, 1)
  fin.V.push_back({0, 0, 0});
  fin.F.push_back({0, 1, 6});
  EXPECT_EQ(fix_winding(fin, WindingPolicy::MajorityOrRefuse), -1);
}

TEST(DatasetRepair, BackfaceCopiesAreRemoved) {
  QuantMesh q = octahedron();
  q.F.push_back({0, 1, 2});  // back side of face 0
  q.F.push_back({2, 1, 0});  // same winding as face 0 (a plain duplicate): not ours to drop
  EXPECT_EQ(remove_backface_copies(q), 1);
  EXPECT_EQ(q.F.size(), 9u);
}

TEST(DatasetSilhouette, AreasClustersAndIou) {
  QuantMesh q = octahedron();
  Silhouettes s = render_silhouettes(q, 64);
  for (int v = 0; v < 3; ++v) {
    EXPECT_NEAR(s.area[v], 0.5, 0.06);  // a diamond fills half its square
    EXPECT_EQ(s.clusters[v], 1);
  }
  EXPECT_DOUBLE_EQ(silhouette_iou(s, s), 1.0);
  QuantMesh two;  // two small diamonds in opposite corners: two clusters in every view
  two.bits = 7;
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < 6; ++i) two.V.push_back({q.V[i][0] / 4 + c * 90, q.V[i][1] / 4 + c * 90, q.V[i][2] / 4 + c * 90});
  for (int c = 0; c < 2; ++c)
    for (auto f : q.F) two.F.push_back({f[0] + 6 * c, f[1] + 6 * c, f[2] + 6 * c});
  Silhouettes t = render_silhouettes(two, 64);
  for (int v = 0; v < 3; ++v) EXPECT_EQ(t.clusters[v], 2);
  EXPECT_LT(silhouette_iou(s, t), 1.0);
}

}  // namespace
}  // namespace treemesh
