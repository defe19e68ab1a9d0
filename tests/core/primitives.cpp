#include "primitives.hpp"

#include <algorithm>
#include <cmath>

namespace treemesh {

Mesh grid_mesh(int nx, int ny) {
  Mesh m;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) m.V.push_back({double(i) / nx, double(j) / ny, 0.05 * std::sin(i + 2.0 * j)});
  auto id = [&](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      m.F.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.F.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

Mesh uv_sphere(int rings, int segments) {
  Mesh m;
  m.V.push_back({0, 0, 1});
  for (int r = 1; r < rings; ++r) {
    double th = M_PI * r / rings;
    for (int s = 0; s < segments; ++s) {
      double ph = 2 * M_PI * s / segments;
      m.V.push_back({std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)});
    }
  }
  m.V.push_back({0, 0, -1});
  const int south = static_cast<int>(m.V.size()) - 1;
  auto id = [&](int r, int s) { return 1 + (r - 1) * segments + (s % segments); };
  for (int s = 0; s < segments; ++s) m.F.push_back({0, id(1, s), id(1, s + 1)});
  for (int r = 1; r < rings - 1; ++r)
    for (int s = 0; s < segments; ++s) {
      m.F.push_back({id(r, s), id(r + 1, s), id(r + 1, s + 1)});
      m.F.push_back({id(r, s), id(r + 1, s + 1), id(r, s + 1)});
    }
  for (int s = 0; s < segments; ++s) m.F.push_back({id(rings - 1, s), south, id(rings - 1, s + 1)});
  return m;
}

Mesh torus(int rings, int segments, double R, double r) {
  Mesh m;
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      double u = 2 * M_PI * i / rings, v = 2 * M_PI * j / segments;
      m.V.push_back({(R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v)});
    }
  auto id = [&](int i, int j) { return (i % rings) * segments + (j % segments); };
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      m.F.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.F.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

Mesh open_strip(int n) {
  Mesh m;
  for (int i = 0; i <= n; ++i) {
    m.V.push_back({double(i), 0, 0.1 * (i % 3)});
    m.V.push_back({double(i), 1, 0});
  }
  for (int i = 0; i < n; ++i) {
    int a = 2 * i, b = 2 * i + 1, c = 2 * i + 2, d = 2 * i + 3;
    m.F.push_back({a, c, b});
    m.F.push_back({b, c, d});
  }
  return m;
}

Mesh concat(const Mesh& a, const Mesh& b, double dx) {
  Mesh m = a;
  const int32_t off = static_cast<int32_t>(a.V.size());
  for (auto v : b.V) m.V.push_back({v[0] + dx, v[1], v[2]});
  for (auto f : b.F) m.F.push_back({f[0] + off, f[1] + off, f[2] + off});
  return m;
}

Mesh torus_with_faces(int64_t faces) {
  // rings : segments = 4 : 1 keeps the triangles well shaped.
  int seg = std::max(3, static_cast<int>(std::sqrt(static_cast<double>(faces) / 8.0)));
  int rings = std::max(3, static_cast<int>(faces / (2 * seg)));
  return torus(rings, seg);
}

}  // namespace treemesh
