#include "treemesh/eval/mesh_stats.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <unordered_set>

#include "union_find.hpp"
#include "vec3_ops.hpp"

namespace treemesh::eval {
using namespace detail;

Mesh weld_identical_positions(const Mesh& m) {
  std::vector<int32_t> order(m.V.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int32_t a, int32_t b) { return m.V[a] < m.V[b]; });
  std::vector<int32_t> remap(m.V.size());
  Mesh out;
  for (size_t i = 0; i < order.size(); ++i) {
    if (i == 0 || m.V[order[i]] != m.V[order[i - 1]]) out.V.push_back(m.V[order[i]]);
    remap[order[i]] = static_cast<int32_t>(out.V.size() - 1);
  }
  out.F.reserve(m.F.size());
  for (const Face& f : m.F) out.F.push_back({remap[f[0]], remap[f[1]], remap[f[2]]});
  return out;
}

MeshStats compute_mesh_stats(const Mesh& input) {
  MeshStats s;
  Mesh m = weld_identical_positions(input);
  s.faces = static_cast<int64_t>(m.F.size());
  std::vector<char> used(m.V.size(), 0);
  Vec3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  for (const Face& f : m.F)
    for (int32_t v : f) {
      if (!used[v]) ++s.vertices;
      used[v] = 1;
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], m.V[v][k]);
        hi[k] = std::max(hi[k], m.V[v][k]);
      }
    }
  if (s.vertices > 0) s.bbox_diagonal = norm(sub(hi, lo));

  // Directed half-edges keyed by (min, max) vertex; corners are 3f + k.
  struct HalfEdge {
    int32_t lo, hi, face;
    bool forward;  // tail < head
  };
  std::vector<HalfEdge> edges;
  edges.reserve(3 * m.F.size());
  for (size_t f = 0; f < m.F.size(); ++f) {
    const Face& t = m.F[f];
    double twice_area = norm(face_cross(m, t));
    s.area += 0.5 * twice_area;
    bool repeated = t[0] == t[1] || t[1] == t[2] || t[2] == t[0];
    if (repeated || twice_area == 0.0) ++s.degenerate_faces;
    if (repeated) continue;  // no real edges
    for (int k = 0; k < 3; ++k) {
      int32_t a = t[k], b = t[(k + 1) % 3];
      edges.push_back({std::min(a, b), std::max(a, b), static_cast<int32_t>(f), a < b});
    }
  }
  std::sort(edges.begin(), edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return std::tie(x.lo, x.hi, x.face) < std::tie(y.lo, y.hi, y.face);
  });
  UnionFind faces(m.F.size()), corners(3 * m.F.size());
  auto corner_of = [&](int32_t f, int32_t v) {
    for (int k = 0; k < 3; ++k)
      if (m.F[f][k] == v) return 3 * static_cast<int64_t>(f) + k;
    return int64_t{-1};
  };
  bool duplicate_directed = false;
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
    size_t count = j - i;
    for (size_t k = i + 1; k < j; ++k) faces.unite(edges[i].face, edges[k].face);
    if (count == 1) ++s.boundary_edges;
    if (count >= 3) ++s.nonmanifold_edges;
    if (count == 2) {
      if (edges[i].forward == edges[i + 1].forward) duplicate_directed = true;
      for (int32_t v : {edges[i].lo, edges[i].hi})
        corners.unite(corner_of(edges[i].face, v), corner_of(edges[i + 1].face, v));
    }
    i = j;
  }
  // A vertex is manifold when all its corners are joined through shared manifold edges.
  std::vector<int64_t> fan_root(m.V.size(), -1);
  std::vector<char> counted(m.V.size(), 0);
  std::unordered_set<int64_t> roots;
  for (size_t f = 0; f < m.F.size(); ++f) {
    const Face& t = m.F[f];
    if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0]) continue;
    for (int k = 0; k < 3; ++k) {
      int32_t v = t[k];
      int64_t r = corners.find(3 * static_cast<int64_t>(f) + k);
      if (fan_root[v] < 0) fan_root[v] = r;
      else if (fan_root[v] != r && !counted[v]) {
        counted[v] = 1;
        ++s.nonmanifold_vertices;
      }
    }
  }
  for (size_t f = 0; f < m.F.size(); ++f) roots.insert(faces.find(f));
  s.components = static_cast<int64_t>(roots.size());
  s.manifold = s.nonmanifold_edges == 0 && s.nonmanifold_vertices == 0;
  s.oriented = s.manifold && !duplicate_directed;
  s.watertight = s.manifold && s.boundary_edges == 0;
  return s;
}

}  // namespace treemesh::eval
