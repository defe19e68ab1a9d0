// Point-cloud readers: .xyz lines and face-less PLY (ascii or binary little endian).
#include "treemesh/mesh/formats/point_cloud.hpp"

#include <cmath>
#include <sstream>

#include "ply_types.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/util/byte_reader.hpp"

namespace treemesh {
namespace {

using detail::ply_type_size;

struct PlyHeader {
  bool binary = false;
  int64_t vertices = 0, faces = 0;
  std::vector<std::pair<std::string, std::string>> vertex_props;  // (type, name)
  size_t data_offset = 0;
  bool vertex_first = true;
};

// [O(header)]
PlyHeader parse_ply_header(std::string_view bytes, const std::string& path) {
  PlyHeader h;
  auto end = bytes.find("end_header");
  if (!bytes.starts_with("ply")) fail("{}: not a PLY file", path);
  if (end == std::string_view::npos) fail("{}: PLY header has no end_header line", path);
  auto nl = bytes.find('\n', end);
  if (nl == std::string_view::npos) fail("{}: PLY header ends without a newline", path);
  h.data_offset = nl + 1;
  std::istringstream in{std::string(bytes.substr(0, end))};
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
      ls >> current >> n;  // past int64 n is INT64_MAX: refused by the data that follows
      if (n < 0) fail("{}: PLY element {} has {} items", path, current, n);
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

}  // namespace

std::vector<Point3f> parse_xyz_points(std::string_view bytes, const std::string& where) {
  std::vector<Point3f> pts;
  std::istringstream in{std::string(bytes)};
  std::string line;
  int64_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    double x, y, z;
    if (!(ls >> x >> y >> z)) fail("{}: line {}: expected three numbers", where, lineno);
    const Point3f p{float(x), float(y), float(z)};  // 1e39 is a double but no float: checked as stored
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      fail("{}: line {}: not finite (as float32)", where, lineno);
    pts.push_back(p);
  }
  return pts;
}

bool ply_has_no_faces(std::string_view bytes, const std::string& where) {
  return parse_ply_header(bytes, where).faces == 0;
}

std::vector<Point3f> parse_ply_points(std::string_view bytes, const std::string& where) {
  const PlyHeader h = parse_ply_header(bytes, where);
  if (!h.vertex_first) fail("{}: the vertex element must come first", where);
  int xi = -1, yi = -1, zi = -1;
  for (size_t i = 0; i < h.vertex_props.size(); ++i) {
    auto& n = h.vertex_props[i].second;
    if (n == "x") xi = int(i);
    if (n == "y") yi = int(i);
    if (n == "z") zi = int(i);
    if (ply_type_size(h.vertex_props[i].first) == 0) fail("{}: unknown PLY type {}", where, h.vertex_props[i].first);
  }
  if (xi < 0 || yi < 0 || zi < 0) fail("{}: PLY vertices lack x, y or z", where);
  std::vector<Point3f> pts;
  if (h.binary) {
    size_t stride = 0;
    std::vector<size_t> off;
    for (auto& [t, n] : h.vertex_props) off.push_back(stride), stride += size_t(ply_type_size(t));
    if (h.vertices < 0 || (bytes.size() - h.data_offset) / stride < size_t(h.vertices))
      fail("{}: PLY data holds fewer than {} vertices", where, h.vertices);
    for (int i : {xi, yi, zi}) {
      const std::string& t = h.vertex_props[size_t(i)].first;
      if (t != "float" && t != "float32" && t != "double" && t != "float64")
        fail("{}: x/y/z must be float or double, got {}", where, t);
    }
    ByteReader r(bytes, where);
    auto coord = [&](size_t base, int i) -> float {
      const std::string& t = h.vertex_props[size_t(i)].first;
      r.seek(base + off[size_t(i)], "vertex block");
      return ply_type_size(t) == 4 ? r.f32("vertex block") : float(r.f64("vertex block"));
    };
    pts.reserve(size_t(h.vertices));
    for (int64_t v = 0; v < h.vertices; ++v) {
      const size_t base = h.data_offset + size_t(v) * stride;
      Point3f p{coord(base, xi), coord(base, yi), coord(base, zi)};
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) fail("{}: vertex {} is not finite", where, v);
      pts.push_back(p);
    }
  } else {
    std::istringstream in{std::string(bytes.substr(h.data_offset))};
    for (int64_t v = 0; v < h.vertices; ++v) {
      std::vector<double> vals(h.vertex_props.size());
      for (auto& x : vals)
        if (!(in >> x)) fail("{}: PLY vertex {}: expected {} numbers", where, v, vals.size());
      const Point3f p{float(vals[size_t(xi)]), float(vals[size_t(yi)]), float(vals[size_t(zi)])};
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
        fail("{}: vertex {} is not finite (as float32)", where, v);
      pts.push_back(p);
    }
  }
  return pts;
}

bool is_point_cloud_file(const std::string& path) {
  const MeshFormat* f = format_of(path);
  if (!f || !f->read_points) return false;
  return !f->is_point_cloud || f->is_point_cloud(read_file(path), path);
}

std::vector<Point3f> read_point_cloud(const std::string& path) {
  const MeshFormat* f = format_of(path);
  if (!f || !f->read_points) fail("{}: not a point-cloud format (.xyz, .xyzn, .xyzrgb, .pts, .npy, .pcd, or .ply without faces)", path);
  std::vector<Point3f> pts = f->read_points(read_file(path), path);
  if (pts.empty()) fail("{}: no points", path);
  return pts;
}

}  // namespace treemesh
