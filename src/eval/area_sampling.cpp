#include "treemesh/eval/area_sampling.hpp"

#include <algorithm>
#include <random>

#include "treemesh/error.hpp"
#include "vec3_ops.hpp"

namespace treemesh::eval {
using namespace detail;

SurfaceSamples sample_by_area(const Mesh& m, int64_t n, uint64_t seed) {
  std::vector<double> cumulative(m.F.size());
  double total = 0.0;
  for (size_t f = 0; f < m.F.size(); ++f) {
    total += 0.5 * norm(face_cross(m, m.F[f]));
    cumulative[f] = total;
  }
  if (!(total > 0.0)) fail("cannot sample points: the mesh has zero surface area ({} faces)", m.F.size());
  SurfaceSamples s;
  s.points.reserve(n);
  s.faces.reserve(n);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (int64_t i = 0; i < n; ++i) {
    double r = u01(rng) * total;
    auto it = std::upper_bound(cumulative.begin(), cumulative.end(), r);
    int32_t f = static_cast<int32_t>(std::min<ptrdiff_t>(it - cumulative.begin(), m.F.size() - 1));
    double r1 = std::sqrt(u01(rng)), r2 = u01(rng);
    const Vec3 &a = m.V[m.F[f][0]], &b = m.V[m.F[f][1]], &c = m.V[m.F[f][2]];
    // p = (1 - r1) a + r1 (1 - r2) b + r1 r2 c is uniform over the triangle.
    s.points.push_back(add(add(mul(a, 1.0 - r1), mul(b, r1 * (1.0 - r2))), mul(c, r1 * r2)));
    s.faces.push_back(f);
  }
  return s;
}

}  // namespace treemesh::eval
