// Checkpoint -> .tmw export.
#include "treemesh/train/export_weights.hpp"

#include <nlohmann/json.hpp>

#include "treemesh/error.hpp"
#include "treemesh/ckpt/dtype.hpp"
#include "treemesh/ckpt/weights_file.hpp"

namespace treemesh {

void export_weights(TreeMeshGPTImpl& model, const std::string& path, const std::string& dtype,
                    const std::string& extra_json) {
  if (dtype != "fp32" && dtype != "bf16") fail("export: dtype must be fp32 or bf16, not '{}'", dtype);
  const auto target = dtype == "bf16" ? torch::kBFloat16 : torch::kFloat;
  nlohmann::json config = nlohmann::json::parse(extra_json);
  config["format"] = "treemesh-weights";
  config["model_config"] = nlohmann::json::parse(config_to_json(model.config()));
  config["dtype"] = dtype == "bf16" ? "bfloat16" : "float32";
  auto state = model_state(model);
  std::vector<WeightsTensor> table;
  std::vector<torch::Tensor> data;
  for (auto& [name, t] : state) {
    torch::Tensor c = t.detach().to(torch::kCPU);
    if (c.is_floating_point()) c = c.to(target);
    c = c.contiguous();
    WeightsTensor w;
    w.name = name;
    w.shape = c.sizes().vec();
    switch (c.scalar_type()) {
      case torch::kFloat: w.dtype = DType::Float32; break;
      case torch::kBFloat16: w.dtype = DType::BFloat16; break;
      case torch::kLong: w.dtype = DType::Int64; break;
      default: fail("export: tensor {} has an unsupported dtype", name);
    }
    table.push_back(std::move(w));
    data.push_back(c);
  }
  WeightsWriter out(path, config, table);
  for (auto& t : data) out.write_next(t.data_ptr(), size_t(t.numel()) * t.element_size());
  out.finish();
}

TreeMeshGPT load_checkpoint_model(const std::string& dir, const ModelConfig& config) {
  TreeMeshGPT model(config);
  try {
    torch::serialize::InputArchive a;
    a.load_from(dir + "/model.pt");
    model->load(a);
  } catch (const c10::Error& e) {
    fail("{}: cannot load checkpoint: {}", dir, e.what_without_backtrace());
  }
  return model;
}

}  // namespace treemesh
