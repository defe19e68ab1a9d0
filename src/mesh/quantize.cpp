// Spec section 1: normalization, quantization, cleaning and the reference's sort orders.
#include "treemesh/mesh/quantize.hpp"

#include <algorithm>
#include <cfenv>
#include <cmath>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

#include "treemesh/error.hpp"

namespace treemesh {
namespace {

void check_bits(int bits) {
  if (bits < 5 || bits > 10) fail("bit depth {} is outside 5..10", bits);
}

uint64_t pack3(int32_t a, int32_t b, int32_t c) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 42) ^
         (static_cast<uint64_t>(static_cast<uint32_t>(b)) << 21) ^ static_cast<uint64_t>(static_cast<uint32_t>(c));
}

}  // namespace

void normalize(Mesh& m, NormalizeMode mode) {
  if (m.V.empty()) return;
  if (mode != NormalizeMode::None) {
    Vec3 lo = m.V[0], hi = m.V[0];
    for (auto& v : m.V)
      for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], v[k]), hi[k] = std::max(hi[k], v[k]);
    double diag2 = 0;
    Vec3 c;
    for (int k = 0; k < 3; ++k) {
      c[k] = 0.5 * (lo[k] + hi[k]);
      diag2 += (hi[k] - lo[k]) * (hi[k] - lo[k]);
    }
    const double scale = std::sqrt(diag2) + 1e-6;
    double mx = -1e300, mn = 1e300;
    for (auto& v : m.V)
      for (int k = 0; k < 3; ++k) {
        v[k] = (v[k] - c[k]) / scale;
        mx = std::max(mx, v[k]);
        mn = std::min(mn, v[k]);
      }
    if (mode == NormalizeMode::Training && (mx > 0.5 || std::abs(mn) > 0.5))
      for (auto& v : m.V)
        for (double& x : v) x *= 0.97;
  }
  for (auto& v : m.V)
    for (double& x : v) x = std::clamp(x, -0.5, 0.5);
}

int32_t quantize_coord(double v, int bits) {
  const double range = static_cast<double>((1 << bits) - 1);
  // nearbyint rounds half to even in the default rounding mode, as numpy's round does.
  double q = std::nearbyint((v + 0.5) * range / 1.0);
  return static_cast<int32_t>(std::clamp(q, 0.0, range));
}

double dequantize_coord(int32_t q, int bits) {
  const double range = static_cast<double>((1 << bits) - 1);
  return static_cast<double>(q) / range - 0.5;
}

QuantMesh quantize_and_clean(const Mesh& m, int bits, CleanReport* report) {
  check_bits(bits);
  validate(m);
  QuantMesh q;
  q.bits = bits;
  q.V.resize(m.V.size());
  for (size_t i = 0; i < m.V.size(); ++i)
    for (int k = 0; k < 3; ++k) q.V[i][k] = quantize_coord(m.V[i][k], bits);
  q.F = m.F;
  return clean_and_sort(q, report);
}

QuantMesh clean_and_sort(const QuantMesh& in, CleanReport* report) {
  validate(in);
  CleanReport rep;
  rep.input_vertices = static_cast<int64_t>(in.V.size());
  rep.input_faces = static_cast<int64_t>(in.F.size());

  // 1. Weld vertices on the same grid cell (first occurrence wins the index).
  std::unordered_map<uint64_t, int32_t> cell;
  cell.reserve(in.V.size() * 2);
  std::vector<int32_t> weld(in.V.size());
  std::vector<IVec3> welded;
  welded.reserve(in.V.size());
  for (size_t i = 0; i < in.V.size(); ++i) {
    auto [it, inserted] = cell.emplace(pack3(in.V[i][0], in.V[i][1], in.V[i][2]),
                                       static_cast<int32_t>(welded.size()));
    if (inserted) welded.push_back(in.V[i]);
    weld[i] = it->second;
  }

  // 2. Drop degenerate faces, then exact duplicates (same cyclic order; first one kept).
  std::vector<Face> faces;
  faces.reserve(in.F.size());
  std::unordered_set<uint64_t> seen;
  seen.reserve(in.F.size() * 2);
  for (const Face& f0 : in.F) {
    Face f{weld[f0[0]], weld[f0[1]], weld[f0[2]]};
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) {
      ++rep.degenerate_faces;
      continue;
    }
    int r = 0;  // rotation that puts the smallest index first: one key per cyclic order
    if (f[1] < f[r]) r = 1;
    if (f[2] < f[r]) r = 2;
    if (!seen.insert(pack3(f[r], f[(r + 1) % 3], f[(r + 2) % 3])).second) {
      ++rep.duplicate_faces;
      continue;
    }
    faces.push_back(f);
  }

  // 3. Drop unreferenced vertices; 4. sort the rest by (z, y, x).
  std::vector<char> used(welded.size(), 0);
  for (auto& f : faces)
    for (int32_t c : f) used[c] = 1;
  std::vector<int32_t> order;
  order.reserve(welded.size());
  for (size_t i = 0; i < welded.size(); ++i)
    if (used[i]) order.push_back(static_cast<int32_t>(i));
  rep.merged_vertices = rep.input_vertices - static_cast<int64_t>(welded.size());
  rep.unreferenced_vertices = static_cast<int64_t>(welded.size() - order.size());
  std::sort(order.begin(), order.end(), [&](int32_t a, int32_t b) {
    const IVec3 &p = welded[a], &r = welded[b];
    if (p[2] != r[2]) return p[2] < r[2];
    if (p[1] != r[1]) return p[1] < r[1];
    return p[0] < r[0];
  });
  std::vector<int32_t> rank(welded.size(), -1);
  QuantMesh out;
  out.bits = in.bits;
  out.V.resize(order.size());
  for (size_t i = 0; i < order.size(); ++i) {
    rank[order[i]] = static_cast<int32_t>(i);
    out.V[i] = welded[order[i]];
  }
  for (auto& f : faces)
    for (int32_t& c : f) c = rank[c];

  // 5. Sort faces by (c2, c1, c0) (stable, as numpy's lexsort), then rotate to (c2, c0, c1).
  std::vector<int32_t> fo(faces.size());
  std::iota(fo.begin(), fo.end(), 0);
  std::stable_sort(fo.begin(), fo.end(), [&](int32_t a, int32_t b) {
    const Face &p = faces[a], &r = faces[b];
    if (p[2] != r[2]) return p[2] < r[2];
    if (p[1] != r[1]) return p[1] < r[1];
    return p[0] < r[0];
  });
  out.F.resize(faces.size());
  for (size_t i = 0; i < fo.size(); ++i) {
    const Face& f = faces[fo[i]];
    out.F[i] = {f[2], f[0], f[1]};
  }
  if (report) *report = rep;
  return out;
}

Mesh dequantize(const QuantMesh& q) {
  Mesh m;
  m.V.resize(q.V.size());
  for (size_t i = 0; i < q.V.size(); ++i)
    for (int k = 0; k < 3; ++k) m.V[i][k] = dequantize_coord(q.V[i][k], q.bits);
  m.F = q.F;
  return m;
}

}  // namespace treemesh
