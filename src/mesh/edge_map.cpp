// Unique edges by two stable counting sorts over vertex ids (edge_map.hpp).
#include "treemesh/mesh/edge_map.hpp"

#include <algorithm>
#include <limits>

#include "treemesh/error.hpp"

namespace treemesh {
namespace {

// Stable counting sort of `in` by key[h] in [0, n). [O(#in + n)]
void counting_sort(const std::vector<int32_t>& in, const std::vector<int32_t>& key, int32_t n,
                   std::vector<int32_t>& out) {
  std::vector<int32_t> offset(size_t(n) + 1, 0);
  for (int32_t h : in) ++offset[size_t(key[h]) + 1];
  for (int32_t v = 0; v < n; ++v) offset[v + 1] += offset[v];
  out.resize(in.size());
  for (int32_t h : in) out[offset[key[h]]++] = h;
}

}  // namespace

EdgeMap build_edge_map(const std::vector<Face>& F, int32_t num_vertices) {
  if (F.size() > size_t(std::numeric_limits<int32_t>::max() / 3))
    fail("edge map: {} faces, more than (2^31 - 1) / 3", F.size());
  if (num_vertices < 0) fail("edge map: negative vertex count {}", num_vertices);
  const int32_t nh = static_cast<int32_t>(3 * F.size());
  EdgeMap m;
  std::vector<int32_t> lo(nh), hi(nh), ids(nh);
  m.forward.resize(nh);
  for (int32_t f = 0; f < static_cast<int32_t>(F.size()); ++f)
    for (int k = 0; k < 3; ++k) {
      const int32_t a = F[f][k], b = F[f][(k + 1) % 3], h = 3 * f + k;
      if (a < 0 || a >= num_vertices)
        fail("edge map: face {} has corner {} outside [0, {})", f, a, num_vertices);
      lo[h] = std::min(a, b);
      hi[h] = std::max(a, b);
      m.forward[h] = a < b;
      ids[h] = h;
    }
  std::vector<int32_t> by_hi;
  counting_sort(ids, hi, num_vertices, by_hi);
  counting_sort(by_hi, lo, num_vertices, m.uses);  // stable: now by (lo, hi, h)
  m.edge_of.resize(nh);
  for (int32_t i = 0; i < nh; ++i) {
    const int32_t h = m.uses[i];
    if (i == 0 || lo[h] != lo[m.uses[i - 1]] || hi[h] != hi[m.uses[i - 1]]) {
      m.E.push_back({lo[h], hi[h]});
      m.start.push_back(i);
    }
    m.edge_of[h] = m.num_edges() - 1;
  }
  m.start.push_back(nh);
  return m;
}

}  // namespace treemesh
