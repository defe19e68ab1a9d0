#pragma once
// Exporting a trained model as a treemesh weights file (.tmw), the format `treemesh
// generate --model` loads: the reference state-dict keys, fp32 or bf16.
#include <string>

#include "treemesh/model/treemeshgpt.hpp"

namespace treemesh {

// Writes `model`'s state (model_state order) to `path` atomically; `extra` (a JSON object)
// is merged into the file's config, which also holds "model_config" (config_to_json).
// dtype: "fp32" or "bf16" (floating tensors only). Throws Error. [O(parameters)]
void export_weights(TreeMeshGPTImpl& model, const std::string& path, const std::string& dtype,
                    const std::string& extra_json = "{}");

// Loads a training checkpoint folder (checkpoints/step-N) into a new model of `config`.
// Throws Error "DIR: cannot load checkpoint: ...". [O(parameters)]
TreeMeshGPT load_checkpoint_model(const std::string& dir, const ModelConfig& config);

}  // namespace treemesh
