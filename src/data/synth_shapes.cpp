// Builders of the synthetic families: rings, zips, caps, extrusion, one function per family.
#include "synth_shapes.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <set>

namespace treemesh::synth {

constexpr double kPi = std::numbers::pi;

double uniform(Rng& rng, double lo, double hi) {
  return lo + (hi - lo) * std::uniform_real_distribution<double>(0.0, 1.0)(rng);
}
int randint(Rng& rng, int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); }
bool coin(Rng& rng, double p) { return uniform(rng, 0, 1) < p; }

int32_t Builder::vertex(const Vec3& p) {
  m.V.push_back(p);
  return int32_t(m.V.size() - 1);
}

Ring ring(Builder& b, int n, double rx, double ry, double z, double phase) {
  Ring r;
  for (int k = 0; k < n; ++k) {
    const double t = phase + 2 * kPi * k / n;
    r.ids.push_back(b.vertex({rx * std::cos(t), ry * std::sin(t), z}));
    r.angles.push_back(t);
  }
  return r;
}

Ring pole(Builder& b, const Vec3& p) { return Ring{{b.vertex(p)}, {0.0}}; }

void zip(Builder& b, const Ring& lower, const Ring& upper) {
  const int na = int(lower.ids.size()), nb = int(upper.ids.size());
  // Unwrapped angles: lower from its first vertex on; upper from the vertex nearest to it.
  auto unwrap = [](double t, double base) {
    while (t < base - kPi) t += 2 * kPi;
    while (t >= base + kPi) t -= 2 * kPi;
    return t;
  };
  const double a0 = lower.angles[0];
  int s = 0;
  for (int k = 1; k < nb; ++k)
    if (std::abs(unwrap(upper.angles[k], a0) - a0) < std::abs(unwrap(upper.angles[s], a0) - a0)) s = k;
  const double b0 = unwrap(upper.angles[size_t(s)], a0);
  // Rings are evenly spaced (ring()); a pole (one vertex) never advances.
  auto ta = [&](int i) { return a0 + 2 * kPi * i / na; };
  auto tb = [&](int j) { return b0 + 2 * kPi * j / nb; };
  auto A = [&](int i) { return lower.ids[size_t(i % na)]; };
  auto B = [&](int j) { return upper.ids[size_t((s + j) % nb)]; };
  int i = 0, j = 0;
  const int ia = na == 1 ? 0 : na, jb = nb == 1 ? 0 : nb;  // a pole never advances
  while (i < ia || j < jb) {
    const bool advance_a = i < ia && (j >= jb || ta(i + 1) <= tb(j + 1));
    if (advance_a) {
      b.tri(A(i), A(i + 1), B(j));
      ++i;
    } else {
      b.tri(A(i), B(j + 1), B(j));
      ++j;
    }
  }
}

void cap(Builder& b, const Ring& r, bool centre) {
  const int n = int(r.ids.size());
  if (centre) {
    Vec3 c{0, 0, 0};
    for (int32_t id : r.ids)
      for (int k = 0; k < 3; ++k) c[k] += b.m.V[size_t(id)][k] / n;
    const int32_t ci = b.vertex(c);
    for (int k = 0; k < n; ++k) b.tri(ci, r.ids[size_t(k)], r.ids[size_t((k + 1) % n)]);
  } else {
    for (int k = 1; k + 1 < n; ++k) b.tri(r.ids[0], r.ids[size_t(k)], r.ids[size_t(k + 1)]);
  }
}

namespace {
using P2 = std::array<double, 2>;
double cross(const P2& o, const P2& a, const P2& b) {
  return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
}
// p inside or on the closed triangle abc (counter-clockwise).
bool in_triangle(const P2& p, const P2& a, const P2& b, const P2& c) {
  const double eps = 1e-12;
  return cross(a, b, p) >= -eps && cross(b, c, p) >= -eps && cross(c, a, p) >= -eps;
}
}  // namespace

