#pragma once
// The undirected edges of a triangle list and, for each, the half-edges that run along it
// (libigl's unique_edge_map). It is the one edge adjacency of the library: half-edges and
// twins (halfedge.hpp), winding repair (orient.hpp), the dataset repairs and the mesh
// statistics of eval all read it.
//
// Half-edge h = 3f + k of face f runs F(f, k) -> F(f, (k + 1) % 3); its corner at the tail
// is corner h of the face list. Edges are sorted by (lo, hi) and the half-edges of one edge
// by h (so by face), which makes every client's traversal order deterministic.
#include <array>
#include <cstdint>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// E        #E by 2 unique undirected edges (lo, hi), lo <= hi (lo == hi only for the
//          repeated corner of a degenerate face), sorted lexicographically
// start    #E + 1 offsets: the half-edges of edge e are uses[start[e] .. start[e + 1])
// uses     #H = 3 #F half-edge ids grouped by edge, ascending within an edge
// edge_of  #H: the edge of half-edge h
// forward  #H: whether half-edge h runs lo -> hi (false for lo == hi)
struct EdgeMap {
  std::vector<std::array<int32_t, 2>> E;
  std::vector<int32_t> start;
  std::vector<int32_t> uses;
  std::vector<int32_t> edge_of;
  std::vector<uint8_t> forward;

  int32_t num_edges() const { return static_cast<int32_t>(E.size()); }
  // Number of half-edges (face sides) on edge e: 1 boundary, 2 manifold, 3+ non-manifold.
  int32_t count(int32_t e) const { return start[e + 1] - start[e]; }
  // The i-th half-edge of edge e, i in [0, count(e)).
  int32_t use(int32_t e, int32_t i) const { return uses[start[e] + i]; }
  static int32_t face(int32_t h) { return h / 3; }
  static int32_t next(int32_t h) { return h % 3 == 2 ? h - 2 : h + 1; }
};

// Builds the map of F (#F by 3, corners in [0, num_vertices), 3 #F < 2^31) by two counting
// sorts of the half-edges (by hi, then stably by lo): no hashing, no comparison sort. Throws
// Error naming the first face with a corner out of range. [O(F + V)]
EdgeMap build_edge_map(const std::vector<Face>& F, int32_t num_vertices);

}  // namespace treemesh
