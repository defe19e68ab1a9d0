#pragma once
// Options shared by the model subcommands: --model, --device, --dtype.
#include <string>

#include <CLI/CLI.hpp>
#include <torch/types.h>

#include "treemesh/model/model_weights.hpp"

namespace treemesh::cli {

struct ModelArgs {
  std::string model;           // path or random:PRESET[:SEED]
  std::string device = "cpu";  // cpu, cuda, cuda:N
  std::string dtype = "bf16";  // bf16 or fp32
};

inline void add_model_options(CLI::App& sub, ModelArgs& a, const std::string& default_dtype) {
  a.dtype = default_dtype;
  sub.add_option("--model,-m", a.model, "weights: a .pt (reference) or .tmw file, or random:PRESET[:SEED]")->required();
  sub.add_option("--device", a.device, "cpu or cuda[:N]")->capture_default_str();
  sub.add_option("--dtype", a.dtype, "weights dtype for inference: bf16 or fp32")
      ->check(CLI::IsMember({"bf16", "fp32"}))
      ->capture_default_str();
}

// Parses the device, checking that CUDA exists when asked for. Throws Error.
torch::Device parse_device(const std::string& s);
LoadedModel load_cli_model(const ModelArgs& a);

// OpenMP threads that spin while waiting make LibTorch ~10x slower on a shared, busy CPU
// (measured: tiny preset 28 -> 474 tokens/s at load 8 on 2 cores). libgomp reads
// OMP_WAIT_POLICY when it is loaded, so the process re-executes itself once with
// OMP_WAIT_POLICY=PASSIVE unless the variable is already set. Call first in a heavy
// command's runner. [O(1)]
void ensure_passive_openmp();

}  // namespace treemesh::cli
