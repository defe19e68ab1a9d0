// treemesh model fetch 7bit|9bit|URL|hf:ORG/REPO/FILE [--force]: the weights into the model
// folder (ckpt/model_store.hpp), validated and recorded; prints the file's path on stdout,
// what it does on stderr.
// treemesh model list [--json] [--no-hash]: the folder's files, their size, the SHA-256 their
// manifest records and whether they validate (layout, and the hash unless --no-hash).
#include <cstdio>
#include <memory>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "treemesh/ckpt/model_store.hpp"
#include "treemesh/util/printable.hpp"

namespace {

using namespace treemesh;

struct FetchArgs {
  std::string spec, dir;
  bool force = false;
};

// The environment's settings, with --dir over $TREEMESH_MODEL_DIR. [O(1)]
ModelStoreSettings settings(const std::string& dir) {
  ModelStoreSettings s = ModelStoreSettings::from_env();
  if (!dir.empty()) s.dir = dir;
  return s;
}

int run_fetch(const FetchArgs& a) {
  if (!is_store_spec(a.spec))
    cli::usage_fail("model fetch {}: not 7bit, 9bit, an http(s) address or hf:ORG/REPO/FILE", a.spec);
  const StoreResult r = fetch_model(a.spec, settings(a.dir), a.force);
  std::printf("%s\n", r.path.c_str());
  return 0;
}

// "1.63 GB" [O(1)]
std::string human(int64_t b) {
  if (b < 1000) return fmt::format("{} B", b);
  if (b < 1000000) return fmt::format("{:.1f} kB", b / 1e3);
  if (b < 1000000000) return fmt::format("{:.1f} MB", b / 1e6);
  return fmt::format("{:.2f} GB", b / 1e9);
}

int run_list(const std::string& dir, bool json, bool no_hash) {
  const ModelStoreSettings s = settings(dir);
  const auto models = list_models(s, !no_hash);
  if (json) {
    nlohmann::json j;
    j["dir"] = s.dir;
    j["models"] = nlohmann::json::array();
    for (const auto& m : models)
      j["models"].push_back({{"name", m.name}, {"path", m.path}, {"bytes", m.bytes}, {"partial", m.partial},
                             {"manifest", m.has_manifest}, {"sha256", m.sha256}, {"source", m.source},
                             {"url", m.url}, {"ok", m.ok}, {"status", m.status}});
    std::printf("%s\n", j.dump(1).c_str());
    return 0;
  }
  std::printf("model folder %s%s\n", printable(s.dir).c_str(), models.empty() ? " (empty)" : "");
  if (models.empty()) {
    std::printf("fetch the published weights with `treemesh model fetch 7bit` (or 9bit)\n");
    return 0;
  }
  std::printf("%-32s %10s  %-16s %-6s %s\n", "name", "size", "sha256", "valid", "status");
  for (const auto& m : models)
    std::printf("%-32s %10s  %-16s %-6s %s\n", printable(m.name).c_str(), human(m.bytes).c_str(),
                m.sha256.empty() ? "-" : m.sha256.substr(0, 16).c_str(), m.partial ? "-" : m.ok ? "yes" : "NO",
                printable(m.status).c_str());
  return 0;
}

const bool fetch_registered = cli::add_command(
    "model fetch",
    "download the published weights (7bit, 9bit), an https address or hf:ORG/REPO/FILE into the model folder, "
    "validated, with its SHA-256 recorded",
    [](CLI::App& sub) {
      auto a = std::make_shared<FetchArgs>();
      sub.add_option("spec", a->spec, "7bit, 9bit, https://.../FILE or hf:ORG/REPO/FILE")->required();
      sub.add_option("--dir", a->dir, "model folder (default: $TREEMESH_MODEL_DIR, else ~/.cache/treemesh/models)");
      sub.add_flag("--force", a->force, "download again, even when the file is there (drops a partial download)");
      return [a] { return run_fetch(*a); };
    });

const bool list_registered = cli::add_command(
    "model list", "the model folder's weights: size, recorded SHA-256, whether each validates", [](CLI::App& sub) {
      auto dir = std::make_shared<std::string>();
      auto json = std::make_shared<bool>(false), no_hash = std::make_shared<bool>(false);
      sub.add_option("--dir", *dir, "model folder (default: $TREEMESH_MODEL_DIR, else ~/.cache/treemesh/models)");
      sub.add_flag("--json", *json, "Print JSON instead of text");
      sub.add_flag("--no-hash", *no_hash, "check the layout only, not the SHA-256 (seconds per GB)");
      return [dir, json, no_hash] { return run_list(*dir, *json, *no_hash); };
    });

}  // namespace
