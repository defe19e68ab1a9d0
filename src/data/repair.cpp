// Dataset repairs (repair.hpp); non-manifold edges come from the edge map.
#include "treemesh/data/repair.hpp"

#include <algorithm>
#include <array>
#include <map>
#include <vector>

#include "treemesh/mesh/edge_map.hpp"

namespace treemesh {

int64_t remove_backface_copies(QuantMesh& m) {
  // key: sorted corners; value: the first face's winding parity
  std::map<std::array<int32_t, 3>, bool> seen;
  std::vector<Face> kept;
  kept.reserve(m.F.size());
  int64_t removed = 0;
  for (const Face& f : m.F) {
    std::array<int32_t, 3> k = {f[0], f[1], f[2]};
    std::sort(k.begin(), k.end());
    // parity: whether (f0, f1, f2) is an even rotation of the sorted triple
    const bool even = (f[0] == k[0] && f[1] == k[1]) || (f[1] == k[0] && f[2] == k[1]) ||
                      (f[2] == k[0] && f[0] == k[1]);
    auto [it, inserted] = seen.emplace(k, even);
    if (!inserted && it->second != even) {
      ++removed;
      continue;
    }
    kept.push_back(f);
  }
  m.F = std::move(kept);
  return removed;
}

int64_t drop_nonmanifold_faces(QuantMesh& m) {
  const EdgeMap em = build_edge_map(m.F, static_cast<int32_t>(m.V.size()));
  std::vector<char> drop(m.F.size(), 0);
  bool any = false;
  for (int32_t e = 0; e < em.num_edges(); ++e) {
    const int32_t n = em.count(e);
    if (n > 2 || (n == 2 && em.forward[em.use(e, 0)] == em.forward[em.use(e, 1)])) {
      for (int32_t i = 0; i < n; ++i) drop[EdgeMap::face(em.use(e, i))] = 1;
      any = true;
    }
  }
  if (!any) {
    // every edge now has one face or two running it opposite ways: the one-face edges
    // (other than a degenerate face's repeated corner) are the boundary
    std::vector<int32_t> boundary_out(m.V.size(), 0);
    for (int32_t e = 0; e < em.num_edges(); ++e)
      if (em.count(e) == 1 && em.E[e][0] != em.E[e][1]) {
        const int32_t h = em.use(e, 0);
        ++boundary_out[m.F[EdgeMap::face(h)][h % 3]];
      }
    for (size_t f = 0; f < m.F.size(); ++f)
      for (int32_t c : m.F[f])
        if (boundary_out[c] > 1) drop[f] = 1;
  }
  std::vector<Face> kept;
  for (size_t f = 0; f < m.F.size(); ++f)
    if (!drop[f]) kept.push_back(m.F[f]);
  const int64_t removed = int64_t(m.F.size() - kept.size());
  m.F = std::move(kept);
  return removed;
}

}  // namespace treemesh
