// Asset family rules (see family.hpp).
#include "treemesh/data/family.hpp"

#include <algorithm>
#include <cctype>
#include <vector>

namespace treemesh {
namespace {
bool all_digits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}
bool is_variant_token(const std::string& t) {
  static const char* words[] = {"low", "high", "hi", "lo", "lod", "left", "right", "l", "r",
                                "front", "rear", "back", "var", "alt", "new", "old", "small",
                                "big", "large", "damaged", "destroyed", "broken"};
  if (all_digits(t) || t.size() == 1) return true;
  for (const char* w : words) {
    std::string ws = w;
    if (t == ws) return true;
    if (t.rfind(ws, 0) == 0 && all_digits(t.substr(ws.size()))) return true;  // lod1, var3
  }
  return false;
}
std::vector<std::string> split_path(const std::string& p) {
  std::vector<std::string> out;
  size_t a = 0;
  while (a <= p.size()) {
    size_t b = p.find('/', a);
    if (b == std::string::npos) b = p.size();
    if (b > a) out.push_back(p.substr(a, b - a));
    a = b + 1;
  }
  return out;
}
std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}
}  // namespace

std::string family_stem(const std::string& filename) {
  std::string s = lower(filename.substr(0, filename.find('.')));
  for (;;) {
    auto cut = s.find_last_of("_- ");
    if (cut != std::string::npos && cut > 0 && is_variant_token(s.substr(cut + 1))) {
      s.resize(cut);
      continue;
    }
    size_t d = s.size();
    while (d > 1 && std::isdigit(static_cast<unsigned char>(s[d - 1]))) --d;
    if (d < s.size() && d > 0) {
      s.resize(d);
      continue;
    }
    break;
  }
  return s.empty() ? lower(filename) : s;
}

Family family_of(const std::string& package, const std::string& rel_path) {
  const auto parts = split_path(rel_path);
  Family f;
  if (parts.empty()) {
    f.key = package + ":";
    return f;
  }
  const std::string file = parts.back();
  for (size_t i = 0; i + 2 < parts.size(); ++i) {
    const std::string dir = lower(parts[i]);
    if (dir == "units" && package.find("megaglest") != std::string::npos) {
      // .../factions/F/units/U/models/x.g3d: poses of one unit
      f.key = package + ":" + (i >= 1 ? lower(parts[i - 1]) + "/" : "") + "units/" + lower(parts[i + 1]);
      f.one_per_family = true;
      std::string n = lower(file);
      f.preference = (n.find("stand") != std::string::npos || n.find("idle") != std::string::npos) ? 0 : 1;
      return f;
    }
    if (dir == "karts" && package.find("supertuxkart") != std::string::npos) {
      f.key = package + ":karts/" + lower(parts[i + 1]);
      return f;
    }
  }
  std::string parent = parts.size() >= 2 ? lower(parts[parts.size() - 2]) + "/" : "";
  f.key = package + ":" + parent + family_stem(file);
  return f;
}

}  // namespace treemesh
