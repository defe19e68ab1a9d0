// DEP-5 copyright parsing and file matching.
#include "treemesh/data/debian_copyright.hpp"

#include <sstream>

namespace treemesh {

bool dep5_glob_match(const std::string& p, const std::string& s) {
  // Iterative wildcard match with one backtrack point (classic two-pointer method).
  size_t i = 0, j = 0, star = std::string::npos, mark = 0;
  while (j < s.size()) {
    if (i < p.size() && (p[i] == '?' || p[i] == s[j])) {
      ++i;
      ++j;
    } else if (i < p.size() && p[i] == '*') {
      star = i++;
      mark = j;
    } else if (star != std::string::npos) {
      i = star + 1;
      j = ++mark;
    } else {
      return false;
    }
  }
  while (i < p.size() && p[i] == '*') ++i;
  return i == p.size();
}

DebianCopyright DebianCopyright::parse(const std::string& text) {
  DebianCopyright out;
  std::istringstream in(text);
  std::string line, field;
  CopyrightStanza cur;
  bool has_files = false;
  auto flush = [&] {
    if (has_files && !cur.files.empty()) out.stanzas_.push_back(cur);
    cur = {};
    has_files = false;
    field.clear();
  };
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) {
      flush();
      continue;
    }
    std::string value;
    if (line[0] == ' ' || line[0] == '\t') {  // continuation of the current field
      value = line.substr(line.find_first_not_of(" \t"));
    } else {
      auto colon = line.find(':');
      if (colon == std::string::npos) continue;
      field = line.substr(0, colon);
      value = line.substr(colon + 1);
      auto b = value.find_first_not_of(" \t");
      value = b == std::string::npos ? "" : value.substr(b);
      if (field == "License") {
        cur.license = value;
        continue;
      }
    }
    if (field == "Files") {
      has_files = true;
      std::istringstream words(value);
      std::string w;
      while (words >> w) cur.files.push_back(w);
    } else if (field == "Copyright" && !value.empty()) {
      cur.copyright += (cur.copyright.empty() ? "" : "\n") + value;
    }
  }
  flush();
  return out;
}

const CopyrightStanza* DebianCopyright::find(const std::string& path) const {
  const CopyrightStanza* hit = nullptr;
  for (const auto& st : stanzas_) {
    bool match = false;
    for (const auto& pat : st.files) {
      if (pat == "*") {
        match = true;
        break;
      }
      for (size_t start = 0; start != std::string::npos && !match;) {
        match = dep5_glob_match(pat, path.substr(start));
        start = path.find('/', start);
        if (start != std::string::npos) ++start;
      }
      if (match) break;
    }
    if (match) hit = &st;
  }
  return hit;
}

std::string DebianCopyright::main_license() const {
  for (const auto& st : stanzas_)
    for (const auto& p : st.files)
      if (p == "*") return st.license;
  return "";
}

}  // namespace treemesh
