// The .pts, .npy and .pcd point-cloud readers (point_cloud.cpp has .xyz and .ply): .pts (an
// optional count line, then "x y z ..." lines), .npy (numpy arrays N x 3 or N x 6, float32 /
// float64, C order: MeshAnything's input) and .pcd (the Point Cloud Library's format: DATA
// ascii or binary; x, y, z fields as F 4 or F 8; points with a non-finite coordinate skipped,
// as organized clouds mark holes with NaN).
// Every size in a header is checked against the file before anything is allocated.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/util/byte_reader.hpp"

namespace treemesh {
namespace {

bool finite3(const Point3f& p) { return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]); }

// The value of `key` in a numpy header dict ("'descr': '<f4', 'fortran_order': False,
// 'shape': (100, 3), }"), up to the next ',' at depth 0 (or the closing brace). [O(header)]
std::string npy_field(const std::string& header, const std::string& key, const std::string& where) {
  auto k = header.find("'" + key + "'");
  if (k == std::string::npos) fail("{}: npy header has no '{}'", where, key);
  auto colon = header.find(':', k);
  if (colon == std::string::npos) fail("{}: npy header: no value for '{}'", where, key);
  size_t i = colon + 1, depth = 0;
  std::string v;
  for (; i < header.size(); ++i) {
    char c = header[i];
    if (c == '(') ++depth;
    if (c == ')') --depth;
    if ((c == ',' || c == '}') && depth == 0) break;
    v += c;
  }
  auto a = v.find_first_not_of(" '\""), b = v.find_last_not_of(" '\"");
  return a == std::string::npos ? "" : v.substr(a, b - a + 1);
}

}  // namespace

std::vector<Point3f> parse_pts_points(std::string_view bytes, const std::string& where) {
  // A first line holding a single integer is the point count (Open3D and scanners write it).
  auto nl = bytes.find('\n');
  std::string first(bytes.substr(0, nl));
  std::istringstream fs(first);
  long long count = 0;
  std::string rest;
  if ((fs >> count) && !(fs >> rest)) {
    std::vector<Point3f> pts = parse_xyz_points(nl == std::string_view::npos ? "" : bytes.substr(nl + 1), where);
    if (count < 0 || size_t(count) != pts.size())
      fail("{}: the count line says {} points, the file holds {}", where, count, pts.size());
    return pts;
  }
  return parse_xyz_points(bytes, where);
}

std::vector<Point3f> parse_npy_points(std::string_view bytes, const std::string& where) {
  ByteReader r(bytes, where);
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0) fail("{}: not a .npy file (bad magic)", where);
  r.seek(6, "npy header");
  const uint8_t major = r.u8("npy version");
  r.u8("npy version");
  const size_t header_len = major == 1 ? r.u16("npy header length") : r.u32("npy header length");
  if (major < 1 || major > 3) fail("{}: npy version {} is not supported", where, major);
  if (header_len > r.remaining()) fail("{}: npy header of {} bytes runs past the end of the file", where, header_len);
  const std::string header(bytes.substr(bytes.size() - r.remaining(), header_len));
  r.seek(bytes.size() - r.remaining() + header_len, "npy data");
  const std::string descr = npy_field(header, "descr", where);
  if (npy_field(header, "fortran_order", where) != "False") fail("{}: npy array in Fortran order is not supported", where);
  size_t item = 0;
  if (descr == "<f4" || descr == "|f4") item = 4;
  else if (descr == "<f8" || descr == "|f8") item = 8;
  else fail("{}: npy dtype {} is not supported (float32 or float64, little endian)", where, descr);
  const std::string shape = npy_field(header, "shape", where);
  long long n = -1, cols = -1;
  if (std::sscanf(shape.c_str(), "(%lld, %lld)", &n, &cols) != 2 || n < 0)
    fail("{}: npy shape {} is not N x 3 or N x 6", where, shape);
  if (cols != 3 && cols != 6) fail("{}: npy shape {} is not N x 3 or N x 6", where, shape);
  if (size_t(n) > r.remaining() / (size_t(cols) * item))  // the product could wrap: not printed
    fail("{}: npy shape {} needs more data than the file has ({} bytes of {}-byte values)", where, shape, r.remaining(),
         item);
  std::vector<Point3f> pts;
  pts.reserve(size_t(n));
  for (long long i = 0; i < n; ++i) {
    Point3f p{};
    for (long long c = 0; c < cols; ++c) {
      const float v = item == 4 ? r.f32("npy data") : float(r.f64("npy data"));
      if (c < 3) p[size_t(c)] = v;
    }
    if (!finite3(p)) fail("{}: point {} is not finite", where, i);
    pts.push_back(p);
  }
  return pts;
}

