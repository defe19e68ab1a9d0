// Input point clouds for generation.
#include "treemesh/model/point_input.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include <meshoptimizer.h>

#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/model/sampler.hpp"

namespace treemesh {

Mesh decimate(const Mesh& m, int64_t target_faces) {
  if (target_faces <= 0 || int64_t(m.F.size()) <= target_faces) return m;
  // weld equal positions so that simplification sees a connected surface
  std::vector<float> pos;
  std::vector<unsigned> remap(m.V.size());
  {
    std::vector<float> raw(m.V.size() * 3);
    for (size_t i = 0; i < m.V.size(); ++i)
      for (int k = 0; k < 3; ++k) raw[3 * i + k] = float(m.V[i][k]);
    size_t unique = meshopt_generateVertexRemap(remap.data(), nullptr, m.V.size(), raw.data(), m.V.size(),
                                                3 * sizeof(float));
    pos.resize(unique * 3);
    meshopt_remapVertexBuffer(pos.data(), raw.data(), m.V.size(), 3 * sizeof(float), remap.data());
  }
  std::vector<unsigned> idx(m.F.size() * 3), out(m.F.size() * 3);
  for (size_t f = 0; f < m.F.size(); ++f)
    for (int k = 0; k < 3; ++k) idx[3 * f + k] = remap[m.F[f][k]];
  float err = 0;
  size_t n = meshopt_simplify(out.data(), idx.data(), idx.size(), pos.data(), pos.size() / 3, 3 * sizeof(float),
                              size_t(target_faces) * 3, 1.0f, 0, &err);
  Mesh d;
  d.V.resize(pos.size() / 3);
  for (size_t i = 0; i < d.V.size(); ++i) d.V[i] = {pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]};
  for (size_t f = 0; f + 2 < n; f += 3) d.F.push_back({int32_t(out[f]), int32_t(out[f + 1]), int32_t(out[f + 2])});
  if (d.F.empty()) fail("decimation to {} faces left no faces", target_faces);
  return d;
}

namespace {

// Farthest-point subset of `pts` (mesh/sampling.hpp's FPS on doubles). [O(n |pts|)]
std::vector<Point3f> fps_subset(const std::vector<Point3f>& pts, int64_t n) {
  std::vector<Vec3> v;
  v.reserve(pts.size());
  for (auto& p : pts) v.push_back({p[0], p[1], p[2]});
  std::vector<Point3f> out;
  for (int32_t i : farthest_point_sample(v, std::min<int64_t>(n, int64_t(v.size())))) out.push_back(pts[size_t(i)]);
  return out;
}

std::string lower_ext(const std::string& path) {
  auto dot = path.find_last_of('.');
  std::string e = dot == std::string::npos ? "" : path.substr(dot + 1);
  for (auto& ch : e) ch = char(std::tolower(static_cast<unsigned char>(ch)));
  return e;
}

struct PlyHeader {
  bool binary = false;
  int64_t vertices = 0, faces = 0;
  std::vector<std::pair<std::string, std::string>> vertex_props;  // (type, name)
  size_t data_offset = 0;
  bool vertex_first = true;
};

PlyHeader parse_ply_header(const std::string& bytes, const std::string& path) {
  PlyHeader h;
  auto end = bytes.find("end_header");
  if (bytes.rfind("ply", 0) != 0 || end == std::string::npos) fail("{}: not a PLY file", path);
  auto nl = bytes.find('\n', end);
  if (nl == std::string::npos) fail("{}: PLY header ends without a newline", path);
  h.data_offset = nl + 1;
  std::istringstream in(bytes.substr(0, end));
  std::string line, current;
  bool seen_element = false;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string w;
    ls >> w;
    if (w == "format") {
      std::string f;
      ls >> f;
      if (f == "binary_little_endian") h.binary = true;
      else if (f != "ascii") fail("{}: PLY format {} is not supported", path, f);
    } else if (w == "element") {
      int64_t n = 0;
      ls >> current >> n;
      if (current == "vertex") {
        h.vertices = n;
        if (seen_element) h.vertex_first = false;
      } else if (current == "face") {
        h.faces = n;
      }
      seen_element = true;
    } else if (w == "property" && current == "vertex") {
      std::string type, name;
      ls >> type >> name;
      if (type == "list") fail("{}: list property in the vertex element", path);
      h.vertex_props.emplace_back(type, name);
    }
  }
  return h;
}

int ply_type_size(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

}  // namespace

bool is_point_cloud_file(const std::string& path) {
  auto e = lower_ext(path);
  if (e == "xyz") return true;
  if (e != "ply") return false;
  auto bytes = read_file(path);
  return parse_ply_header(bytes, path).faces == 0;
}

