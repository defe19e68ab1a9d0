// Half-edges, twins and topology as clients of the edge map (edge_map.hpp): a half-edge's
// twin is the first half-edge of its edge that runs the other way. [O(F) total]
#include "treemesh/mesh/halfedge.hpp"

#include <fmt/format.h>

#include "treemesh/mesh/edge_map.hpp"
#include "treemesh/util/union_find.hpp"

namespace treemesh {

std::optional<ManifoldIssue> build_halfedges(const QuantMesh& m, HalfEdgeMesh& he) {
  const int32_t nv = static_cast<int32_t>(m.V.size());
  const int32_t nh = static_cast<int32_t>(m.F.size() * 3);
  he.num_vertices = nv;
  he.tail.resize(nh);
  he.head.resize(nh);
  he.twin.assign(nh, -1);
  for (int32_t f = 0; f < static_cast<int32_t>(m.F.size()); ++f)
    for (int k = 0; k < 3; ++k) {
      int32_t a = m.F[f][k], b = m.F[f][(k + 1) % 3];
      if (a < 0 || a >= nv || b < 0 || b >= nv)
        return ManifoldIssue{ManifoldIssue::IndexOutOfRange,
                             fmt::format("face {} has corner outside [0, {})", f, nv)};
      he.tail[3 * f + k] = a;
      he.head[3 * f + k] = b;
    }
  const EdgeMap em = build_edge_map(m.F, nv);

  // All twins are found even when an issue exists, so that topology counts stay meaningful.
  // The issue reported is the one at the lowest half-edge that shares its direction with
  // another: the first two half-edges of that direction on its edge.
  int32_t dup_h = -1, dup_g = -1;
  for (int32_t e = 0; e < em.num_edges(); ++e) {
    // first[d]: first half-edge running lo -> hi (d = 1) or hi -> lo (d = 0); second[d] the next
    int32_t first[2] = {-1, -1}, second[2] = {-1, -1};
    for (int32_t i = 0; i < em.count(e); ++i) {
      const int32_t h = em.use(e, i), d = em.forward[h];
      if (first[d] < 0)
        first[d] = h;
      else if (second[d] < 0)
        second[d] = h;
    }
    const bool loop = em.E[e][0] == em.E[e][1];  // every half-edge runs both ways
    for (int32_t i = 0; i < em.count(e); ++i) {
      const int32_t h = em.use(e, i);
      he.twin[h] = loop ? em.use(e, 0) : first[!em.forward[h]];
    }
    for (int d = 0; d < 2; ++d)
      if (second[d] >= 0 && (dup_h < 0 || first[d] < dup_h)) dup_h = first[d], dup_g = second[d];
  }
  std::optional<ManifoldIssue> issue;
  if (dup_h >= 0)
    issue = ManifoldIssue{
        ManifoldIssue::DuplicateDirectedEdge,
        fmt::format("directed edge ({}, {}) is used by faces {} and {}: non-manifold edge "
                    "or inconsistent winding",
                    he.tail[dup_h], he.head[dup_h], dup_h / 3, dup_g / 3)};
  // A vertex with two outgoing boundary half-edges joins two fans of faces at one point.
  std::vector<int32_t> boundary_out(nv, 0);
  for (int32_t h = 0; h < nh; ++h) boundary_out[he.tail[h]] += he.twin[h] < 0;
  for (int32_t v = 0; v < nv && !issue; ++v)
    if (boundary_out[v] > 1)
      issue = ManifoldIssue{ManifoldIssue::NonManifoldVertex,
                            fmt::format("vertex {} has {} boundary fans: non-manifold vertex", v,
                                        boundary_out[v])};
  return issue;
}

Topology analyze_topology(const QuantMesh& m) {
  Topology t;
  HalfEdgeMesh he;
  if (auto issue = build_halfedges(m, he)) {
    t.issues.push_back(*issue);
    // Keep going with the twins found so far so the counts below still mean something.
  }
  const int32_t nh = he.size();
  // Edge-connected components: faces joined across twins.
  UnionFind faces(size_t(nh / 3));
  for (int32_t h = 0; h < nh; ++h)
    if (he.twin[h] >= 0) faces.unite(h / 3, he.twin[h] / 3);
  t.components = faces.sets();
  // Boundary loops: follow boundary half-edges head to tail (one per vertex when manifold).
  std::vector<int32_t> boundary_out(he.num_vertices, -1);
  for (int32_t h = 0; h < nh; ++h)
    if (he.twin[h] < 0) {
      ++t.boundary_edges;
      boundary_out[he.tail[h]] = h;
    }
  std::vector<char> seen(nh, 0);
  for (int32_t h = 0; h < nh; ++h) {
    if (he.twin[h] >= 0 || seen[h]) continue;
    ++t.boundary_loops;
    for (int32_t g = h; g >= 0 && !seen[g]; g = boundary_out[he.head[g]]) seen[g] = 1;
  }
  t.closed = t.boundary_edges == 0;
  return t;
}

}  // namespace treemesh
