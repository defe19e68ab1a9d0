// Winding repair and inversion (orient.hpp).
#include "treemesh/mesh/orient.hpp"

#include <algorithm>
#include <tuple>
#include <utility>
#include <vector>

namespace treemesh {

namespace {

// One directed edge (a -> b) of face f, keyed by its undirected pair.
struct EdgeUse {
  int32_t lo, hi;
  int32_t face;
  bool forward;  // a < b: the face runs lo -> hi
};

}  // namespace

int64_t fix_winding(Mesh& m) {
  const int64_t nf = int64_t(m.F.size());
  std::vector<EdgeUse> uses;
  uses.reserve(size_t(nf) * 3);
  for (int32_t f = 0; f < int32_t(nf); ++f)
    for (int c = 0; c < 3; ++c) {
      const int32_t a = m.F[f][c], b = m.F[f][(c + 1) % 3];
      uses.push_back({std::min(a, b), std::max(a, b), f, a < b});
    }
  std::sort(uses.begin(), uses.end(), [](const EdgeUse& x, const EdgeUse& y) {
    return std::tie(x.lo, x.hi, x.face) < std::tie(y.lo, y.hi, y.face);
  });
  // adjacency over edges used by exactly two faces: (neighbour, same direction as seen now)
  std::vector<std::vector<std::pair<int32_t, bool>>> adj{size_t(nf)};
  for (size_t i = 0; i < uses.size();) {
    size_t j = i;
    while (j < uses.size() && uses[j].lo == uses[i].lo && uses[j].hi == uses[i].hi) ++j;
    if (j - i == 2 && uses[i].face != uses[i + 1].face) {
      const bool same = uses[i].forward == uses[i + 1].forward;  // as the faces are now
      adj[size_t(uses[i].face)].push_back({uses[i + 1].face, same});
      adj[size_t(uses[i + 1].face)].push_back({uses[i].face, same});
    }
    i = j;
  }
  // flip[f]: whether f ends up reversed; a neighbour must be reversed relative to f exactly
  // when the two currently run their shared edge the same way
  std::vector<int8_t> state(size_t(nf), -1);
  std::vector<int32_t> queue;
  int64_t flipped = 0;
  for (int32_t seed = 0; seed < int32_t(nf); ++seed) {
    if (state[size_t(seed)] >= 0) continue;
    state[size_t(seed)] = 0;
    queue.assign(1, seed);
    for (size_t head = 0; head < queue.size(); ++head) {
      const int32_t f = queue[head];
      for (auto [g, same] : adj[size_t(f)]) {
        if (state[size_t(g)] >= 0) continue;
        state[size_t(g)] = int8_t(state[size_t(f)] ^ int8_t(same));
        queue.push_back(g);
      }
    }
  }
  for (int64_t f = 0; f < nf; ++f)
    if (state[size_t(f)] == 1) {
      std::swap(m.F[size_t(f)][1], m.F[size_t(f)][2]);
      ++flipped;
    }
  return flipped;
}

double signed_volume(const Mesh& m) {
  double v = 0;
  for (const Face& f : m.F) {
    const Vec3 &a = m.V[size_t(f[0])], &b = m.V[size_t(f[1])], &c = m.V[size_t(f[2])];
    v += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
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
  r.flipped = fix_winding(m);
  r.inverted = fix_inversion(m);
  return r;
}

}  // namespace treemesh
