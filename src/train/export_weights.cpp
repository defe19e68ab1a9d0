// Checkpoint -> .tmw export.
#include "treemesh/train/export_weights.hpp"

#include <nlohmann/json.hpp>

#include "treemesh/error.hpp"
#include "treemesh/util/dtype.hpp"
#include "treemesh/nn/model_weights.hpp"

namespace treemesh {

void export_weights(TreeMeshGPTImpl& model, const std::string& path, const std::string& dtype,
                    const std::string& extra_json) {
  if (dtype != "fp32" && dtype != "bf16") fail("export: dtype must be fp32 or bf16, not '{}'", dtype);
  save_model(model, path, nlohmann::json::parse(extra_json), dtype_from_name(dtype));
}

TreeMeshGPT load_checkpoint_model(const std::string& dir, const ModelConfig& config) {
  TreeMeshGPT model(config);
  try {
    torch::serialize::InputArchive a;
    a.load_from(dir + "/model.pt", torch::Device(torch::kCPU));  // a GPU run's tensors come to the CPU
    model->load(a);
  } catch (const c10::Error& e) {
    fail("{}: cannot load checkpoint: {}", dir, e.what_without_backtrace());
  }
  return model;
}

}  // namespace treemesh
