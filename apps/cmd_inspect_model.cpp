// treemesh inspect-model FILE [--json] [--strict]: what a weights file (.pt, .tmw,
// safetensors) holds - format, sizes (stored or inferred), parameter count, dtypes,
// per-module sizes and whether it matches the reference state-dict layout. Reads only the
// metadata, never the tensor data (but the PointEmbed basis, 72 values, to check it).
// The parameter count is the trainable one: every tensor but the PointEmbed basis, a fixed
// buffer of 3 x 24 values (kPointEmbedBasisKey) that training never changes; "elements"
// counts that buffer too.
#include <cstdio>
#include <map>

#include "command.hpp"
#include "treemesh/util/printable.hpp"
#include "treemesh/error.hpp"
#include "treemesh/ckpt/safetensors_file.hpp"
#include "treemesh/ckpt/state_dict_layout.hpp"
#include "treemesh/ckpt/torch_checkpoint.hpp"
#include "treemesh/ckpt/weights_file.hpp"
#include "treemesh/ckpt/weights_source.hpp"

namespace {

struct Options {
  std::string input;
  bool json = false, strict = false;
};

int run(const Options& o) {
  using namespace treemesh;
  WeightsSource src = WeightsSource::open(o.input);
  nlohmann::json j;
  j["file"] = o.input;
  j["format"] = src.format_name();
  std::map<std::string, int64_t> dtypes;
  std::map<std::string, std::pair<int64_t, int64_t>> groups;  // module -> (tensors, elements)
  int64_t params = 0, elements = 0;
  uint64_t bytes = 0;
  int64_t int8_tensors = 0;
  for (const auto& t : src.tensors()) {
    const int64_t n = t.numel();
    dtypes[dtype_name(t.dtype)] += n;
    if (const SourceTensor* sc = src.int8_scale(t)) {  // its scales: stored, not parameters
      ++int8_tensors;
      bytes += sc->bytes();
    }
    auto& g = groups[t.name.substr(0, t.name.find('.'))];
    g.first += 1;
    g.second += n;
    elements += n;
    bytes += t.bytes();
    if (t.name != kPointEmbedBasisKey) params += n;
  }
  j["tensors"] = src.tensors().size();
  j["parameters"] = params;  // trainable: without the fixed PointEmbed basis
  j["elements"] = elements;  // every stored value, the basis included
  j["tensor_bytes"] = bytes;
  j["dtypes"] = dtypes;
  j["int8_weight_tensors"] = int8_tensors;  // each with a float32 NAME_scale, one per output row
  for (const auto& [name, g] : groups) j["groups"][name] = {{"tensors", g.first}, {"elements", g.second}};
  if (const TorchCheckpoint* pt = src.torch_checkpoint()) j["top_level"] = pt->top_level_summary();
  if (const WeightsFile* w = src.weights_file()) {
    j["version"] = w->version();
    j["config"] = w->config();
  }
  if (const SafetensorsFile* st = src.safetensors_file()) {
    j["header_bytes"] = st->header_bytes();
    j["metadata_keys"] = nlohmann::json::array();
    for (const auto& [k, v] : st->metadata()) j["metadata_keys"].push_back(k);
    if (!src.config().empty()) j["config"] = src.config();
  }
  const ReferenceLayoutCheck check = check_reference_layout(src);
  if (check.has_config) {
    j["model_config"] = nlohmann::json::parse(config_to_json(check.config));
    j["model"] = describe(check.config);
    j["config_source"] = check.config_stored ? "stored" : "inferred from shapes";
  }
  if (check.ok) {
    const SourceTensor* b = src.find(kPointEmbedBasisKey);
    j["basis"] = b->dtype == DType::Float32 ? "float32, exact"
                                            : fmt::format("{}, within rounding of the fixed values (loaders use the exact float32 ones)",
                                                          dtype_name(b->dtype));
  }
  const bool valid = check.ok;
  j["valid"] = valid;
  j["verdict"] = check.verdict;
  if (o.json) {
    std::printf("%s\n", j.dump(1).c_str());
  } else {
    std::printf("file        %s\nformat      %s%s\n", printable(o.input).c_str(), src.format_name(),
                src.weights_file() ? fmt::format(" (version {})", src.weights_file()->version()).c_str() : "");
    if (j.contains("top_level")) {
      std::printf("top level  ");
      for (const auto& s : j["top_level"]) std::printf(" [%s]", printable(s.get<std::string>(), 200).c_str());
      std::printf("\n");
    }
    if (j.contains("model"))
      std::printf("config      %s (%s)\n", j["model"].get<std::string>().c_str(),
                  j["config_source"].get<std::string>().c_str());
    std::printf("tensors     %zu, %.1f MB\n", src.tensors().size(), bytes / 1e6);
    std::printf("parameters  %lld (%.2f M) trainable; %lld with the fixed PointEmbed basis (%lld values)\n",
                static_cast<long long>(params), params / 1e6, static_cast<long long>(elements),
                static_cast<long long>(elements - params));
    std::printf("dtypes     ");
    for (const auto& [name, n] : dtypes) std::printf(" %s: %lld", name.c_str(), static_cast<long long>(n));
    if (int8_tensors > 0)
      std::printf("\nint8        %lld weight tensors, each with one float32 scale per output row (NAME_scale)",
                  static_cast<long long>(int8_tensors));
    std::printf("\ngroups\n");
    for (const auto& [name, g] : groups)
      std::printf("  %-12s %4lld tensors %12lld elements\n", printable(name, 200).c_str(), static_cast<long long>(g.first),
                  static_cast<long long>(g.second));
    if (j.contains("basis")) std::printf("basis       %s\n", printable(j["basis"].get<std::string>()).c_str());
    std::printf("layout      %s%s\n", valid ? "" : "MISMATCH: ", printable(j["verdict"].get<std::string>()).c_str());
  }
  return (o.strict && !valid) ? 1 : 0;
}

const bool registered = treemesh::cli::add_command(
    "inspect-model", "Show what a weights file (.pt, .tmw or .safetensors) holds and check it against the reference layout",
    [](CLI::App& sub) {
      auto o = std::make_shared<Options>();
      sub.add_option("file", o->input, "Checkpoint (.pt), treemesh weights (.tmw) or safetensors")->required()->check(CLI::ExistingFile);
      sub.add_flag("--json", o->json, "Print JSON instead of text");
      sub.add_flag("--strict", o->strict, "Exit with status 1 if the layout does not match");
      return [o] { return run(*o); };
    });

}  // namespace
