// Winding repair and inversion (orient.hpp), a client of the edge map.
#include "treemesh/mesh/orient.hpp"

#include <algorithm>
#include <utility>

#include "treemesh/mesh/edge_map.hpp"
#include "treemesh/mesh/vec3.hpp"

namespace treemesh {

int64_t fix_winding(std::vector<Face>& F, int32_t num_vertices, WindingPolicy policy) {
  const bool majority = policy == WindingPolicy::MajorityOrRefuse;
  const EdgeMap em = build_edge_map(F, num_vertices);
  if (majority)
    for (int32_t e = 0; e < em.num_edges(); ++e)
      if (em.count(e) > 2) return -1;
  // The half-edge of the other face on h's edge when exactly two faces share it, else -1.
  auto across = [&](int32_t h) {
    const int32_t e = em.edge_of[h];
    if (em.count(e) != 2) return -1;
    const int32_t g = em.use(e, 0) == h ? em.use(e, 1) : em.use(e, 0);
    return EdgeMap::face(g) == EdgeMap::face(h) ? -1 : g;
  };
  const int32_t nf = static_cast<int32_t>(F.size());
  // state[f]: whether f ends up reversed; a neighbour must be reversed relative to f exactly
  // when the two currently run their shared edge the same way
  std::vector<int8_t> state(size_t(nf), -1);
  std::vector<int32_t> queue;
  for (int32_t seed = 0; seed < nf; ++seed) {
    if (state[seed] >= 0) continue;
    state[seed] = 0;
    queue.assign(1, seed);
    for (size_t qi = 0; qi < queue.size(); ++qi) {
      const int32_t f = queue[qi];
      // neighbours in edge order (not corner order), which fixes what a non-orientable patch
      // gets under Trimesh
      int32_t sides[3] = {3 * f, 3 * f + 1, 3 * f + 2};
      std::sort(sides, sides + 3, [&](int32_t a, int32_t b) { return em.edge_of[a] < em.edge_of[b]; });
      for (int32_t h : sides) {
        const int32_t g = across(h);
        if (g < 0) continue;
        const int32_t nb = EdgeMap::face(g);
        const int8_t want = int8_t(state[f] ^ int8_t(em.forward[h] == em.forward[g]));
        if (state[nb] < 0) {
          state[nb] = want;
          queue.push_back(nb);
        } else if (majority && state[nb] != want) {
          return -1;  // non-orientable patch
        }
      }
    }
    if (majority) {
      size_t flipped = 0;
      for (int32_t f : queue) flipped += size_t(state[f]);
      if (flipped * 2 > queue.size())
        for (int32_t f : queue) state[f] ^= 1;
    }
  }
  int64_t flipped = 0;
  for (int32_t f = 0; f < nf; ++f)
    if (state[f] == 1) {
      std::swap(F[f][1], F[f][2]);
      ++flipped;
    }
  return flipped;
}

double signed_volume(const Mesh& m) {
  double v = 0;
  for (const Face& f : m.F) {
    const Vec3 &a = m.V[size_t(f[0])], &b = m.V[size_t(f[1])], &c = m.V[size_t(f[2])];
    v += vec3::dot(a, vec3::cross(b, c));  // a . (b x c): six times the signed volume
  }
  return v / 6.0;
}

bool fix_inversion(Mesh& m) {
  if (signed_volume(m) >= 0) return false;
  for (Face& f : m.F) std::swap(f[1], f[2]);
  return true;
}

OrientReport fix_normals(Mesh& m) {
  OrientReport r;
  r.flipped = fix_winding(m, WindingPolicy::Trimesh);
  r.inverted = fix_inversion(m);
  return r;
}

}  // namespace treemesh
