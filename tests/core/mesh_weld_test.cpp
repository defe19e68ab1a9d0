// weld_positions / weld_mesh (weld.hpp): both numberings, exact equality, real meshes.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/weld.hpp"

namespace treemesh {
namespace {

TEST(MeshWeld, BothNumberings) {
  const std::vector<Vec3> V = {{1, 0, 0}, {0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {0, 0, 0}};
  Weld first = weld_positions(V, WeldOrder::FirstOccurrence);
  EXPECT_EQ(first.remap, (std::vector<int32_t>{0, 1, 0, 2, 1}));
  EXPECT_EQ(first.first, (std::vector<int32_t>{0, 1, 3}));
  Weld sorted = weld_positions(V, WeldOrder::Sorted);  // (0,0,0) < (0,2,0) < (1,0,0)
  EXPECT_EQ(sorted.remap, (std::vector<int32_t>{2, 0, 2, 1, 0}));
  EXPECT_EQ(sorted.first, (std::vector<int32_t>{1, 3, 0}));
  EXPECT_EQ(weld_positions(std::vector<Vec3>{}).size(), 0);
}

TEST(MeshWeld, EqualityIsExact) {
  // -0 and +0 are one position; the next double after 1 is another
  const std::vector<Vec3> V = {{-0.0, 1, 1}, {0.0, 1, 1}, {0, 1, std::nextafter(1.0, 2.0)}};
  Weld w = weld_positions(V);
  EXPECT_EQ(w.remap, (std::vector<int32_t>{0, 0, 1}));
  EXPECT_TRUE(std::signbit(V[w.first[0]][0]));  // the lowest vertex's value is kept
  try {
    weld_positions(std::vector<Vec3>{{0, 0, 0}, {0, NAN, 0}});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "weld: vertex 1 has a NaN coordinate");
  }
}

TEST(MeshWeld, GridCells) {
  const std::vector<IVec3> V = {{3, 4, 5}, {3, 4, 6}, {3, 4, 5}, {0, 0, 0}};
  Weld w = weld_positions(V);
  EXPECT_EQ(w.remap, (std::vector<int32_t>{0, 1, 0, 2}));
  EXPECT_EQ(w.first, (std::vector<int32_t>{0, 1, 3}));
  // packed words (small non-negative cells) and records (anything else) sort alike
  std::vector<IVec3> off = V;
  off.push_back({-1, 4, 5});
  off.push_back({3, 4, 5});
  Weld s = weld_positions(off, WeldOrder::Sorted);
  EXPECT_EQ(s.remap, (std::vector<int32_t>{2, 3, 2, 1, 0, 2}));
  EXPECT_EQ(weld_positions(V, WeldOrder::Sorted).remap, (std::vector<int32_t>{1, 2, 1, 0}));
  EXPECT_EQ(weld_positions(std::vector<IVec3>{{1 << 30, 0, 0}, {1 << 30, 0, 0}}).size(), 1);
}

TEST(MeshWeld, WeldMeshReindexesFaces) {
  Mesh m;
  m.V = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  m.F = {{0, 1, 2}, {3, 5, 4}};
  Mesh w = weld_mesh(m);
  EXPECT_EQ(w.V, (std::vector<Vec3>{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}));
  EXPECT_EQ(w.F, (std::vector<Face>{{0, 1, 2}, {1, 3, 2}}));
  m.F.push_back({0, 1, 6});
  EXPECT_THROW(weld_mesh(m), Error);
}

TEST(MeshWeld, SplitRealMeshWeldsBackToTheFile) {
  // read_mesh welds already; giving every face its own vertices and welding again must give
  // the same distinct positions, counted independently with a std::map
  for (const char* name : {"objaverse_nut.obj", "luma_cat.glb"}) {
    SCOPED_TRACE(name);
    const Mesh m = read_mesh(test::shared_dir() + "/meshes/" + name);
    std::map<Vec3, int> distinct;
    for (const Vec3& v : m.V) ++distinct[v];
    EXPECT_EQ(distinct.size(), m.V.size());  // the reader's weld left no duplicate
    Mesh split;
    for (const Face& f : m.F) {
      const int32_t o = int32_t(split.V.size());
      for (int32_t v : f) split.V.push_back(m.V[v]);
      split.F.push_back({o, o + 1, o + 2});
    }
    const Mesh w = weld_mesh(split);
    std::map<Vec3, int> used;
    for (const Face& f : m.F)
      for (int32_t v : f) used[m.V[v]] = 1;
    EXPECT_EQ(w.V.size(), used.size());
    ASSERT_EQ(w.F.size(), m.F.size());
    for (size_t f = 0; f < m.F.size(); ++f)
      for (int k = 0; k < 3; ++k) EXPECT_EQ(w.V[w.F[f][k]], m.V[m.F[f][k]]);
  }
}

}  // namespace
}  // namespace treemesh
