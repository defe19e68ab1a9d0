// build_halfedges / analyze_topology (halfedge.hpp): twins, the issue that blocks
// tokenization, and topology counts.
#include <gtest/gtest.h>

#include "test_util.hpp"
#include "treemesh/mesh/halfedge.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"

namespace treemesh {
namespace {

QuantMesh on_grid(std::vector<Face> F, int nv) {
  QuantMesh q;
  for (int i = 0; i < nv; ++i) q.V.push_back({i, 0, 0});
  q.F = std::move(F);
  return q;
}

TEST(MeshHalfedge, TwinsOfAClosedMeshPairUp) {
  Mesh nut = read_mesh(test::shared_dir() + "/meshes/objaverse_nut.obj");
  normalize(nut);
  QuantMesh q = quantize_and_clean(nut, 7);
  HalfEdgeMesh he;
  ASSERT_FALSE(build_halfedges(q, he).has_value());
  ASSERT_EQ(he.size(), int32_t(3 * q.F.size()));
  for (int32_t h = 0; h < he.size(); ++h) {
    ASSERT_GE(he.twin[h], 0);
    EXPECT_EQ(he.twin[he.twin[h]], h);
    EXPECT_EQ(he.tail[he.twin[h]], he.head[h]);
    EXPECT_EQ(he.head[he.twin[h]], he.tail[h]);
  }
  Topology t = analyze_topology(q);
  EXPECT_TRUE(t.tokenizable());
  EXPECT_TRUE(t.closed);
  EXPECT_EQ(t.boundary_loops, 0);
}

TEST(MeshHalfedge, IssuesNameTheirPlace) {
  HalfEdgeMesh he;
  // face 1 runs (1, 2) the same way as face 0
  auto dup = build_halfedges(on_grid({{0, 1, 2}, {1, 2, 3}}, 4), he);
  ASSERT_TRUE(dup.has_value());
  EXPECT_EQ(dup->kind, ManifoldIssue::DuplicateDirectedEdge);
  EXPECT_EQ(dup->message,
            "directed edge (1, 2) is used by faces 0 and 1: non-manifold edge or inconsistent winding");
  EXPECT_EQ(he.twin[1], -1);  // no half-edge runs (2, 1)
  // two fans meet at vertex 0
  auto bowtie = build_halfedges(on_grid({{0, 1, 2}, {0, 3, 4}}, 5), he);
  ASSERT_TRUE(bowtie.has_value());
  EXPECT_EQ(bowtie->kind, ManifoldIssue::NonManifoldVertex);
  EXPECT_EQ(bowtie->message, "vertex 0 has 2 boundary fans: non-manifold vertex");
  auto range = build_halfedges(on_grid({{0, 1, 2}, {0, 2, 4}}, 4), he);
  ASSERT_TRUE(range.has_value());
  EXPECT_EQ(range->kind, ManifoldIssue::IndexOutOfRange);
  EXPECT_EQ(range->message, "face 1 has corner outside [0, 4)");
  // the lowest duplicated half-edge is reported, not the lowest edge: (0, 3) comes first in
  // edge order (run twice, by faces 2 and 3), but (1, 2) has the lower half-edge (faces 1, 4)
  auto first = build_halfedges(on_grid({{0, 1, 5}, {1, 2, 6}, {3, 0, 7}, {3, 0, 8}, {1, 2, 9}}, 10), he);
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->message,
            "directed edge (1, 2) is used by faces 1 and 4: non-manifold edge or inconsistent winding");
}

TEST(MeshHalfedge, TopologyCountsComponentsAndLoops) {
  Mesh two = concat(grid_mesh(6, 5), open_strip(9), 2.0);
  normalize(two);
  QuantMesh q = quantize_and_clean(two, 8);
  Topology t = analyze_topology(q);
  EXPECT_TRUE(t.tokenizable());
  EXPECT_EQ(t.components, 2);
  EXPECT_EQ(t.boundary_loops, 2);
  EXPECT_FALSE(t.closed);
  EXPECT_EQ(t.boundary_edges, 2 * (6 + 5) + 2 * 9 + 2);  // grid rim + strip rim
}

}  // namespace
}  // namespace treemesh
