// Run-time file locations (see install_paths.hpp).
#include "treemesh/util/install_paths.hpp"

#include <cstdlib>
#include <filesystem>
#include <system_error>
#include <vector>

#include "treemesh/ckpt/model_store.hpp"
#include "treemesh/error.hpp"

#if __has_include("treemesh_build_paths.h")
#include "treemesh_build_paths.h"  // TREEMESH_SOURCE_DIR
#endif
#ifndef TREEMESH_SOURCE_DIR
#define TREEMESH_SOURCE_DIR ""
#endif

namespace fs = std::filesystem;

namespace treemesh {
namespace {

bool is_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

const char* env_or_null(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : nullptr;
}

}  // namespace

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

ModelChoice resolve_model(const std::string& given) {
  if (is_store_spec(given)) {  // 7bit, 9bit, an address, hf:...: the model store, fetched once
    const ModelStoreSettings s = ModelStoreSettings::from_env();
    const StoreResult r = ensure_model(given, s);
    const char* where = env_or_null("TREEMESH_MODEL_DIR") ? "$TREEMESH_MODEL_DIR" : "the model folder";
    return {r.path, r.fetched ? fmt::format("fetched into {}", where) : std::string(where)};
  }
  if (!given.empty()) return {given, "--model"};
  if (const char* env = env_or_null("TREEMESH_MODEL")) return {env, "$TREEMESH_MODEL"};
  std::vector<std::string> tried;
  if (std::string share = installed_data_dir(); !share.empty()) {
    fs::path p = fs::path(share) / "models" / "default" / "model.tmw";
    if (is_file(p)) return {p.string(), "installed default"};
    tried.push_back(p.string());
  }
  if (std::string src = source_tree_dir(); !src.empty()) {
    fs::path p = fs::path(src) / "models" / "default" / "model.tmw";
    if (is_file(p)) return {p.string(), "source tree default"};
    tried.push_back(p.string());
  }
  std::string where;
  for (auto& t : tried) where += (where.empty() ? "" : ", ") + t;
  fail("no model given and no default model found (looked in: --model, $TREEMESH_MODEL{}{}); "
       "pass --model FILE or install treemesh (cmake --install)",
       where.empty() ? "" : ", ", where);
}

std::string viewer_bundle_path() {
  if (const char* env = env_or_null("TREEMESH_VIEWER_JS")) return env;
  std::vector<fs::path> candidates;
  if (std::string share = installed_data_dir(); !share.empty())
    candidates.push_back(fs::path(share) / "web" / "treemesh-viewer.js");
  if (std::string src = source_tree_dir(); !src.empty())
    candidates.push_back(fs::path(src) / "web" / "dist" / "treemesh-viewer.js");
  for (auto& c : candidates)
    if (is_file(c)) return c.string();
  return candidates.empty() ? std::string("web/dist/treemesh-viewer.js") : candidates.back().string();
}

}  // namespace treemesh
