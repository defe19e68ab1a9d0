// Welding by one sort of the vertices by (position, index): equal positions end up adjacent
// with their lowest index first, so no hashing of floating-point values is needed (weld.hpp).
#include "treemesh/mesh/weld.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

#include "treemesh/error.hpp"

namespace treemesh {
namespace {

void check_size(size_t n) {
  if (n > size_t(std::numeric_limits<int32_t>::max())) fail("weld: {} vertices, more than 2^31 - 1", n);
}

// The weld from vertices in sorted order: index(k) is the k-th vertex, new_group(k) whether
// it starts another position. Each group's lowest vertex comes first. [O(V)]
template <typename Index, typename NewGroup>
Weld number_groups(int32_t n, WeldOrder order, Index index, NewGroup new_group) {
  Weld w;
  w.remap.resize(size_t(n));
  for (int32_t k = 0; k < n; ++k) {
    if (k == 0 || new_group(k)) w.first.push_back(index(k));
    w.remap[index(k)] = w.size() - 1;
  }
  if (order == WeldOrder::Sorted) return w;
  // Renumber the sorted groups by their lowest vertex: a scan over the vertices meets each
  // group's lowest vertex in that order.
  std::vector<int32_t> rank(w.first.size());
  std::vector<int32_t> first;
  first.reserve(w.first.size());
  for (int32_t i = 0; i < n; ++i) {
    const int32_t g = w.remap[i];
    if (w.first[g] == i) {
      rank[g] = static_cast<int32_t>(first.size());
      first.push_back(i);
    }
  }
  for (int32_t& g : w.remap) g = rank[g];
  w.first = std::move(first);
  return w;
}

template <typename P>
struct Record {
  P p;
  int32_t index;
  bool operator<(const Record& o) const { return p < o.p || (!(o.p < p) && index < o.index); }
};

// Sorts (position, index) records; they carry their positions so that the sort reads
// contiguous memory, not V by index. [O(V log V)]
template <typename P>
Weld weld_records(const std::vector<P>& V, WeldOrder order) {
  check_size(V.size());
  const int32_t n = static_cast<int32_t>(V.size());
  std::vector<Record<P>> r(V.size());
  for (int32_t i = 0; i < n; ++i) r[i] = {V[i], i};
  std::sort(r.begin(), r.end());
  return number_groups(
      n, order, [&](int32_t k) { return r[k].index; }, [&](int32_t k) { return r[k - 1].p < r[k].p; });
}

}  // namespace

Weld weld_positions(const std::vector<Vec3>& V, WeldOrder order) {
  for (size_t i = 0; i < V.size(); ++i)
    if (std::isnan(V[i][0]) || std::isnan(V[i][1]) || std::isnan(V[i][2]))
      fail("weld: vertex {} has a NaN coordinate", i);
  return weld_records(V, order);
}

Weld weld_positions(const std::vector<IVec3>& V, WeldOrder order) {
  // Grid positions (non-negative, few bits) pack with their index into one word whose order
  // is (x, y, z, index): sorting plain integers is several times faster than records.
  check_size(V.size());
  int32_t lo = 0, hi = 0;
  for (const IVec3& p : V)
    for (int32_t c : p) lo = std::min(lo, c), hi = std::max(hi, c);
  const int cb = int(std::bit_width(uint64_t(hi))), ib = int(std::bit_width(uint64_t(V.size())));
  if (lo < 0 || 3 * cb + ib > 64) return weld_records(V, order);
  std::vector<uint64_t> key(V.size());
  for (size_t i = 0; i < V.size(); ++i)
    key[i] = ((((uint64_t(V[i][0]) << cb | uint64_t(V[i][1])) << cb) | uint64_t(V[i][2])) << ib) | i;
  std::sort(key.begin(), key.end());
  const uint64_t index_mask = (uint64_t{1} << ib) - 1;
  return number_groups(
      static_cast<int32_t>(V.size()), order, [&](int32_t k) { return int32_t(key[k] & index_mask); },
      [&](int32_t k) { return (key[k - 1] >> ib) != (key[k] >> ib); });
}

Mesh weld_mesh(const Mesh& m, WeldOrder order) {
  const Weld w = weld_positions(m.V, order);
  Mesh out;
  out.V.reserve(w.first.size());
  for (int32_t i : w.first) out.V.push_back(m.V[i]);
  out.F.reserve(m.F.size());
  const int64_t nv = static_cast<int64_t>(m.V.size());
  for (size_t f = 0; f < m.F.size(); ++f) {
    for (int32_t c : m.F[f])
      if (c < 0 || c >= nv) fail("weld: face {} has corner {} outside [0, {})", f, c, nv);
    out.F.push_back({w.remap[m.F[f][0]], w.remap[m.F[f][1]], w.remap[m.F[f][2]]});
  }
  return out;
}

}  // namespace treemesh
