// Half-edges and twins without hashing: half-edges are bucketed by tail vertex (counting
// sort), and the twin of (u, v) is looked up in the small bucket of v. [O(F) total]
#include "treemesh/mesh/halfedge.hpp"

#include <fmt/format.h>

#include <numeric>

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
  // CSR buckets of outgoing half-edges per vertex, in half-edge order.
  std::vector<int32_t> start(nv + 1, 0), out(nh);
  for (int32_t h = 0; h < nh; ++h) ++start[he.tail[h] + 1];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<int32_t> fill(start.begin(), start.end() - 1);
  for (int32_t h = 0; h < nh; ++h) out[fill[he.tail[h]]++] = h;

  // All twins are found even when an issue exists, so that topology counts stay meaningful;
  // the first issue is returned.
  std::optional<ManifoldIssue> issue;
  for (int32_t h = 0; h < nh; ++h) {
    const int32_t u = he.tail[h], v = he.head[h];
    for (int32_t i = start[u]; i < start[u + 1] && !issue; ++i) {
      int32_t g = out[i];
      if (g != h && he.head[g] == v) {
        int32_t f1 = std::min(h, g) / 3, f2 = std::max(h, g) / 3;
        issue = ManifoldIssue{
            ManifoldIssue::DuplicateDirectedEdge,
            fmt::format("directed edge ({}, {}) is used by faces {} and {}: non-manifold edge "
                        "or inconsistent winding",
                        u, v, f1, f2)};
      }
    }
    for (int32_t i = start[v]; i < start[v + 1]; ++i)
      if (he.head[out[i]] == u) {
        he.twin[h] = out[i];
        break;
      }
  }
  // A vertex with two outgoing boundary half-edges joins two fans of faces at one point.
  for (int32_t v = 0; v < nv; ++v) {
    int n = 0;
    for (int32_t i = start[v]; i < start[v + 1]; ++i) n += he.twin[out[i]] < 0;
    if (n > 1 && !issue)
      issue = ManifoldIssue{ManifoldIssue::NonManifoldVertex,
                            fmt::format("vertex {} has {} boundary fans: non-manifold vertex", v, n)};
  }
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
  const int32_t nf = nh / 3;
  // Edge-connected components by union-find over twins.
  std::vector<int32_t> parent(nf);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (int32_t h = 0; h < nh; ++h) {
    if (he.twin[h] < 0) continue;
    int32_t a = find(h / 3), b = find(he.twin[h] / 3);
    if (a != b) parent[a] = b;
  }
  for (int32_t f = 0; f < nf; ++f) t.components += find(f) == f;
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
