// Face regions of a mesh.
#include "treemesh/mesh/region.hpp"

#include <charconv>

#include "treemesh/error.hpp"

namespace treemesh {

std::vector<uint8_t> faces_in_box(const Mesh& m, const Vec3& lo, const Vec3& hi) {
  std::vector<uint8_t> in(m.F.size(), 0);
  for (size_t f = 0; f < m.F.size(); ++f) {
    bool inside = true;
    for (int k = 0; k < 3; ++k) {
      const double c = (m.V[m.F[f][0]][k] + m.V[m.F[f][1]][k] + m.V[m.F[f][2]][k]) / 3.0;
      inside &= c >= lo[k] && c <= hi[k];
    }
    in[f] = inside;
  }
  return in;
}

std::vector<uint8_t> faces_from_list(const std::string& list, int64_t num_faces) {
  std::vector<uint8_t> in(size_t(std::max<int64_t>(num_faces, 0)), 0);
  size_t pos = 0;
  auto number = [&](const std::string& item, const char* b, const char* e) {
    int64_t v = -1;
    auto [end, ec] = std::from_chars(b, e, v);
    if (ec != std::errc() || end != e || v < 0) fail("region: '{}' is not a face index or a range A-B", item);
    if (v >= num_faces) fail("region: face {} is out of range (the mesh has {} faces)", v, num_faces);
    return v;
  };
  if (list.empty()) fail("region: the face list is empty");
  for (;;) {
    size_t comma = list.find(',', pos);
    if (comma == std::string::npos) comma = list.size();
    const std::string item = list.substr(pos, comma - pos);
    if (item.empty()) fail("region: an empty item in the face list '{}'", list);
    const size_t dash = item.find('-');
    const char* s = item.data();
    if (dash == std::string::npos) {
      in[size_t(number(item, s, s + item.size()))] = 1;
    } else {
      const int64_t a = number(item, s, s + dash), b = number(item, s + dash + 1, s + item.size());
      if (b < a) fail("region: the range '{}' runs backwards", item);
      for (int64_t f = a; f <= b; ++f) in[size_t(f)] = 1;
    }
    if (comma == list.size()) break;
    pos = comma + 1;
  }
  return in;
}

Mesh select_faces(const Mesh& m, const std::vector<uint8_t>& flags, bool keep_flagged,
                  std::vector<int32_t>* vertex_of_original) {
  if (flags.size() != m.F.size()) fail("select_faces: {} flags for {} faces", flags.size(), m.F.size());
  std::vector<int32_t> used(m.V.size(), -1);
  for (size_t f = 0; f < m.F.size(); ++f)
    if (bool(flags[f]) == keep_flagged)
      for (int32_t c : m.F[f]) used[size_t(c)] = 0;
  Mesh out;
  for (size_t v = 0; v < m.V.size(); ++v)
    if (used[v] == 0) used[v] = int32_t(out.V.size()), out.V.push_back(m.V[v]);
  for (size_t f = 0; f < m.F.size(); ++f)
    if (bool(flags[f]) == keep_flagged) out.F.push_back({used[m.F[f][0]], used[m.F[f][1]], used[m.F[f][2]]});
  if (vertex_of_original) *vertex_of_original = std::move(used);
  return out;
}

}  // namespace treemesh
