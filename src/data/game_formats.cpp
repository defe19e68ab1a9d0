// Dispatch by extension for the game mesh readers, and the checks shared by all three.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "treemesh/data/game_formats.hpp"
#include "treemesh/error.hpp"

namespace treemesh {
namespace {
// Reads a whole file (no dependency on mesh/io so the readers stand alone). [O(size)]
std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail("{}: cannot open: {}", path, std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) fail("{}: cannot read", path);
  return ss.str();
}
}  // namespace

std::string game_format_of(const std::string& path) {
  auto dot = path.find_last_of('.');
  if (dot == std::string::npos || path.find('/', dot) != std::string::npos) return "";
  std::string ext = path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return (ext == "pmd" || ext == "spm" || ext == "g3d") ? ext : "";
}

// [O(file size)]
bool read_game_mesh(const std::string& path, Mesh& out) {
  const std::string fmt = game_format_of(path);
  if (fmt.empty()) return false;
  const std::string bytes = slurp(path);
  Mesh m = fmt == "pmd" ? parse_pmd(bytes, path) : fmt == "spm" ? parse_spm(bytes, path)
                                                                 : parse_g3d(bytes, path);
  if (m.F.empty()) fail("{}: no triangles", path);
  for (size_t i = 0; i < m.V.size(); ++i)
    for (double c : m.V[i])
      if (!std::isfinite(c)) fail("{}: vertex {} is not finite", path, i);
  out = std::move(m);
  return true;
}

}  // namespace treemesh
