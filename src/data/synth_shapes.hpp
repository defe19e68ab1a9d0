#pragma once
// The building blocks of the synthetic families (synth.hpp): a mesh builder, rings, zips
// between rings, caps, ear clipping and extrusion, and one builder per family. Builders may
// wind faces either way; synth.cpp orients each part (fix_normals) and checks the result.
// Private to src/data.
#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh::synth {

using Rng = std::mt19937_64;
double uniform(Rng& rng, double lo, double hi);
int randint(Rng& rng, int lo, int hi);  // inclusive
bool coin(Rng& rng, double p);

struct Builder {
  Mesh m;
  int32_t vertex(const Vec3& p);
  void tri(int32_t a, int32_t b, int32_t c) { m.F.push_back({a, b, c}); }
  void quad(int32_t a, int32_t b, int32_t c, int32_t d) { tri(a, b, c), tri(a, c, d); }
};

// Vertices around the z axis at height z: x = rx cos(t), y = ry sin(t), t = phase + 2 pi k / n.
struct Ring {
  std::vector<int32_t> ids;
  std::vector<double> angles;
};
Ring ring(Builder& b, int n, double rx, double ry, double z, double phase = 0);
Ring pole(Builder& b, const Vec3& p);
// Triangles between two rings around z, merged by angle (a strip of quads when both have the
// same count and phase; a fan when one is a pole). [O(na + nb)]
void zip(Builder& b, const Ring& lower, const Ring& upper);
// A planar convex ring closed by a fan from its first vertex, or from a new centre vertex.
void cap(Builder& b, const Ring& r, bool centre);

// Ear clipping of a simple polygon given counter-clockwise: triangles as indices into `pts`.
// Corners on a straight line are kept (never clipped as ears, never left on a diagonal).
// Returns an empty list when the polygon is not simple. [O(n^3)]
std::vector<std::array<int, 3>> ear_clip(const std::vector<std::array<double, 2>>& pts);
// A counter-clockwise (u, v) profile extruded along y from 0 to depth: (u, v) -> (u, y, v).
// Returns false when the profile cannot be triangulated.
bool extrude(Builder& b, const std::vector<std::array<double, 2>>& profile, double depth);

Mesh box(Rng& rng);
Mesh bevel_box(Rng& rng);
Mesh prism(Rng& rng);
Mesh antiprism(Rng& rng);
Mesh cylinder(Rng& rng);
Mesh pyramid(Rng& rng);
Mesh cone(Rng& rng);
Mesh frustum(Rng& rng);
Mesh uv_sphere(Rng& rng);
Mesh ico_sphere(Rng& rng);
Mesh capsule(Rng& rng);
Mesh torus(Rng& rng);
Mesh hex_nut(Rng& rng);
Mesh washer(Rng& rng);
Mesh stairs(Rng& rng);
Mesh l_beam(Rng& rng);
Mesh t_beam(Rng& rng);
Mesh u_channel(Rng& rng);
// 2..8 unit voxels grown face to face, coplanar faces merged into one polygon each; an empty
// mesh when the draw makes a polygon with a hole or a pinched corner.
Mesh voxels(Rng& rng);

}  // namespace treemesh::synth
