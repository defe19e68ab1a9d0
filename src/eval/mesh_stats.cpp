#include "treemesh/eval/mesh_stats.hpp"

#include <algorithm>
#include <cmath>

#include "treemesh/mesh/edge_map.hpp"
#include "treemesh/mesh/weld.hpp"
#include "treemesh/util/union_find.hpp"
#include "treemesh/mesh/vec3.hpp"

namespace treemesh::eval {
using namespace treemesh::vec3;

MeshStats compute_mesh_stats(const Mesh& input) {
  MeshStats s;
  const Mesh m = weld_mesh(input, WeldOrder::Sorted);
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

  // Faces with a repeated corner have no real edges; the edge map holds the others.
  std::vector<Face> real;
  real.reserve(m.F.size());
  for (const Face& t : m.F) {
    double twice_area = norm(face_cross(m, t));
    s.area += 0.5 * twice_area;
    bool repeated = t[0] == t[1] || t[1] == t[2] || t[2] == t[0];
    if (repeated || twice_area == 0.0) ++s.degenerate_faces;
    if (!repeated) real.push_back(t);
  }
  const EdgeMap em = build_edge_map(real, static_cast<int32_t>(m.V.size()));
  // corners: 3f + k of `real`; the tail corner of half-edge h is h, its head corner next(h)
  UnionFind faces(real.size()), corners(3 * real.size());
  bool duplicate_directed = false;
  for (int32_t e = 0; e < em.num_edges(); ++e) {
    const int32_t count = em.count(e), h = em.use(e, 0);
    for (int32_t i = 1; i < count; ++i) faces.unite(EdgeMap::face(h), EdgeMap::face(em.use(e, i)));
    if (count == 1) ++s.boundary_edges;
    if (count >= 3) ++s.nonmanifold_edges;
    if (count == 2) {
      const int32_t g = em.use(e, 1);
      const bool same = em.forward[h] == em.forward[g];
      if (same) duplicate_directed = true;
      corners.unite(h, same ? g : EdgeMap::next(g));
      corners.unite(EdgeMap::next(h), same ? EdgeMap::next(g) : g);
    }
  }
  // A vertex is manifold when all its corners are joined through shared manifold edges.
  std::vector<int32_t> fan_root(m.V.size(), -1);
  std::vector<char> counted(m.V.size(), 0);
  for (int32_t c = 0; c < 3 * static_cast<int32_t>(real.size()); ++c) {
    const int32_t v = real[c / 3][c % 3], r = corners.find(c);
    if (fan_root[v] < 0) fan_root[v] = r;
    else if (fan_root[v] != r && !counted[v]) {
      counted[v] = 1;
      ++s.nonmanifold_vertices;
    }
  }
  // each face with a repeated corner is a component of its own
  s.components = faces.sets() + static_cast<int64_t>(m.F.size() - real.size());
  s.manifold = s.nonmanifold_edges == 0 && s.nonmanifold_vertices == 0;
  s.oriented = s.manifold && !duplicate_directed;
  s.watertight = s.manifold && s.boundary_edges == 0;
  return s;
}

}  // namespace treemesh::eval
