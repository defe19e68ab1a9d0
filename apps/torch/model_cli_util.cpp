// Shared model CLI helpers.
#include "model_cli_util.hpp"

#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include <torch/cuda.h>

#include "treemesh/error.hpp"

namespace treemesh::cli {

torch::Device parse_device(const std::string& s) {
  torch::Device d(torch::kCPU);
  try {
    d = torch::Device(s);
  } catch (const std::exception&) {
    fail("--device {}: expected cpu or cuda[:N]", s);
  }
  if (d.is_cuda() && !torch::cuda::is_available()) fail("--device {}: this LibTorch build has no usable CUDA device", s);
  if (!d.is_cpu() && !d.is_cuda()) fail("--device {}: only cpu and cuda are supported", s);
  return d;
}

LoadedModel load_cli_model(const ModelArgs& a) {
  init_torch_threads();
  LoadOptions o;
  o.device = parse_device(a.device);
  o.dtype = a.dtype == "bf16" ? torch::kBFloat16 : torch::kFloat;
  return load_model_spec(a.model, o);
}

void ensure_passive_openmp() {
  if (std::getenv("OMP_WAIT_POLICY")) return;
  std::ifstream f("/proc/self/cmdline", std::ios::binary);
  std::string all((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::vector<std::string> args;
  for (size_t i = 0; i < all.size();) {
    size_t j = all.find('\0', i);
    if (j == std::string::npos) j = all.size();
    args.push_back(all.substr(i, j - i));
    i = j + 1;
  }
  if (args.empty()) return;
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  ::setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
  ::execv("/proc/self/exe", argv.data());  // returns only on failure: go on as we are
}

}  // namespace treemesh::cli
