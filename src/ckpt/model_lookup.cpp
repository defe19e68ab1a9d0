// The model lookup (see model_lookup.hpp).
#include "treemesh/ckpt/model_lookup.hpp"

#include <filesystem>
#include <vector>

#include <fmt/format.h>

#include "treemesh/ckpt/model_store.hpp"
#include "treemesh/error.hpp"
#include "treemesh/util/install_paths.hpp"

namespace fs = std::filesystem;

namespace treemesh {

ModelChoice resolve_model(const std::string& given) {
  if (is_store_spec(given)) {  // 7bit, 9bit, an address, hf:...: the model store, fetched once
    const ModelStoreSettings s = ModelStoreSettings::from_env();
    const StoreResult r = ensure_model(given, s);
    const char* where = env_value("TREEMESH_MODEL_DIR") ? "$TREEMESH_MODEL_DIR" : "the model folder";
    return {r.path, r.fetched ? fmt::format("fetched into {}", where) : std::string(where)};
  }
  if (!given.empty()) return {given, "--model"};
  if (const char* env = env_value("TREEMESH_MODEL")) return {env, "$TREEMESH_MODEL"};
  std::vector<std::string> tried;
  if (std::string share = installed_data_dir(); !share.empty()) {
    fs::path p = fs::path(share) / "models" / "default" / "model.tmw";
    if (is_regular_file(p.string())) return {p.string(), "installed default"};
    tried.push_back(p.string());
  }
  if (std::string src = source_tree_dir(); !src.empty()) {
    fs::path p = fs::path(src) / "models" / "default" / "model.tmw";
    if (is_regular_file(p.string())) return {p.string(), "source tree default"};
    tried.push_back(p.string());
  }
  std::string where;
  for (auto& t : tried) where += (where.empty() ? "" : ", ") + t;
  fail(
      "no model given and no default model found (looked in: --model, $TREEMESH_MODEL{}{}); "
      "pass --model FILE or install treemesh (cmake --install)",
      where.empty() ? "" : ", ", where);
}

}  // namespace treemesh
