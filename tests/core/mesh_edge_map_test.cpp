// build_edge_map (edge_map.hpp) on hand-made cases and real meshes, against an independent
// brute-force map.
#include <gtest/gtest.h>

#include <map>
#include <random>

#include "test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/edge_map.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"

namespace treemesh {
namespace {

// Undirected edge -> its half-edges in increasing order, by a std::map (no counting sort).
std::map<std::pair<int32_t, int32_t>, std::vector<int32_t>> brute_force(const std::vector<Face>& F) {
  std::map<std::pair<int32_t, int32_t>, std::vector<int32_t>> edges;
  for (int32_t f = 0; f < int32_t(F.size()); ++f)
    for (int k = 0; k < 3; ++k) {
      int32_t a = F[f][k], b = F[f][(k + 1) % 3];
      edges[{std::min(a, b), std::max(a, b)}].push_back(3 * f + k);
    }
  return edges;
}

// Checks every field of the map against the brute force; returns the number of edges with
// one, two and three or more half-edges.
std::array<int64_t, 3> check_against_brute_force(const std::vector<Face>& F, int32_t nv) {
  const EdgeMap em = build_edge_map(F, nv);
  const auto bf = brute_force(F);
  std::array<int64_t, 3> counts{0, 0, 0};
  EXPECT_EQ(size_t(em.num_edges()), bf.size());
  EXPECT_EQ(em.start.size(), bf.size() + 1);
  EXPECT_EQ(em.uses.size(), 3 * F.size());
  EXPECT_EQ(em.edge_of.size(), 3 * F.size());
  EXPECT_EQ(em.forward.size(), 3 * F.size());
  if (size_t(em.num_edges()) != bf.size()) return counts;
  int32_t e = 0;
  for (const auto& [key, hs] : bf) {
    EXPECT_EQ(em.E[e][0], key.first);
    EXPECT_EQ(em.E[e][1], key.second);
    EXPECT_EQ(em.count(e), int32_t(hs.size()));
    for (int32_t i = 0; i < em.count(e) && i < int32_t(hs.size()); ++i) {
      const int32_t h = em.use(e, i);
      EXPECT_EQ(h, hs[i]);
      EXPECT_EQ(em.edge_of[h], e);
      const int32_t tail = F[EdgeMap::face(h)][h % 3], head = F[EdgeMap::face(h)][EdgeMap::next(h) % 3];
      EXPECT_EQ(bool(em.forward[h]), tail < head);
    }
    ++counts[std::min<size_t>(hs.size(), 3) - 1];
    ++e;
  }
  return counts;
}

TEST(MeshEdgeMap, TwoTrianglesShareOneEdgeOppositeWays) {
  std::vector<Face> F = {{0, 1, 2}, {2, 1, 3}};
  EdgeMap em = build_edge_map(F, 4);
  ASSERT_EQ(em.num_edges(), 5);
  const std::vector<std::array<int32_t, 2>> E = {{0, 1}, {0, 2}, {1, 2}, {1, 3}, {2, 3}};
  EXPECT_EQ(em.E, E);
  EXPECT_EQ(em.start, (std::vector<int32_t>{0, 1, 2, 4, 5, 6}));
  // edge (1, 2): face 0 runs 1 -> 2 (half-edge 1), face 1 runs 2 -> 1 (half-edge 3)
  EXPECT_EQ(em.use(2, 0), 1);
  EXPECT_EQ(em.use(2, 1), 3);
  EXPECT_TRUE(em.forward[1]);
  EXPECT_FALSE(em.forward[3]);
  EXPECT_EQ(em.edge_of[1], 2);
  EXPECT_EQ(em.edge_of[3], 2);
  EXPECT_EQ(em.count(0), 1);  // boundary
}

TEST(MeshEdgeMap, FlippedFaceRunsTheSharedEdgeTheSameWay) {
  std::vector<Face> F = {{0, 1, 2}, {1, 2, 3}};  // second face wound against the first
  EdgeMap em = build_edge_map(F, 4);
  const int32_t e = em.edge_of[1];
  ASSERT_EQ(em.count(e), 2);
  EXPECT_EQ(em.forward[em.use(e, 0)], em.forward[em.use(e, 1)]);
}

TEST(MeshEdgeMap, NonManifoldEdgeHasThreeHalfEdges) {
  // a fin: three triangles on the edge (0, 1)
  std::vector<Face> F = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  EdgeMap em = build_edge_map(F, 5);
  const int32_t e = em.edge_of[0];
  EXPECT_EQ(em.E[e], (std::array<int32_t, 2>{0, 1}));
  ASSERT_EQ(em.count(e), 3);
  EXPECT_EQ(em.use(e, 0), 0);
  EXPECT_EQ(em.use(e, 1), 3);
  EXPECT_EQ(em.use(e, 2), 6);
  EXPECT_EQ(check_against_brute_force(F, 5), (std::array<int64_t, 3>{6, 0, 1}));
}

TEST(MeshEdgeMap, RepeatedCornerIsAnEdgeFromAVertexToItself) {
  std::vector<Face> F = {{0, 0, 1}};
  EdgeMap em = build_edge_map(F, 2);
  ASSERT_EQ(em.num_edges(), 2);
  EXPECT_EQ(em.E[0], (std::array<int32_t, 2>{0, 0}));
  EXPECT_FALSE(em.forward[0]);
  EXPECT_EQ(em.count(1), 2);  // (0, 1) and (1, 0), both of face 0
  check_against_brute_force(F, 2);
}

TEST(MeshEdgeMap, EmptyAndBadInput) {
  EdgeMap em = build_edge_map({}, 0);
  EXPECT_EQ(em.num_edges(), 0);
  EXPECT_EQ(em.start, std::vector<int32_t>{0});
  try {
    build_edge_map({{0, 1, 2}, {2, 1, 7}}, 4);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "edge map: face 1 has corner 7 outside [0, 4)");
  }
  EXPECT_THROW(build_edge_map({{0, -1, 2}}, 4), Error);
}

TEST(MeshEdgeMap, RealMeshesMatchTheBruteForce) {
  for (const char* name : {"objaverse_nut.obj", "objaverse_pig.obj", "luma_bunny.glb", "luma_helmet.glb"}) {
    SCOPED_TRACE(name);
    Mesh m = read_mesh(test::shared_dir() + "/meshes/" + name);
    const int32_t nv = int32_t(m.V.size());
    check_against_brute_force(m.F, nv);
    // On the coarse grid parts touch: non-manifold edges appear and must still be counted right.
    normalize(m);
    QuantMesh q = quantize_and_clean(m, 5);
    check_against_brute_force(q.F, int32_t(q.V.size()));
  }
  // the nut is a closed, manifold surface: every edge has two faces
  Mesh nut = read_mesh(test::shared_dir() + "/meshes/objaverse_nut.obj");
  auto counts = check_against_brute_force(nut.F, int32_t(nut.V.size()));
  EXPECT_EQ(counts[0], 0);
  EXPECT_EQ(counts[2], 0);
  EXPECT_EQ(2 * counts[1], 3 * int64_t(nut.F.size()));
}

TEST(MeshEdgeMap, ShuffledFacesGiveTheSameEdges) {
  Mesh m = read_mesh(test::shared_dir() + "/meshes/objaverse_pig.obj");
  std::vector<Face> F = m.F;
  std::mt19937 rng(3);
  std::shuffle(F.begin(), F.end(), rng);
  for (Face& f : F) std::rotate(f.begin(), f.begin() + rng() % 3, f.end());
  const EdgeMap a = build_edge_map(m.F, int32_t(m.V.size())), b = build_edge_map(F, int32_t(m.V.size()));
  EXPECT_EQ(a.E, b.E);
  EXPECT_EQ(a.start, b.start);
  check_against_brute_force(F, int32_t(m.V.size()));
}

}  // namespace
}  // namespace treemesh