std::vector<std::array<int, 3>> ear_clip(const std::vector<P2>& pts) {
  std::vector<int> loop(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) loop[i] = int(i);
  std::vector<std::array<int, 3>> out;
  while (loop.size() > 3) {
    const size_t n = loop.size();
    bool clipped = false;
    for (size_t k = 0; k < n && !clipped; ++k) {
      const int a = loop[(k + n - 1) % n], c = loop[k], d = loop[(k + 1) % n];
      if (cross(pts[size_t(a)], pts[size_t(c)], pts[size_t(d)]) <= 1e-12) continue;  // reflex or straight
      bool empty = true;
      for (int q : loop)
        if (q != a && q != c && q != d && in_triangle(pts[size_t(q)], pts[size_t(a)], pts[size_t(c)], pts[size_t(d)])) {
          empty = false;
          break;
        }
      if (!empty) continue;
      out.push_back({a, c, d});
      loop.erase(loop.begin() + long(k));
      clipped = true;
    }
    if (!clipped) return {};
  }
  if (loop.size() == 3) {
    if (cross(pts[size_t(loop[0])], pts[size_t(loop[1])], pts[size_t(loop[2])]) <= 1e-12) return {};
    out.push_back({loop[0], loop[1], loop[2]});
  }
  return out;
}

bool extrude(Builder& b, const std::vector<P2>& profile, double depth) {
  const auto tris = ear_clip(profile);
  if (tris.empty()) return false;
  const int n = int(profile.size());
  std::vector<int32_t> front(static_cast<size_t>(n)), back(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    front[size_t(k)] = b.vertex({profile[size_t(k)][0], 0.0, profile[size_t(k)][1]});
    back[size_t(k)] = b.vertex({profile[size_t(k)][0], depth, profile[size_t(k)][1]});
  }
  for (const auto& t : tris) {
    b.tri(front[size_t(t[0])], front[size_t(t[1])], front[size_t(t[2])]);
    b.tri(back[size_t(t[0])], back[size_t(t[2])], back[size_t(t[1])]);
  }
  for (int k = 0; k < n; ++k) {
    const int l = (k + 1) % n;
    b.quad(front[size_t(k)], back[size_t(k)], back[size_t(l)], front[size_t(l)]);
  }
  return true;
}

// ---- convex families ------------------------------------------------------------------

Mesh box(Rng& rng) {
  Builder b;
  const double rx = uniform(rng, 0.3, 1.0), ry = uniform(rng, 0.3, 1.0), h = uniform(rng, 0.3, 1.0);
  const Ring lo = ring(b, 4, rx, ry, 0, kPi / 4), hi = ring(b, 4, rx, ry, h, kPi / 4);
  zip(b, lo, hi);
  cap(b, lo, false), cap(b, hi, false);
  return b.m;
}

Mesh bevel_box(Rng& rng) {
  Builder b;
  const double h[3] = {uniform(rng, 0.4, 1.0), uniform(rng, 0.4, 1.0), uniform(rng, 0.4, 1.0)};
  const double bevel = uniform(rng, 0.12, 0.3) * std::min({h[0], h[1], h[2]});
  // Vertex (corner c, axis a): on the face of axis a, pulled in by the bevel along the others.
  int32_t id[8][3];
  for (int c = 0; c < 8; ++c)
    for (int a = 0; a < 3; ++a) {
      Vec3 p;
      for (int k = 0; k < 3; ++k) {
        const double s = (c >> k & 1) ? 1.0 : -1.0;
        p[k] = s * (k == a ? h[k] : h[k] - bevel);
      }
      id[c][a] = b.vertex(p);
    }
  for (int a = 0; a < 3; ++a) {
    const int o1 = (a + 1) % 3, o2 = (a + 2) % 3;
    for (int s = 0; s < 2; ++s) {  // the inset face of axis a, side s
      auto corner = [&](int u, int v) { return (s << a) | (u << o1) | (v << o2); };
      b.quad(id[corner(0, 0)][a], id[corner(1, 0)][a], id[corner(1, 1)][a], id[corner(0, 1)][a]);
    }
    // the bevel strips along axis a, between the faces of o1 and o2
    for (int u = 0; u < 2; ++u)
      for (int v = 0; v < 2; ++v) {
        const int c0 = (u << o1) | (v << o2), c1 = c0 | (1 << a);
        b.quad(id[c0][o1], id[c1][o1], id[c1][o2], id[c0][o2]);
      }
  }
  for (int c = 0; c < 8; ++c) b.tri(id[c][0], id[c][1], id[c][2]);
  return b.m;
}