std::vector<Point3f> read_point_cloud(const std::string& path) {
  auto bytes = read_file(path);
  std::vector<Point3f> pts;
  if (lower_ext(path) == "xyz") {
    std::istringstream in(bytes);
    std::string line;
    int64_t lineno = 0;
    while (std::getline(in, line)) {
      ++lineno;
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ls(line);
      double x, y, z;
      if (!(ls >> x >> y >> z)) fail("{}: line {}: expected three numbers", path, lineno);
      if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) fail("{}: line {}: not finite", path, lineno);
      pts.push_back({float(x), float(y), float(z)});
    }
  } else {
    PlyHeader h = parse_ply_header(bytes, path);
    if (!h.vertex_first) fail("{}: the vertex element must come first", path);
    int xi = -1, yi = -1, zi = -1;
    for (size_t i = 0; i < h.vertex_props.size(); ++i) {
      auto& n = h.vertex_props[i].second;
      if (n == "x") xi = int(i);
      if (n == "y") yi = int(i);
      if (n == "z") zi = int(i);
      if (ply_type_size(h.vertex_props[i].first) == 0) fail("{}: unknown PLY type {}", path, h.vertex_props[i].first);
    }
    if (xi < 0 || yi < 0 || zi < 0) fail("{}: PLY vertices lack x, y or z", path);
    if (h.binary) {
      size_t stride = 0;
      std::vector<size_t> off;
      for (auto& [t, n] : h.vertex_props) off.push_back(stride), stride += size_t(ply_type_size(t));
      if (h.vertices < 0 || (bytes.size() - h.data_offset) / stride < size_t(h.vertices))
        fail("{}: PLY data holds fewer than {} vertices", path, h.vertices);
      auto read = [&](size_t at, const std::string& t) -> double {
        if (t == "float" || t == "float32") { float f; std::memcpy(&f, &bytes[at], 4); return f; }
        if (t == "double" || t == "float64") { double d; std::memcpy(&d, &bytes[at], 8); return d; }
        fail("{}: x/y/z must be float or double, got {}", path, t);
      };
      for (int64_t v = 0; v < h.vertices; ++v) {
        size_t base = h.data_offset + size_t(v) * stride;
        Point3f p{float(read(base + off[xi], h.vertex_props[xi].first)), float(read(base + off[yi], h.vertex_props[yi].first)),
                  float(read(base + off[zi], h.vertex_props[zi].first))};
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) fail("{}: vertex {} is not finite", path, v);
        pts.push_back(p);
      }
    } else {
      std::istringstream in(bytes.substr(h.data_offset));
      for (int64_t v = 0; v < h.vertices; ++v) {
        std::vector<double> vals(h.vertex_props.size());
        for (auto& x : vals)
          if (!(in >> x)) fail("{}: PLY vertex {}: expected {} numbers", path, v, vals.size());
        pts.push_back({float(vals[xi]), float(vals[yi]), float(vals[zi])});
      }
    }
  }
  if (pts.empty()) fail("{}: no points", path);
  return pts;
}

void normalize_points_for_inference(std::vector<Point3f>& pts) {
  if (pts.empty()) return;
  double lo[3], hi[3];
  for (int k = 0; k < 3; ++k) lo[k] = hi[k] = pts[0][k];
  for (auto& p : pts)
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], double(p[k])), hi[k] = std::max(hi[k], double(p[k]));
  double diag = 0;
  for (int k = 0; k < 3; ++k) diag += (hi[k] - lo[k]) * (hi[k] - lo[k]);
  diag = std::sqrt(diag);
  for (auto& p : pts)
    for (int k = 0; k < 3; ++k)
      p[k] = float(std::clamp((double(p[k]) - 0.5 * (lo[k] + hi[k])) / (diag + 1e-6), -0.5, 0.5));
}

std::vector<Point3f> prepare_input_points(const std::string& path, const PointInputOptions& opt) {
  std::vector<Point3f> pts;
  if (is_point_cloud_file(path)) {
    pts = read_point_cloud(path);
    if (int64_t(pts.size()) > opt.points) {
      pts = opt.sampling == PointSampling::Fps ? fps_subset(pts, opt.points) : [&] {
        // uniform subset, deterministic for the seed
        std::vector<Point3f> sub(pts);
        Rng rng(opt.seed);
        for (size_t i = 0; i < size_t(opt.points); ++i) std::swap(sub[i], sub[i + size_t(rng.uniform() * double(sub.size() - i))]);
        sub.resize(size_t(opt.points));
        return sub;
      }();
    }
    normalize_points_for_inference(pts);
    return pts;
  }
  Mesh m = read_mesh(path);
  normalize(m, NormalizeMode::Inference);  // the reference normalizes before decimating
  if (opt.decimate_faces > 0) m = decimate(m, opt.decimate_faces);
  const int64_t n = opt.sampling == PointSampling::Uniform ? opt.points : opt.points * 10;
  for (auto& p : sample_surface_points(m, n, opt.seed)) pts.push_back({float(p[0]), float(p[1]), float(p[2])});
  if (opt.sampling == PointSampling::Fps) pts = fps_subset(pts, opt.points);
  return pts;
}

}  // namespace treemesh
