#pragma once
// Procedural test meshes for the eval tests: planes, boxes, icospheres with known geometry.
#include <cmath>
#include <map>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh::eval::test {

// An n x n grid of squares on z = height covering [-half, half]^2, normals +z. 2n^2 faces.
inline Mesh square_grid(int n, double half, double height) {
  Mesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      m.V.push_back({-half + 2 * half * i / n, -half + 2 * half * j / n, height});
  auto id = [&](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.F.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.F.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

// Axis-aligned box [lo, hi], 12 faces, outward normals, 8 shared vertices.
inline Mesh box(const Vec3& lo, const Vec3& hi) {
  Mesh m;
  for (int k = 0; k < 8; ++k)
    m.V.push_back({(k & 1) ? hi[0] : lo[0], (k & 2) ? hi[1] : lo[1], (k & 4) ? hi[2] : lo[2]});
  int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (auto& q : quads) {
    m.F.push_back({q[0], q[1], q[2]});
    m.F.push_back({q[0], q[2], q[3]});
  }
  return m;
}

// Unit icosphere: an icosahedron with each face split into 4, `levels` times, vertices
// projected onto the sphere. 20 * 4^levels faces, outward normals.
inline Mesh icosphere(int levels, double radius = 1.0) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  Mesh m;
  m.V = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
         {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  m.F = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
         {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
         {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  auto project = [&](Vec3 v) {
    double l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    return Vec3{v[0] / l * radius, v[1] / l * radius, v[2] / l * radius};
  };
  for (auto& v : m.V) v = project(v);
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int32_t, int32_t>, int32_t> mid;
    auto midpoint = [&](int32_t a, int32_t b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      const Vec3 &p = m.V[a], &q = m.V[b];
      m.V.push_back(project({(p[0] + q[0]) / 2, (p[1] + q[1]) / 2, (p[2] + q[2]) / 2}));
      return mid[key] = static_cast<int32_t>(m.V.size() - 1);
    };
    std::vector<Face> next;
    for (const Face& f : m.F) {
      int32_t a = midpoint(f[0], f[1]), b = midpoint(f[1], f[2]), c = midpoint(f[2], f[0]);
      next.push_back({f[0], a, c});
      next.push_back({f[1], b, a});
      next.push_back({f[2], c, b});
      next.push_back({a, b, c});
    }
    m.F = std::move(next);
  }
  return m;
}

// Same mesh with every face's winding reversed.
inline Mesh flipped(Mesh m) {
  for (Face& f : m.F) std::swap(f[1], f[2]);
  return m;
}

inline Mesh translated(Mesh m, const Vec3& d) {
  for (Vec3& v : m.V)
    for (int k = 0; k < 3; ++k) v[k] += d[k];
  return m;
}

}  // namespace treemesh::eval::test
