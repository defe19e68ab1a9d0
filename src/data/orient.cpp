// Breadth-first propagation of face orientation across manifold edges (see orient.hpp).
#include "treemesh/data/orient.hpp"

#include <algorithm>
#include <array>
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
  std::map<std::pair<int32_t, int32_t>, std::vector<int32_t>> edges;  // undirected -> faces
  std::map<std::pair<int32_t, int32_t>, int> directed;
  for (size_t f = 0; f < m.F.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      int32_t a = m.F[f][k], b = m.F[f][(k + 1) % 3];
      edges[{std::min(a, b), std::max(a, b)}].push_back(int32_t(f));
      ++directed[{a, b}];
    }
  std::vector<char> drop(m.F.size(), 0);
  bool any = false;
  for (auto& [e, faces] : edges)
    if (faces.size() > 2 || (faces.size() == 2 && directed[{e.first, e.second}] != 1)) {
      for (int32_t f : faces) drop[f] = 1;
      any = true;
    }
  if (!any) {
    std::map<int32_t, int> boundary_out;
    for (auto& [d, n] : directed)
      if (!directed.count({d.second, d.first})) ++boundary_out[d.first];
    for (size_t f = 0; f < m.F.size(); ++f)
      for (int32_t c : m.F[f])
        if (auto it = boundary_out.find(c); it != boundary_out.end() && it->second > 1) drop[f] = 1;
  }
  std::vector<Face> kept;
  for (size_t f = 0; f < m.F.size(); ++f)
    if (!drop[f]) kept.push_back(m.F[f]);
  const int64_t removed = int64_t(m.F.size() - kept.size());
  m.F = std::move(kept);
  return removed;
}

}  // namespace treemesh
