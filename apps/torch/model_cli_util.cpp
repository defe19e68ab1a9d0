// Shared model CLI helpers.
#include "model_cli_util.hpp"

#include "treemesh/model/treemeshgpt.hpp"

#include <cstdio>
#include <string>


#include "treemesh/error.hpp"
#include "treemesh/model/device.hpp"
#include "treemesh/util/install_paths.hpp"

namespace treemesh::cli {

CLI::Option* add_threads_option(CLI::App& sub, int& threads) {
  return sub.add_option("--threads", threads, "LibTorch threads (0: $TREEMESH_THREADS, else every core)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

void add_model_options(CLI::App& sub, ModelArgs& a, const std::string& default_dtype) {
  a.dtype = default_dtype;
  sub.add_option("--model,-m", a.model,
                 "weights: a .pt (reference) or .tmw file, 7bit / 9bit (the published checkpoints in "
                 "$TREEMESH_MODEL_DIR), or random:PRESET[:SEED]; default: $TREEMESH_MODEL, else the bundled model");
  sub.add_option("--device", a.device, "cpu or cuda[:N]")->capture_default_str();
  sub.add_option("--dtype", a.dtype,
                 "weights dtype for inference: bf16, fp32, or int8 (bf16 with int8 decode weights, one scale per "
                 "row: half the bytes a decode step reads; CPU with AVX512-BF16). An int8 weights file "
                 "(convert-weights --dtype int8) decodes as int8 in bf16 too; fp32 runs its dequantized weights")
      ->check(CLI::IsMember({"bf16", "fp32", "int8"}))
      ->capture_default_str();
  add_threads_option(sub, a.threads);
}

LoadedModel load_cli_model(const ModelArgs& a, bool quiet, std::string* chosen) {
  init_torch_threads(a.threads);
  LoadOptions o;
  o.device = parse_device(a.device);
  o.dtype = a.dtype == "fp32" ? torch::kFloat : torch::kBFloat16;
  ModelChoice choice = resolve_model(a.model);
  if (!quiet) std::fprintf(stderr, "model: %s (%s)\n", choice.path.c_str(), choice.source.c_str());
  if (chosen) *chosen = choice.path;
  LoadedModel loaded = load_model_spec(choice.path, o);
  if (a.dtype == "int8") quantize_for_decoding(*loaded.model);
  if (!quiet && loaded.int8_tensors > 0)
    std::fprintf(stderr, "model: %lld int8 weight tensors from the file decode as int8 (per-row scales)\n",
                 (long long)loaded.int8_tensors);
  return loaded;
}

std::string decode_dtype(const ModelArgs& a, const LoadedModel& m) {
  return a.dtype == "bf16" && m.int8_tensors > 0 ? "int8" : a.dtype;
}

}  // namespace treemesh::cli
