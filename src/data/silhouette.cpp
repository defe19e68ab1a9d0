// Orthographic silhouettes, cluster counting and IoU (see silhouette.hpp).
#include "treemesh/data/silhouette.hpp"

#include <algorithm>
#include <cmath>

namespace treemesh {
namespace {
using P2 = std::array<double, 2>;

void plot(std::vector<uint8_t>& img, int R, double x, double y) {
  int ix = std::clamp(int(std::floor(x)), 0, R - 1), iy = std::clamp(int(std::floor(y)), 0, R - 1);
  img[size_t(iy) * R + ix] = 1;
}

// Fills the pixels of triangle (a, b, c) in pixel units. [O(bbox area + perimeter)]
void fill_triangle(std::vector<uint8_t>& img, int R, P2 a, P2 b, P2 c) {
  // edges: sample every half pixel so slivers leave a trace
  for (auto [p, q] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}}) {
    double len = std::hypot(q[0] - p[0], q[1] - p[1]);
    int steps = std::max(1, int(std::ceil(len * 2)));
    for (int s = 0; s <= steps; ++s) {
      double t = double(s) / steps;
      plot(img, R, p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]));
    }
  }
  const double area2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
  if (std::abs(area2) < 1e-12) return;
  int x0 = std::max(0, int(std::floor(std::min({a[0], b[0], c[0]}))));
  int x1 = std::min(R - 1, int(std::ceil(std::max({a[0], b[0], c[0]}))));
  int y0 = std::max(0, int(std::floor(std::min({a[1], b[1], c[1]}))));
  int y1 = std::min(R - 1, int(std::ceil(std::max({a[1], b[1], c[1]}))));
  const double sgn = area2 > 0 ? 1 : -1;
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const double px = x + 0.5, py = y + 0.5;
      auto edge = [&](P2 p, P2 q) { return sgn * ((q[0] - p[0]) * (py - p[1]) - (q[1] - p[1]) * (px - p[0])); };
      if (edge(a, b) >= 0 && edge(b, c) >= 0 && edge(c, a) >= 0) img[size_t(y) * R + x] = 1;
    }
}

// Sizes of the 8-connected clusters of filled pixels. [O(R^2)]
std::vector<int> cluster_sizes(const std::vector<uint8_t>& img, int R) {
  std::vector<int> label(img.size(), -1), sizes, stack;
  for (int start = 0; start < R * R; ++start) {
    if (!img[start] || label[start] >= 0) continue;
    const int id = int(sizes.size());
    sizes.push_back(0);
    stack.assign(1, start);
    label[start] = id;
    while (!stack.empty()) {
      int p = stack.back();
      stack.pop_back();
      ++sizes[id];
      int px = p % R, py = p / R;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          int nx = px + dx, ny = py + dy;
          if (nx < 0 || ny < 0 || nx >= R || ny >= R) continue;
          int n = ny * R + nx;
          if (img[n] && label[n] < 0) {
            label[n] = id;
            stack.push_back(n);
          }
        }
    }
  }
  return sizes;
}
}  // namespace

Silhouettes render_silhouettes(const QuantMesh& m, int R, double min_cluster_fraction) {
  Silhouettes s;
  s.resolution = R;
  const double scale = double(R) / double(1 << m.bits);  // grid cell -> pixel
  for (int view = 0; view < 3; ++view) {
    // view 0 drops z (x, y); view 1 drops y (x, z); view 2 drops x (y, z)
    const int u = view == 2 ? 1 : 0, v = view == 0 ? 1 : 2;
    auto& img = s.image[view];
    img.assign(size_t(R) * R, 0);
    auto at = [&](int32_t vi) {
      const IVec3& p = m.V[vi];
      return P2{(p[u] + 0.5) * scale, (p[v] + 0.5) * scale};
    };
    for (const Face& f : m.F) fill_triangle(img, R, at(f[0]), at(f[1]), at(f[2]));
    int filled = 0;
    for (uint8_t b : img) filled += b;
    s.area[view] = double(filled) / double(R * R);
    int big = 0;
    for (int sz : cluster_sizes(img, R)) big += sz >= min_cluster_fraction * filled;
    s.clusters[view] = big;
  }
  return s;
}

double silhouette_iou(const Silhouettes& a, const Silhouettes& b) {
  if (a.resolution != b.resolution) return 0.0;
  double sum = 0;
  for (int v = 0; v < 3; ++v) {
    size_t inter = 0, uni = 0;
    for (size_t i = 0; i < a.image[v].size(); ++i) {
      inter += a.image[v][i] & b.image[v][i];
      uni += a.image[v][i] | b.image[v][i];
    }
    sum += uni ? double(inter) / double(uni) : 1.0;
  }
  return sum / 3.0;
}

}  // namespace treemesh
