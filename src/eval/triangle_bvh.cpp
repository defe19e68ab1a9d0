#include "treemesh/eval/triangle_bvh.hpp"

#include <algorithm>
#include <cstring>
#include <unordered_map>
#include <limits>

#include "treemesh/mesh/vec3.hpp"

namespace treemesh::eval {
using namespace treemesh::vec3;

namespace {
constexpr int32_t kLeafSize = 4;

// Closest point on segment [a, b] to p. [O(1)]
Vec3 closest_on_segment(const Vec3& p, const Vec3& a, const Vec3& b) {
  Vec3 ab = sub(b, a);
  double len2 = dot(ab, ab);
  if (len2 <= 0.0) return a;
  double t = std::clamp(dot(sub(p, a), ab) / len2, 0.0, 1.0);
  return add(a, mul(ab, t));
}

// Squared distance from p to a box. [O(1)]
double box_dist2(const Vec3& p, const double* lo, const double* hi) {
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    double d = p[k] < lo[k] ? lo[k] - p[k] : (p[k] > hi[k] ? p[k] - hi[k] : 0.0);
    d2 += d * d;
  }
  return d2;
}
}  // namespace

Vec3 closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  Vec3 ab = sub(b, a), ac = sub(c, a);
  Vec3 n = cross(ab, ac);
  double scale = std::max({dot(ab, ab), dot(ac, ac), dot(sub(c, b), sub(c, b))});
  if (dot(n, n) <= 1e-24 * scale * scale) {  // degenerate: the closest of the three edges
    Vec3 best = closest_on_segment(p, a, b);
    for (Vec3 q : {closest_on_segment(p, b, c), closest_on_segment(p, c, a)})
      if (dist2(p, q) < dist2(p, best)) best = q;
    return best;
  }
  // Voronoi regions of the vertices, then edges, then the interior.
  Vec3 ap = sub(p, a);
  double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return a;
  Vec3 bp = sub(p, b);
  double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return b;
  double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return add(a, mul(ab, d1 / (d1 - d3)));
  Vec3 cp = sub(p, c);
  double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return c;
  double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return add(a, mul(ac, d2 / (d2 - d6)));
  double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return add(b, mul(sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))));
  double denom = 1.0 / (va + vb + vc);
  return add(a, add(mul(ab, vb * denom), mul(ac, vc * denom)));
}

TriangleBVH::TriangleBVH(const Mesh& m) : faces_(static_cast<int32_t>(m.F.size())) {
  // Distinct corner sets (orientation and corner order ignored), first occurrence kept.
  struct KeyHash {
    size_t operator()(const std::array<Vec3, 3>& t) const {
      uint64_t h = 1469598103934665603ull;
      for (const Vec3& v : t)
        for (double c : v) {
          uint64_t bits;
          std::memcpy(&bits, &c, 8);
          h = (h ^ bits) * 1099511628211ull;
        }
      return static_cast<size_t>(h ^ (h >> 29));
    }
  };
  std::unordered_map<std::array<Vec3, 3>, int32_t, KeyHash> seen;
  seen.reserve(m.F.size());
  tri_.reserve(m.F.size());
  for (size_t f = 0; f < m.F.size(); ++f) {
    std::array<Vec3, 3> key = {m.V[m.F[f][0]], m.V[m.F[f][1]], m.V[m.F[f][2]]};
    std::sort(key.begin(), key.end());
    if (!seen.emplace(key, static_cast<int32_t>(tri_.size())).second) continue;
    tri_.push_back({m.V[m.F[f][0]], m.V[m.F[f][1]], m.V[m.F[f][2]]});
    face_of_.push_back(static_cast<int32_t>(f));
  }
  order_.resize(tri_.size());
  for (size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<int32_t>(i);
  if (!tri_.empty()) {
    nodes_.reserve(2 * tri_.size() / kLeafSize + 2);
    build(0, static_cast<int32_t>(tri_.size()));
  }
}

// Recursively splits order_[first, first + count) at the median centroid of the longest
// box axis. [O(count log count)]
int32_t TriangleBVH::build(int32_t first, int32_t count) {
  int32_t id = static_cast<int32_t>(nodes_.size());
  nodes_.emplace_back();
  Node node;
  for (int k = 0; k < 3; ++k) {
    node.lo[k] = std::numeric_limits<double>::infinity();
    node.hi[k] = -std::numeric_limits<double>::infinity();
  }
  for (int32_t i = first; i < first + count; ++i)
    for (const Vec3& v : tri_[order_[i]])
      for (int k = 0; k < 3; ++k) {
        node.lo[k] = std::min(node.lo[k], v[k]);
        node.hi[k] = std::max(node.hi[k], v[k]);
      }
  node.first = first;
  node.count = count;
  node.min_face = face_of_[*std::min_element(order_.begin() + first, order_.begin() + first + count)];
  if (count > kLeafSize) {
    int axis = 0;
    for (int k = 1; k < 3; ++k)
      if (node.hi[k] - node.lo[k] > node.hi[axis] - node.lo[axis]) axis = k;
    auto centroid = [&](int32_t f) { return tri_[f][0][axis] + tri_[f][1][axis] + tri_[f][2][axis]; };
    int32_t half = count / 2;
    std::nth_element(order_.begin() + first, order_.begin() + first + half,
                     order_.begin() + first + count,
                     [&](int32_t x, int32_t y) { return centroid(x) < centroid(y); });
    node.left = build(first, half);
    node.right = build(first + half, count - half);
  }
  nodes_[id] = node;
  return id;
}

ClosestHit TriangleBVH::closest(const Vec3& p) const {
  ClosestHit best;
  if (nodes_.empty()) return best;
  best.distance2 = std::numeric_limits<double>::infinity();
  // Depth-first, nearer child first; a box farther than the best hit is skipped, and so is
  // one exactly as far whose faces all have higher indices than the best (ties go to the
  // lowest index; without this, a million copies of one triangle made every query visit
  // every copy).
  std::vector<std::pair<double, int32_t>> stack;
  stack.reserve(64);
  stack.push_back({box_dist2(p, nodes_[0].lo, nodes_[0].hi), 0});
  while (!stack.empty()) {
    auto [d2box, id] = stack.back();
    stack.pop_back();
    const Node& n = nodes_[id];
    if (d2box > best.distance2 || (d2box == best.distance2 && n.min_face > best.face)) continue;
    if (n.left < 0) {
      for (int32_t i = n.first; i < n.first + n.count; ++i) {
        const int32_t t = order_[i], f = face_of_[t];
        Vec3 q = closest_point_on_triangle(p, tri_[t][0], tri_[t][1], tri_[t][2]);
        double d2 = dist2(p, q);
        if (d2 < best.distance2 || (d2 == best.distance2 && f < best.face)) {
          best = {f, d2, q};
        }
      }
      continue;
    }
    double dl = box_dist2(p, nodes_[n.left].lo, nodes_[n.left].hi);
    double dr = box_dist2(p, nodes_[n.right].lo, nodes_[n.right].hi);
    // Push the farther child first so the nearer one is explored first (on a tie, the one
    // holding the lower face index).
    const bool left_first = dl < dr || (dl == dr && nodes_[n.left].min_face <= nodes_[n.right].min_face);
    if (left_first) {
      stack.push_back({dr, n.right});
      stack.push_back({dl, n.left});
    } else {
      stack.push_back({dl, n.left});
      stack.push_back({dr, n.right});
    }
  }
  return best;
}

}  // namespace treemesh::eval
