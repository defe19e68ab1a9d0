// Run-time file locations (see install_paths.hpp).
#include "treemesh/util/install_paths.hpp"

#include <cstdlib>
#include <filesystem>
#include <system_error>
#include <vector>

#include "treemesh/error.hpp"

#if __has_include("treemesh_build_paths.h")
#include "treemesh_build_paths.h"  // TREEMESH_SOURCE_DIR
#endif
#ifndef TREEMESH_SOURCE_DIR
#define TREEMESH_SOURCE_DIR ""
#endif

namespace fs = std::filesystem;

namespace treemesh {
const char* env_value(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : nullptr;
}

bool is_regular_file(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

std::string executable_path() {
  std::error_code ec;
  fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.string();
}

std::string installed_data_dir() {
  std::string exe = executable_path();
  if (exe.empty()) return "";
  fs::path share = fs::path(exe).parent_path().parent_path() / "share" / "treemesh";
  std::error_code ec;
  return fs::is_directory(share, ec) ? share.string() : std::string();
}

std::string source_tree_dir() {
  std::string dir = TREEMESH_SOURCE_DIR;
  std::error_code ec;
  if (dir.empty() || !fs::is_regular_file(fs::path(dir) / "CMakeLists.txt", ec)) return "";
  return dir;
}

std::string viewer_bundle_path() {
  if (const char* env = env_value("TREEMESH_VIEWER_JS")) return env;
  std::vector<fs::path> candidates;
  if (std::string share = installed_data_dir(); !share.empty())
    candidates.push_back(fs::path(share) / "web" / "treemesh-viewer.js");
  if (std::string src = source_tree_dir(); !src.empty())
    candidates.push_back(fs::path(src) / "web" / "dist" / "treemesh-viewer.js");
  for (auto& c : candidates)
    if (is_regular_file(c.string())) return c.string();
  return candidates.empty() ? std::string("web/dist/treemesh-viewer.js") : candidates.back().string();
}

}  // namespace treemesh
