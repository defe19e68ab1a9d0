#pragma once
// Loading model weights: a reference checkpoint (.pt, torch.save zip, via TorchCheckpoint:
// no Python) or treemesh's own weights file; every key and shape is checked and the
// config is inferred from the shapes. Weights are copied tensor by tensor straight into the
// model's parameters, so a 1.6 GB file is never held twice.
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/types.h>

#include "treemesh/model/model_config.hpp"
#include "treemesh/model/treemeshgpt.hpp"

namespace treemesh {

using KeyShapes = std::vector<std::pair<std::string, std::vector<int64_t>>>;

// Infers the config from state-dict shapes. heads: inner width / 64 (the reference's
// head width; shapes alone cannot tell heads from head width). Throws Error
// "WHERE: cannot infer model config: missing KEY" or naming the inconsistent key. [O(keys)]
ModelConfig infer_config(const KeyShapes& shapes, const std::string& where);

// Compares a file's keys and shapes with the model's; throws one Error listing the missing,
// unexpected and wrong-shape keys (the first few of each, and the counts). [O(keys)]
void check_layout(const KeyShapes& file, const KeyShapes& model, const std::string& where);

KeyShapes layout_of(TreeMeshGPTImpl& m);

struct LoadOptions {
  torch::Dtype dtype = torch::kFloat;     // kFloat or kBFloat16 (inference)
  torch::Device device = torch::kCPU;
  const ModelConfig* expect = nullptr;    // if set, the file's config must equal it
};

struct LoadedModel {
  TreeMeshGPT model{nullptr};
  ModelConfig config;
  std::string format;  // "torch" (.pt), "tmw" or "random"
  nlohmann::json file_config;  // the .tmw's JSON config ({} for .pt)
};

// Opens PATH (.pt / .pth / .ckpt as a torch.save archive with a 'model' state dict, or a
// treemesh weights file), builds the model from the inferred config and loads every tensor.
// Throws Error "PATH: ..." for garbage, missing/unexpected/wrong-shape keys, or a config
// other than *expect. [O(file size)]
LoadedModel load_model(const std::string& path, const LoadOptions& opt = {});

// Writes the model as a treemesh weights file (.tmw, atomic: temp file + rename): weights in
// their dtype, config JSON {"format", "treemesh_version", "model_config", "state_dict_config"}
// plus the entries of `extra` (e.g. a training step). Readable by `treemesh inspect-model`
// and load_model. [O(weights)]
void save_model(TreeMeshGPTImpl& model, const std::string& path, const nlohmann::json& extra = {});

// Resolves --model: a path, or "random:PRESET[:SEED]" (random weights, for benchmarks and
// tests). [O(file size)]
LoadedModel load_model_spec(const std::string& spec, const LoadOptions& opt = {});

}  // namespace treemesh
