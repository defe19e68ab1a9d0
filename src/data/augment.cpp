// Augmentation of spec section 6 in the reference's order.
#include "treemesh/data/augment.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace treemesh {

AugmentDraw draw_augmentation(const AugmentOptions& opt, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  AugmentDraw d;
  for (double& s : d.scale) s = opt.scale_min + (opt.scale_max - opt.scale_min) * U(rng);
  if (U(rng) < opt.upright_probability) {
    d.upright_axis = U(rng) < 0.5 ? 0 : 1;
    d.upright_angle = (U(rng) < 0.5 ? 0.5 : -0.5) * std::numbers::pi;
  }
  if (opt.rotate_z) d.z_angle = 2 * std::numbers::pi * U(rng);
  return d;
}

namespace {

// Rotates v by `angle` about coordinate axis `axis` (right-handed). [O(1)]
void rotate_about(Vec3& v, int axis, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  const int i = (axis + 1) % 3, j = (axis + 2) % 3;  // x: (y, z), y: (z, x), z: (x, y)
  const double a = v[i], b = v[j];
  v[i] = c * a - s * b;
  v[j] = s * a + c * b;
}

void bounds(const Mesh& m, Vec3& lo, Vec3& hi) {
  lo = hi = m.V[0];
  for (auto& v : m.V)
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], v[k]), hi[k] = std::max(hi[k], v[k]);
}

}  // namespace

void apply_augmentation(Mesh& m, const AugmentDraw& d) {
  if (m.V.empty()) return;
  Vec3 lo, hi;
  bounds(m, lo, hi);
  for (auto& v : m.V) {
    for (int k = 0; k < 3; ++k) v[k] = (v[k] - 0.5 * (lo[k] + hi[k])) * d.scale[k];
    if (d.upright_axis >= 0) rotate_about(v, d.upright_axis, d.upright_angle);
    if (d.z_angle != 0) rotate_about(v, 2, d.z_angle);
  }
  // The reference scales the diagonal without re-centering after the rotation.
  bounds(m, lo, hi);
  double diag2 = 0;
  for (int k = 0; k < 3; ++k) diag2 += (hi[k] - lo[k]) * (hi[k] - lo[k]);
  const double scale = std::sqrt(diag2) + 1e-6;
  double mx = -1e300, mn = 1e300;
  for (auto& v : m.V)
    for (double& x : v) {
      x /= scale;
      mx = std::max(mx, x), mn = std::min(mn, x);
    }
  const double shrink = (mx > 0.5 || std::abs(mn) > 0.5) ? 0.97 : 1.0;
  for (auto& v : m.V)
    for (double& x : v) x = std::clamp(x * shrink, -0.5, 0.5);
}

}  // namespace treemesh
