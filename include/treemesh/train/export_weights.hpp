#pragma once
// Exporting a trained model as a treemesh weights file (.tmw), the format `treemesh
// generate --model` loads: the reference state-dict keys, fp32 or bf16.
#include <string>

#include "treemesh/nn/treemeshgpt.hpp"

namespace treemesh {

// save_model(model, path, extra, dtype): `extra` (a JSON object) is merged into the file's
// config; dtype "fp32" or "bf16" (the PointEmbed basis stays fp32). Throws Error.
// [O(parameters)]
void export_weights(TreeMeshGPTImpl& model, const std::string& path, const std::string& dtype,
                    const std::string& extra_json = "{}");

// Loads a training checkpoint folder (checkpoints/step-N) into a new model of `config`.
// Throws Error "DIR: cannot load checkpoint: ...". [O(parameters)]
TreeMeshGPT load_checkpoint_model(const std::string& dir, const ModelConfig& config);

}  // namespace treemesh