Mesh prism(Rng& rng) {
  Builder b;
  const int n = randint(rng, 3, 16);
  const double r = uniform(rng, 0.4, 1.0), h = uniform(rng, 0.3, 1.5), ph = uniform(rng, 0, 2 * kPi);
  const Ring lo = ring(b, n, r, r, 0, ph), hi = ring(b, n, r, r, h, ph);
  zip(b, lo, hi);
  cap(b, lo, false), cap(b, hi, false);
  return b.m;
}

Mesh antiprism(Rng& rng) {
  Builder b;
  const int n = randint(rng, 3, 12);
  const double r = uniform(rng, 0.5, 1.0), h = uniform(rng, 0.3, 1.2);
  const Ring lo = ring(b, n, r, r, 0, 0), hi = ring(b, n, r, r, h, kPi / n);
  zip(b, lo, hi);
  cap(b, lo, false), cap(b, hi, false);
  return b.m;
}

Mesh cylinder(Rng& rng) {
  Builder b;
  const int n = randint(rng, 8, 16), rows = randint(rng, 1, 3);
  const double r = uniform(rng, 0.3, 1.0), h = uniform(rng, 0.4, 2.0);
  const bool centre = coin(rng, 0.5);
  std::vector<Ring> rs;
  for (int k = 0; k <= rows; ++k) rs.push_back(ring(b, n, r, r, h * k / rows));
  for (int k = 0; k < rows; ++k) zip(b, rs[size_t(k)], rs[size_t(k + 1)]);
  cap(b, rs.front(), centre), cap(b, rs.back(), centre);
  return b.m;
}

Mesh pyramid(Rng& rng) {
  Builder b;
  const int n = randint(rng, 3, 8);
  const double r = uniform(rng, 0.5, 1.0), h = uniform(rng, 0.4, 1.5);
  const Ring base = ring(b, n, r, r, 0, uniform(rng, 0, 2 * kPi));
  zip(b, base, pole(b, {0, 0, h}));
  cap(b, base, false);
  return b.m;
}

Mesh cone(Rng& rng) {
  Builder b;
  const int n = randint(rng, 8, 16);
  const double r = uniform(rng, 0.4, 1.0), h = uniform(rng, 0.5, 2.0);
  const Ring base = ring(b, n, r, r, 0);
  zip(b, base, pole(b, {0, 0, h}));
  cap(b, base, coin(rng, 0.5));
  return b.m;
}

Mesh frustum(Rng& rng) {
  Builder b;
  const int n = randint(rng, 4, 16);
  const double r0 = uniform(rng, 0.6, 1.0), r1 = r0 * uniform(rng, 0.3, 0.8), h = uniform(rng, 0.3, 1.2);
  const Ring lo = ring(b, n, r0, r0, 0), hi = ring(b, n, r1, r1, h);
  zip(b, lo, hi);
  const bool centre = n >= 8 && coin(rng, 0.5);
  cap(b, lo, centre), cap(b, hi, centre);
  return b.m;
}

Mesh uv_sphere(Rng& rng) {
  Builder b;
  const int rings = randint(rng, 3, 8), seg = randint(rng, 6, 16);
  std::vector<Ring> rs{pole(b, {0, 0, -1})};
  for (int k = 1; k < rings; ++k) {
    const double t = -kPi / 2 + kPi * k / rings;
    rs.push_back(ring(b, seg, std::cos(t), std::cos(t), std::sin(t)));
  }
  rs.push_back(pole(b, {0, 0, 1}));
  for (size_t k = 0; k + 1 < rs.size(); ++k) zip(b, rs[k], rs[k + 1]);
  return b.m;
}

