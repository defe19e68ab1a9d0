// Shared model CLI helpers.
#include "model_cli_util.hpp"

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

}  // namespace treemesh::cli
