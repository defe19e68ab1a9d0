#pragma once
// Vec3 (mesh.hpp) arithmetic: the one set of vector helpers every area uses. In a namespace
// of its own (short names: sub, dot, cross, norm): `using namespace treemesh::vec3;` in a
// source file. Each is [O(1)].
#include <cmath>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh::vec3 {

inline Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline Vec3 add(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
inline Vec3 mul(const Vec3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
inline double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
inline double dist2(const Vec3& a, const Vec3& b) { return dot(sub(a, b), sub(a, b)); }

// Unnormalized face normal (b - a) x (c - a); its length is twice the area.
inline Vec3 face_cross(const Mesh& m, const Face& f) {
  return cross(sub(m.V[f[1]], m.V[f[0]]), sub(m.V[f[2]], m.V[f[0]]));
}

}  // namespace treemesh::vec3
