#include "treemesh/eval/render.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "treemesh/error.hpp"
#include "treemesh/eval/metrics.hpp"
#include "treemesh/mesh/vec3.hpp"

namespace treemesh::eval {
using namespace treemesh::vec3;

namespace {
struct Camera {
  Vec3 right, up, forward;  // orthonormal; forward points from the eye into the scene
  double scale = 1, cx = 0, cy = 0;  // screen = (dot(p, right), -dot(p, up)) * scale + c
};

// Orthographic camera looking along -eye_direction, z up, fitted to the mesh with a margin.
Camera make_camera(const Mesh& m, const Vec3& eye_direction, int size) {
  Camera c;
  double len = norm(eye_direction);
  if (!(len > 0)) fail("render: eye direction must be non-zero");
  c.forward = mul(eye_direction, -1.0 / len);
  Vec3 world_up{0, 0, 1};
  c.right = cross(c.forward, world_up);
  if (norm(c.right) < 1e-9) c.right = {1, 0, 0};  // looking straight down
  c.right = mul(c.right, 1.0 / norm(c.right));
  c.up = cross(c.right, c.forward);
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const Face& f : m.F)
    for (int32_t v : f) {
      double x = dot(m.V[v], c.right), y = dot(m.V[v], c.up);
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
  double extent = std::max({x1 - x0, y1 - y0, 1e-12});
  c.scale = 0.9 * size / extent;
  c.cx = 0.5 * size - 0.5 * (x0 + x1) * c.scale;
  c.cy = 0.5 * size + 0.5 * (y0 + y1) * c.scale;
  return c;
}

struct ScreenPoint {
  double x, y, depth;
};
ScreenPoint project(const Camera& c, const Vec3& p) {
  return {dot(p, c.right) * c.scale + c.cx, -dot(p, c.up) * c.scale + c.cy, dot(p, c.forward)};
}
}  // namespace

Image render_mesh(const Mesh& input, const RenderOptions& o) {
  if (o.size < 16 || o.size > 8192) fail("render: --size must be in 16..8192 (got {})", o.size);
  if (o.supersample < 1 || o.supersample > 4) fail("render: supersample must be in 1..4");
  if (input.F.empty()) fail("render: the mesh has no faces");
  Mesh m = input;
  apply_frame(m, box_frame(m));
  const int S = o.size * o.supersample;
  Camera cam = make_camera(m, o.eye_direction, S);
  std::vector<ScreenPoint> sp(m.V.size());
  for (size_t v = 0; v < m.V.size(); ++v) sp[v] = project(cam, m.V[v]);

  std::vector<double> zbuf(static_cast<size_t>(S) * S, std::numeric_limits<double>::infinity());
  std::vector<float> color(3 * static_cast<size_t>(S) * S);
  for (size_t i = 0; i < zbuf.size(); ++i)
    for (int k = 0; k < 3; ++k) color[3 * i + k] = kBackground[k];
  const Vec3 light = mul(add(mul(cam.forward, -1.0), add(mul(cam.up, 0.6), mul(cam.right, -0.3))),
                         1.0 / norm(add(mul(cam.forward, -1.0), add(mul(cam.up, 0.6), mul(cam.right, -0.3)))));
  const float front[3] = {150, 175, 215}, back[3] = {235, 140, 60};

  for (const Face& f : m.F) {
    Vec3 n = face_cross(m, f);
    double nl = norm(n);
    if (!(nl > 0)) continue;
    n = mul(n, 1.0 / nl);
    bool facing = dot(n, cam.forward) < 0;
    Vec3 shading_normal = facing ? n : mul(n, -1.0);
    double lambert = std::max(0.0, dot(shading_normal, light));
    double shade = 0.35 + 0.65 * lambert;
    const float* base = facing ? front : back;
    const ScreenPoint &a = sp[f[0]], &b = sp[f[1]], &c = sp[f[2]];
    double area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if (std::abs(area) < 1e-12) continue;
    int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x, b.x, c.x}))));
    int x1 = std::min(S - 1, static_cast<int>(std::ceil(std::max({a.x, b.x, c.x}))));
    int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y, b.y, c.y}))));
    int y1 = std::min(S - 1, static_cast<int>(std::ceil(std::max({a.y, b.y, c.y}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        double px = x + 0.5, py = y + 0.5;
        double w0 = ((b.x - px) * (c.y - py) - (b.y - py) * (c.x - px)) / area;
        double w1 = ((c.x - px) * (a.y - py) - (c.y - py) * (a.x - px)) / area;
        double w2 = 1.0 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        double z = w0 * a.depth + w1 * b.depth + w2 * c.depth;
        size_t i = static_cast<size_t>(y) * S + x;
        if (z >= zbuf[i]) continue;
        zbuf[i] = z;
        for (int k = 0; k < 3; ++k) color[3 * i + k] = static_cast<float>(base[k] * shade);
      }
  }

  if (o.wireframe) {  // edges drawn where they are not hidden (small depth tolerance)
    const double bias = 2e-3;
    const float line[3] = {40, 45, 60};
    for (const Face& f : m.F)
      for (int e = 0; e < 3; ++e) {
        const ScreenPoint &p = sp[f[e]], &q = sp[f[(e + 1) % 3]];
        int steps = static_cast<int>(std::ceil(std::max(std::abs(q.x - p.x), std::abs(q.y - p.y)))) + 1;
        for (int s = 0; s <= steps; ++s) {
          double t = static_cast<double>(s) / steps;
          int x = static_cast<int>(p.x + t * (q.x - p.x)), y = static_cast<int>(p.y + t * (q.y - p.y));
          if (x < 0 || y < 0 || x >= S || y >= S) continue;
          size_t i = static_cast<size_t>(y) * S + x;
          double z = p.depth + t * (q.depth - p.depth);
          if (z > zbuf[i] + bias) continue;
          for (int k = 0; k < 3; ++k) color[3 * i + k] = 0.25f * color[3 * i + k] + 0.75f * line[k];
        }
      }
  }

  Image img;
  img.width = img.height = o.size;
  img.rgb.resize(3 * static_cast<size_t>(o.size) * o.size);
  const int ss = o.supersample;
  for (int y = 0; y < o.size; ++y)
    for (int x = 0; x < o.size; ++x)
      for (int k = 0; k < 3; ++k) {
        float sum = 0;
        for (int dy = 0; dy < ss; ++dy)
          for (int dx = 0; dx < ss; ++dx) sum += color[3 * ((static_cast<size_t>(y) * ss + dy) * S + x * ss + dx) + k];
        img.rgb[3 * (static_cast<size_t>(y) * o.size + x) + k] =
            static_cast<uint8_t>(std::clamp(std::lround(sum / (ss * ss)), 0L, 255L));
      }
  return img;
}

}  // namespace treemesh::eval