Mesh ico_sphere(Rng& rng) {
  Builder b;
  const double g = (1 + std::sqrt(5.0)) / 2;
  const double P[12][3] = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                           {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  const int T[20][3] = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                        {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                        {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  auto unit = [](Vec3 p) {
    const double l = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    return Vec3{p[0] / l, p[1] / l, p[2] / l};
  };
  for (auto& p : P) b.vertex(unit({p[0], p[1], p[2]}));
  for (auto& t : T) b.tri(t[0], t[1], t[2]);
  const int levels = randint(rng, 0, 2);
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int32_t, int32_t>, int32_t> mid;
    auto midpoint = [&](int32_t u, int32_t v) {
      const auto key = std::minmax(u, v);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      const Vec3 a = b.m.V[size_t(u)], c = b.m.V[size_t(v)];
      const int32_t id = b.vertex(unit({a[0] + c[0], a[1] + c[1], a[2] + c[2]}));
      mid.emplace(key, id);
      return id;
    };
    std::vector<Face> faces;
    faces.swap(b.m.F);
    for (const Face& f : faces) {
      const int32_t ab = midpoint(f[0], f[1]), bc = midpoint(f[1], f[2]), ca = midpoint(f[2], f[0]);
      b.tri(f[0], ab, ca), b.tri(f[1], bc, ab), b.tri(f[2], ca, bc), b.tri(ab, bc, ca);
    }
  }
  return b.m;
}

Mesh capsule(Rng& rng) {
  Builder b;
  const int seg = randint(rng, 6, 12), cap_rings = randint(rng, 2, 4);
  const double half = uniform(rng, 0.3, 1.5);
  std::vector<Ring> rs{pole(b, {0, 0, -half - 1})};
  for (int k = 1; k <= cap_rings; ++k) {
    const double t = -kPi / 2 + kPi / 2 * k / cap_rings;
    rs.push_back(ring(b, seg, std::cos(t), std::cos(t), -half + std::sin(t)));
  }
  for (int k = cap_rings; k >= 1; --k) {
    const double t = -kPi / 2 + kPi / 2 * k / cap_rings;
    rs.push_back(ring(b, seg, std::cos(t), std::cos(t), half - std::sin(t)));
  }
  rs.push_back(pole(b, {0, 0, half + 1}));
  for (size_t k = 0; k + 1 < rs.size(); ++k) zip(b, rs[k], rs[k + 1]);
  return b.m;
}

// ---- rings with holes -----------------------------------------------------------------

Mesh torus(Rng& rng) {
  Builder b;
  const int major = randint(rng, 6, 16), minor = randint(rng, 3, 8);
  const double R = 1.0, r = uniform(rng, 0.25, 0.5);
  std::vector<std::vector<int32_t>> id(static_cast<size_t>(major), std::vector<int32_t>(static_cast<size_t>(minor)));
  for (int i = 0; i < major; ++i)
    for (int j = 0; j < minor; ++j) {
      const double u = 2 * kPi * i / major, v = 2 * kPi * j / minor;
      id[size_t(i)][size_t(j)] = b.vertex({(R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v)});
    }
  for (int i = 0; i < major; ++i)
    for (int j = 0; j < minor; ++j) {
      const size_t i1 = size_t((i + 1) % major), j1 = size_t((j + 1) % minor);
      b.quad(id[size_t(i)][size_t(j)], id[i1][size_t(j)], id[i1][j1], id[size_t(i)][j1]);
    }
  return b.m;
}

namespace {
// An outer ring and a concentric hole, extruded from z = 0 to h.
Mesh ring_with_hole(int outer_n, double outer_r, double outer_phase, int inner_n, double inner_r, double h) {
  Builder b;
  const Ring o0 = ring(b, outer_n, outer_r, outer_r, 0, outer_phase), o1 = ring(b, outer_n, outer_r, outer_r, h, outer_phase);
  const Ring i0 = ring(b, inner_n, inner_r, inner_r, 0), i1 = ring(b, inner_n, inner_r, inner_r, h);
  zip(b, o0, o1);
  zip(b, i0, i1);
  zip(b, i0, o0);  // bottom annulus
  zip(b, i1, o1);  // top annulus
  return b.m;
}
}  // namespace

Mesh hex_nut(Rng& rng) {
  return ring_with_hole(6, 1.0, coin(rng, 0.5) ? 0 : kPi / 6, randint(rng, 6, 16), uniform(rng, 0.35, 0.6),
                        uniform(rng, 0.3, 0.8));
}

Mesh washer(Rng& rng) {
  const int outer = randint(rng, 10, 24);
  return ring_with_hole(outer, 1.0, 0, randint(rng, 6, outer), uniform(rng, 0.35, 0.7), uniform(rng, 0.08, 0.3));
}

// ---- extrusions -----------------------------------------------------------------------

Mesh stairs(Rng& rng) {
  const int steps = randint(rng, 2, 6);
  const double run = uniform(rng, 0.2, 0.4), rise = uniform(rng, 0.15, 0.35);
  std::vector<P2> p{{0, 0}, {steps * run, 0}};
  for (int i = steps; i >= 1; --i) p.push_back({i * run, i * rise}), p.push_back({(i - 1) * run, i * rise});
  Builder b;
  extrude(b, p, uniform(rng, 0.5, 1.5) * steps * run);
  return b.m;
}

Mesh l_beam(Rng& rng) {
  const double a = uniform(rng, 0.6, 1.2), c = uniform(rng, 0.6, 1.2), t = uniform(rng, 0.15, 0.35) * std::min(a, c);
  Builder b;
  extrude(b, {{0, 0}, {a, 0}, {a, t}, {t, t}, {t, c}, {0, c}}, uniform(rng, 0.3, 2.0));
  return b.m;
}

Mesh t_beam(Rng& rng) {
  const double w = uniform(rng, 0.8, 1.4), h = uniform(rng, 0.6, 1.4), t = uniform(rng, 0.15, 0.3) * std::min(w, h);
  const double s = uniform(rng, 0.12, 0.25) * w;  // half the stem's width
  Builder b;
  extrude(b, {{w / 2 - s, 0}, {w / 2 + s, 0}, {w / 2 + s, h - t}, {w, h - t}, {w, h}, {0, h}, {0, h - t}, {w / 2 - s, h - t}},
          uniform(rng, 0.3, 2.0));
  return b.m;
}

Mesh u_channel(Rng& rng) {
  const double w = uniform(rng, 0.6, 1.4), h = uniform(rng, 0.5, 1.2), t = uniform(rng, 0.12, 0.25) * std::min(w, h);
  Builder b;
  extrude(b, {{0, 0}, {w, 0}, {w, h}, {w - t, h}, {w - t, t}, {t, t}, {t, h}, {0, h}}, uniform(rng, 0.3, 2.0));
  return b.m;
}

// ---- voxel unions ----------------------------------------------------------------------

namespace {
using Cell = std::array<int, 3>;
using G2 = std::array<int, 2>;
}  // namespace

Mesh voxels(Rng& rng) {
  std::set<Cell> cells{{0, 0, 0}};
  const int count = randint(rng, 2, 8);
  while (int(cells.size()) < count) {
    auto it = cells.begin();
    std::advance(it, randint(rng, 0, int(cells.size()) - 1));
    Cell c = *it;
    const int d = randint(rng, 0, 5);
    c[size_t(d / 2)] += d % 2 ? 1 : -1;
    cells.insert(c);
  }
  // Boundary unit squares grouped by plane: (axis, side, level) -> cells (u, v) in that plane,
  // u along axis + 1 and v along axis + 2.
  std::map<std::array<int, 3>, std::set<G2>> planes;
  for (const Cell& c : cells)
    for (int a = 0; a < 3; ++a)
      for (int s = 0; s < 2; ++s) {
        Cell n = c;
        n[size_t(a)] += s ? 1 : -1;
        if (cells.count(n)) continue;
        planes[{a, s, c[size_t(a)] + s}].insert({c[size_t((a + 1) % 3)], c[size_t((a + 2) % 3)]});
      }
  // Each plane's 4-connected regions as counter-clockwise loops of grid points.
  struct Loop {
    int axis, side, level;
    std::vector<G2> pts;
  };
  std::vector<Loop> loops;
  for (const auto& [key, squares] : planes) {
    std::set<G2> left = squares;
    while (!left.empty()) {
      std::set<G2> region;
      std::vector<G2> stack{*left.begin()};
      left.erase(left.begin());
      while (!stack.empty()) {
        const G2 q = stack.back();
        stack.pop_back();
        region.insert(q);
        for (const G2 d : {G2{1, 0}, G2{-1, 0}, G2{0, 1}, G2{0, -1}}) {
          const G2 n{q[0] + d[0], q[1] + d[1]};
          if (left.erase(n)) stack.push_back(n);
        }
      }
      std::map<G2, G2> next;  // directed boundary edges, the region on their left
      bool pinched = false;
      auto edge = [&](G2 a, G2 b) { pinched |= !next.emplace(a, b).second; };
      for (const G2& q : region) {
        const int u = q[0], v = q[1];
        if (!region.count({u, v - 1})) edge({u, v}, {u + 1, v});
        if (!region.count({u + 1, v})) edge({u + 1, v}, {u + 1, v + 1});
        if (!region.count({u, v + 1})) edge({u + 1, v + 1}, {u, v + 1});
        if (!region.count({u - 1, v})) edge({u, v + 1}, {u, v});
      }
      if (pinched) return {};
      Loop l{key[0], key[1], key[2], {}};
      G2 p = next.begin()->first;
      do {
        l.pts.push_back(p);
        p = next.at(p);
      } while (p != next.begin()->first && l.pts.size() <= next.size());
      if (l.pts.size() != next.size()) return {};  // a hole: more than one loop
      loops.push_back(std::move(l));
    }
  }
  auto to3 = [](const Loop& l, const G2& q) {
    Cell c;
    c[size_t(l.axis)] = l.level, c[size_t((l.axis + 1) % 3)] = q[0], c[size_t((l.axis + 2) % 3)] = q[1];
    return c;
  };
  // A loop keeps its own corners and every other loop's corners it passes through, so that
  // neighbouring polygons share their edges' vertices (no T-junctions).
  std::set<Cell> corners;
  for (const Loop& l : loops) {
    const size_t n = l.pts.size();
    for (size_t k = 0; k < n; ++k) {
      const G2 &a = l.pts[(k + n - 1) % n], &c = l.pts[k], &d = l.pts[(k + 1) % n];
      if ((c[0] - a[0]) * (d[1] - c[1]) - (c[1] - a[1]) * (d[0] - c[0]) != 0) corners.insert(to3(l, c));
    }
  }
  Builder b;
  std::map<Cell, int32_t> ids;
  for (const Loop& l : loops) {
    std::vector<P2> poly;
    std::vector<int32_t> poly_ids;
    for (const G2& q : l.pts) {
      const Cell c = to3(l, q);
      if (!corners.count(c)) continue;
      auto [it, fresh] = ids.emplace(c, 0);
      if (fresh) it->second = b.vertex({double(c[0]), double(c[1]), double(c[2])});
      poly.push_back({double(q[0]), double(q[1])});
      poly_ids.push_back(it->second);
    }
    const auto tris = ear_clip(poly);
    if (tris.empty()) return {};
    for (const auto& t : tris) {
      if (l.side)
        b.tri(poly_ids[size_t(t[0])], poly_ids[size_t(t[1])], poly_ids[size_t(t[2])]);
      else
        b.tri(poly_ids[size_t(t[0])], poly_ids[size_t(t[2])], poly_ids[size_t(t[1])]);
    }
  }
  return b.m;
}

}  // namespace treemesh::synth