std::vector<Point3f> parse_pcd_points(std::string_view bytes, const std::string& where) {
  std::vector<std::string> fields, types;
  std::vector<int> sizes, counts;
  long long points = -1;
  std::string data;
  size_t pos = 0, data_offset = 0;
  while (pos < bytes.size() && data.empty()) {
    size_t nl = bytes.find('\n', pos);
    if (nl == std::string_view::npos) fail("{}: PCD header ends without a DATA line", where);
    std::istringstream ls{std::string(bytes.substr(pos, nl - pos))};
    pos = nl + 1;
    std::string key;
    if (!(ls >> key) || key[0] == '#') continue;
    auto words = [&] {
      std::vector<std::string> w;
      for (std::string s; ls >> s;) w.push_back(s);
      return w;
    };
    if (key == "FIELDS") fields = words();
    else if (key == "TYPE") types = words();
    else if (key == "SIZE" || key == "COUNT") {
      std::vector<int>& dst = key == "SIZE" ? sizes : counts;
      for (auto& s : words()) {  // strtol and a clamp: atoi's overflow is undefined
        const long v = std::strtol(s.c_str(), nullptr, 10);
        dst.push_back(int(std::clamp<long>(v, -1, 1 << 30)));
      }
    } else if (key == "POINTS") ls >> points;
    else if (key == "DATA") {
      ls >> data;
      data_offset = pos;
    }
  }
  if (data.empty()) fail("{}: PCD header has no DATA line", where);
  if (fields.empty() || sizes.size() != fields.size() || types.size() != fields.size())
    fail("{}: PCD header: FIELDS, SIZE and TYPE must name the same number of fields", where);
  if (counts.empty()) counts.assign(fields.size(), 1);
  if (counts.size() != fields.size()) fail("{}: PCD header: COUNT must name every field", where);
  if (points < 0) fail("{}: PCD header has no POINTS line", where);
  int idx[3] = {-1, -1, -1};
  size_t stride = 0, columns = 0;
  std::vector<size_t> offset, column;
  for (size_t i = 0; i < fields.size(); ++i) {
    if (sizes[i] <= 0 || sizes[i] > 8 || counts[i] <= 0 || counts[i] > 1 << 20)
      fail("{}: PCD field {}: bad SIZE {} or COUNT {}", where, fields[i], sizes[i], counts[i]);
    for (int k = 0; k < 3; ++k)
      if (fields[i] == std::string(1, char('x' + k))) idx[k] = int(i);
    offset.push_back(stride), column.push_back(columns);
    stride += size_t(sizes[i]) * size_t(counts[i]);
    columns += size_t(counts[i]);
  }
  for (int k = 0; k < 3; ++k) {
    if (idx[k] < 0) fail("{}: PCD fields lack {}", where, char('x' + k));
    const size_t i = size_t(idx[k]);
    if (types[i] != "F" || (sizes[i] != 4 && sizes[i] != 8)) fail("{}: PCD field {} must be F 4 or F 8", where, fields[i]);
  }
  std::vector<Point3f> pts;
  if (data == "binary") {
    if (size_t(points) > (bytes.size() - data_offset) / stride)
      fail("{}: PCD says {} points of {} bytes, the data holds {} bytes", where, points, stride, bytes.size() - data_offset);
    ByteReader r(bytes, where);
    pts.reserve(size_t(points));
    for (long long p = 0; p < points; ++p) {
      Point3f q;
      for (int k = 0; k < 3; ++k) {
        const size_t i = size_t(idx[k]);
        r.seek(data_offset + size_t(p) * stride + offset[i], "PCD data");
        q[size_t(k)] = sizes[i] == 4 ? r.f32("PCD data") : float(r.f64("PCD data"));
      }
      if (finite3(q)) pts.push_back(q);
    }
  } else if (data == "ascii") {
    // Each value takes two bytes at least (a digit and a separator): more columns than the
    // data could hold is a lying header, refused before vals is allocated (200 fields of
    // COUNT 2^20 would be 1.6 GB from a 2 KB file).
    if (points > 0 && columns > (bytes.size() - data_offset) / 2 + 1)
      fail("{}: PCD header claims {} values per point, the data holds {} bytes", where, columns, bytes.size() - data_offset);
    std::istringstream in{std::string(bytes.substr(data_offset))};
    std::vector<double> vals(columns);
    for (long long p = 0; p < points; ++p) {
      for (auto& v : vals) {
        std::string tok;
        if (!(in >> tok)) fail("{}: PCD point {}: expected {} values", where, p, columns);
        v = std::strtod(tok.c_str(), nullptr);  // "nan" parses as NaN
      }
      Point3f q{float(vals[column[size_t(idx[0])]]), float(vals[column[size_t(idx[1])]]), float(vals[column[size_t(idx[2])]])};
      if (finite3(q)) pts.push_back(q);
    }
  } else {
    fail("{}: PCD DATA {} is not supported (ascii or binary)", where, data);
  }
  return pts;
}

}  // namespace treemesh
