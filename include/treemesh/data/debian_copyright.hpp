#pragma once
// Machine-readable Debian copyright files (DEP-5): which licence and copyright holders cover
// a file of a package. Used to give every dataset mesh its licence and to write ATTRIBUTION.
#include <string>
#include <vector>

namespace treemesh {

struct CopyrightStanza {
  std::vector<std::string> files;  // glob patterns ("*", "data/karts/wilber/*.spm")
  std::string copyright;           // holders, one per line
  std::string license;             // short name ("CC-BY-SA-3.0")
};

class DebianCopyright {
 public:
  // Parses the text; paragraphs without "Files:" (header, standalone licences) are skipped.
  // Never throws: a file that is not DEP-5 gives no stanzas. [O(size)]
  static DebianCopyright parse(const std::string& text);

  // The last stanza whose pattern matches `path` or one of its suffixes that starts after a
  // '/' (installed paths carry a prefix the upstream paths lack), or nullptr. "*" matches
  // any characters including '/', "?" one character, as DEP-5 says. [O(stanzas * |path|^2)]
  const CopyrightStanza* find(const std::string& path) const;

  // The licence of "Files: *", or "" when there is none.
  std::string main_license() const;
  const std::vector<CopyrightStanza>& stanzas() const { return stanzas_; }

 private:
  std::vector<CopyrightStanza> stanzas_;
};

// DEP-5 glob match ('*' spans '/'). [O(|pattern| * |s|)]
bool dep5_glob_match(const std::string& pattern, const std::string& s);

}  // namespace treemesh
