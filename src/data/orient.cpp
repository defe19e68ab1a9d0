// Breadth-first propagation of face orientation across manifold edges (see orient.hpp).
#include "treemesh/data/orient.hpp"

#include <algorithm>
#include <map>
#include <vector>

namespace treemesh {

int64_t orient_consistently(QuantMesh& m) {
  const size_t nf = m.F.size();
  // undirected edge -> (face, whether the face runs a->b with a < b)
  std::map<std::pair<int32_t, int32_t>, std::vector<std::pair<int32_t, bool>>> edges;
  for (size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      int32_t a = m.F[f][k], b = m.F[f][(k + 1) % 3];
      auto& v = edges[{std::min(a, b), std::max(a, b)}];
      v.push_back({int32_t(f), a < b});
      if (v.size() > 2) return -1;
    }
  std::vector<std::vector<std::pair<int32_t, bool>>> adj(nf);  // neighbour, same direction
  for (auto& [e, v] : edges)
    if (v.size() == 2) {
      const bool same = v[0].second == v[1].second;  // same direction = inconsistent pair
      adj[v[0].first].push_back({v[1].first, same});
      adj[v[1].first].push_back({v[0].first, same});
    }
  std::vector<int8_t> flip(nf, -1);
  std::vector<char> flip_final(nf, 0);
  std::vector<int32_t> queue;
  for (size_t s = 0; s < nf; ++s) {
    if (flip[s] >= 0) continue;
    flip[s] = 0;
    queue.assign(1, int32_t(s));
    for (size_t qi = 0; qi < queue.size(); ++qi) {
      const int32_t f = queue[qi];
      for (auto [g, same] : adj[f]) {
        const int8_t want = int8_t(flip[f] ^ (same ? 1 : 0));
        if (flip[g] < 0) {
          flip[g] = want;
          queue.push_back(g);
        } else if (flip[g] != want) {
          return -1;  // non-orientable component
        }
      }
    }
    size_t flipped = 0;
    for (int32_t f : queue) flipped += flip[f];
    const bool invert = flipped * 2 > queue.size();  // keep the majority's orientation
    for (int32_t f : queue) flip_final[f] = char(flip[f] ^ (invert ? 1 : 0));
  }
  int64_t count = 0;
  for (size_t f = 0; f < nf; ++f)
    if (flip_final[f]) {
      std::swap(m.F[f][1], m.F[f][2]);
      ++count;
    }
  return count;
}

}  // namespace treemesh
