#include "treemesh/mesh/sampling.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include "treemesh/error.hpp"
#include "treemesh/mesh/vec3.hpp"

namespace treemesh {

std::vector<Vec3> sample_surface_points(const Mesh& m, int64_t n, uint64_t seed,
                                        std::vector<int32_t>* face_of) {
  validate(m);
  std::vector<double> cdf(m.F.size());
  double total = 0;
  for (size_t f = 0; f < m.F.size(); ++f) {
    const Vec3 &a = m.V[m.F[f][0]], &b = m.V[m.F[f][1]], &c = m.V[m.F[f][2]];
    total += 0.5 * vec3::norm(vec3::cross(vec3::sub(b, a), vec3::sub(c, a)));
    cdf[f] = total;
  }
  if (!(total > 0)) fail("cannot sample points: the mesh has no surface area");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::vector<Vec3> pts(static_cast<size_t>(n));
  if (face_of) face_of->resize(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    double t = U(rng) * total;
    size_t f = static_cast<size_t>(std::upper_bound(cdf.begin(), cdf.end(), t) - cdf.begin());
    if (f >= cdf.size()) f = cdf.size() - 1;
    double r1 = std::sqrt(U(rng)), r2 = U(rng);
    double wa = 1 - r1, wb = r1 * (1 - r2), wc = r1 * r2;
    const Vec3 &a = m.V[m.F[f][0]], &b = m.V[m.F[f][1]], &c = m.V[m.F[f][2]];
    for (int k = 0; k < 3; ++k) pts[i][k] = wa * a[k] + wb * b[k] + wc * c[k];
    if (face_of) (*face_of)[i] = static_cast<int32_t>(f);
  }
  return pts;
}

std::vector<int32_t> farthest_point_sample(const std::vector<Vec3>& p, int64_t k, int32_t first) {
  const int64_t n = static_cast<int64_t>(p.size());
  if (n == 0 || k <= 0) return {};
  k = std::min(k, n);
  std::vector<double> d(n, 1e300);
  std::vector<int32_t> out;
  out.reserve(k);
  int32_t cur = std::clamp<int32_t>(first, 0, static_cast<int32_t>(n - 1));
  for (int64_t s = 0; s < k; ++s) {
    out.push_back(cur);
    int32_t best = cur;
    double bestd = -1;
    for (int64_t i = 0; i < n; ++i) {
      double dx = p[i][0] - p[cur][0], dy = p[i][1] - p[cur][1], dz = p[i][2] - p[cur][2];
      d[i] = std::min(d[i], dx * dx + dy * dy + dz * dz);
      if (d[i] > bestd) bestd = d[i], best = static_cast<int32_t>(i);
    }
    cur = best;
  }
  return out;
}

void add_gaussian_noise(std::vector<Vec3>& points, double sigma, uint64_t seed) {
  if (sigma <= 0) return;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> N(0.0, sigma);
  for (auto& p : points)
    for (double& c : p) c += N(rng);
}

}  // namespace treemesh
